#pragma once
/// @file flux_deposition.h
/// @brief What happens when a package settles, done by accumulated flux: the volume that
/// packages settle in a sub-step is gathered on the snow surface and grown into the level
/// sets as one smoothed layer (flux_deposit.h), so the deposit's noise is set by the number of
/// packages, not by the cost of level-set updates.
/// @details Beside PackageDeposition (package_deposition.h), selected by
/// StageParams::deposition = "flux". The stage calls settle() for every valid collision and
/// update() once per sub-step. The layer's shortfall (what the grid's measure of it misses),
/// the packages held in place and the angle-of-repose relaxation go through the per-package
/// seam it is given: packed as f_c shapes, pooled as crumbs, sent out as slide packages. Every
/// settle is kept with its package batch (settles.h) for the stage's error estimate.

#include <tbb/task_arena.h>

#include "snow_core/flux_deposit.h"
#include "snow_core/package.h"
#include "snow_core/package_deposition.h"
#include "snow_core/scene.h"
#include "snow_core/settles.h"
#include "snow_core/stage_params.h"
#include "snow_core/volume_ledger.h"

namespace snow {

/// The rounds of a flux stage (StageRunner::runFlux): a share of the packages traced and grown;
/// a round that settles what the relaxation shed; the last, after which nothing relaxes.
enum class FluxRound { share, settle, closing };

class FluxDeposition {
 public:
  /// Grows the snow level sets of @a scene with the layers of a stage with parameters @a p;
  /// @a thetaAorRad and @a down (unit, along gravity) set the repose rule. Books the gains in
  /// @a ledger, the counters in @a stats; runs the spreading in @a arena; packs, relaxes and
  /// re-emits through @a packages.
  FluxDeposition(Scene& scene, const StageParams& p, double thetaAorRad, const Vec3d& down,
                 VolumeLedger& ledger, StageStats& stats, tbb::task_arena& arena,
                 PackageDeposition& packages);

  /// Package @a pk came to rest with the valid collision of @a ev: gather its volume.
  void settle(const Package& pk, const Event& ev);
  /// True when something settled since the last update(), or waits from it.
  bool pending() const { return !acc_.empty() || !waiting_.empty(); }
  /// Grow the level sets by what settled since the last call, in a @a round of that kind.
  /// What a voxel cannot take in a share's growth (FluxSettings::thicknessCap) waits for the
  /// next growth; in the later rounds it is piled as f_c shapes where it settled. The repose
  /// relaxation follows every growth but the closing one.
  void update(FluxRound round);
  /// Once the stage's last growth and packing are done: what the grid still gained beyond
  /// what came in (the ledger's debt) is taken off the last growth's region.
  void close();

  const Settles& settles() const { return settles_; }
  Settles releaseSettles() { return std::move(settles_); }

 private:
  Scene& scene_;
  const StageParams& p_;
  VolumeLedger& ledger_;
  StageStats& stats_;
  tbb::task_arena& arena_;
  PackageDeposition& packages_;
  std::vector<FloatGrid*> snows_;
  std::vector<const FloatGrid*> solids_;
  FluxSettings settings_;
  FluxAccumulator acc_;
  std::vector<FluxRest> waiting_;  ///< over the last growth's cap (FluxLayer::over), for the next
  Settles settles_;
  Vec3d lastAt_{0.0}, lastNormal_{0.0, 0.0, 1.0};  ///< the last settle: where crumbs start
  std::vector<Coord> grown_;  ///< the last growth's region: where a debt left at the end goes
};

}  // namespace snow
