#pragma once
/// @file volume_ledger.h
/// @brief The volume bookkeeping of one stage: every cubic metre emitted or eroded is booked
/// once as deposited, left or discarded, so emitted + eroded = deposited + left + discarded
/// holds to rounding once every package settled (StageStats).
/// @details The level set's gain is measured on the grid, so it is never exactly what a
/// package carried. What a deposit did not gain goes back out as slide packages (the
/// rests); what the grid gained beyond the volume available (discretisation, the interior
/// renormalisation) is a debt taken off the next rests. Rests too small to travel as a slide
/// package of their own are pooled as crumbs, which go out together as one.

#include <algorithm>
#include <vector>

#include "snow_core/stage_params.h"
#include "snow_core/trace.h"

namespace snow {

class VolumeLedger {
 public:
  /// Pooled crumbs: their volume [m^3], and where the last one came from.
  struct Crumbs {
    double volume = 0.0;
    Vec3d at{0.0}, normal{0.0, 0.0, 1.0};
  };

  /// @a emitted by the source and @a eroded (the entrained packages) this stage [m^3].
  VolumeLedger(double emitted, double eroded) : emitted_(emitted), eroded_(eroded) {}

  void left(double volume) { left_ += volume; }
  void discard(double volume) { discarded_ += volume; }
  /// The level set gained @a gained [m^3] from an update.
  void deposit(double gained) { deposited_ += gained; }
  /// The repose relaxation took @a volume off the level set (it goes back out as packages).
  void avalanche(double volume) {
    deposited_ -= volume;
    avalanched_ += volume;
  }
  /// @a volume packed with a measured gain of @a gain plus @a renorm from the renormalisation:
  /// books the gain, and pools what is left after the debt as crumbs (at their last place).
  void pack(double volume, double gain, double renorm);

  /// The factor on the positive rests of an update whose deposits left @a rests (volume
  /// carried - gained, negative where a deposit over-gained) and whose renormalisation
  /// changed the volume by @a renorm: what is available after the over-gains and the debt,
  /// shared out over the positive rests. A shortfall becomes the debt (the factor is then 0).
  double restScale(const std::vector<double>& rests, double renorm);

  /// A layer (flux_deposit.h) gained @a rest [m^3] less than it placed: when positive it pays
  /// the debt first and the remainder is pooled as a crumb from @a at; when negative (an
  /// over-gain) it adds to the debt.
  void rest(double rest, const Vec3d& at, const Vec3d& normal) {
    const double paid = std::clamp(rest, 0.0, debt_);
    debt_ -= rest < 0.0 ? rest : paid;
    if (rest - paid > 0.0) addCrumb(rest - paid, at, normal);
  }
  /// The grid gave back @a loss [m^3] of its debt by taking it off the level set.
  void shaved(double loss) {
    deposited_ -= loss;
    debt_ = std::max(0.0, debt_ - loss);
  }
  /// Level-set gain beyond the volume available so far [m^3], owed by the next rests.
  double debt() const { return debt_; }
  /// Pool a crumb of @a volume from @a at, surface normal @a normal.
  void addCrumb(double volume, const Vec3d& at, const Vec3d& normal) {
    crumbs_.volume += volume;
    crumbs_.at = at;
    crumbs_.normal = normal;
  }
  const Crumbs& crumbs() const { return crumbs_; }
  /// Empty the pool and return what it held. Take the crumbs before sending them out: a rest
  /// past maxGenerations is packed on the way, and what its packing leaves goes back into the
  /// pool (pack()), where it must stay.
  Crumbs takeCrumbs() {
    const Crumbs c = crumbs_;
    crumbs_.volume = 0.0;
    return c;
  }

  double deposited() const { return deposited_; }
  /// The volumes of a settled stage: the debt left over is volume the grid created, booked
  /// against discarded; nothing is in flight or sliding.
  void close(StageStats& st) const;

 private:
  double emitted_, eroded_;
  double deposited_ = 0, left_ = 0, discarded_ = 0, packed_ = 0, avalanched_ = 0;
  double debt_ = 0;  ///< level-set gain beyond the volume available, owed by the next rests
  Crumbs crumbs_;
};

}  // namespace snow
