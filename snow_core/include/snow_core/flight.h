#pragma once
/// @file flight.h
/// @brief Flight and slides of a stage's packages against the frozen snow level sets (Hinks
/// 2006 §3.4-§3.5): PackageMover advances one package until it deposits, splits, packs,
/// leaves the domain or runs out of steps; simulatePackage integrates one package's flight
/// alone, without a scene.
/// @details A flying package follows the movement model (motion.h) with the band-crossing
/// time step of eq. 3.18; where it meets the interface (phi < beta, moving inwards) it is
/// snapped onto it (eq. 3.14) and tested for a valid collision (deposit.h). A slide package
/// sticks to the surface and accelerates along it by gravity (eq. 3.11-3.16, a voxel a step
/// at most) until it finds a spot to rest. Eq. 3.12 never gives N.g > 0, so a slide package is
/// released into flight where the surface faces down, or where it drops away from the
/// surface. Saltation (saltation.h) takes over landings where the wind shears the bed.
/// Reads the frozen level sets only, so packages advance in parallel.

#include <optional>
#include <vector>

#include "snow_core/deposit.h"
#include "snow_core/field.h"
#include "snow_core/motion.h"
#include "snow_core/package.h"
#include "snow_core/saltation.h"
#include "snow_core/stage_params.h"
#include "snow_core/wind.h"

namespace snow {

class PackageMover {
 public:
  /// Steps between two checks that a package got anywhere (a free package moves metres).
  static constexpr int kTrapSteps = 400;

  /// The movement model and collision settings of a stage with parameters @a p on a scene of
  /// @a voxelSize and band @a halfWidth [voxels]; @a smoothness is C_smooth per object.
  /// With @a trace, the slide positions are kept in each Event's path.
  PackageMover(const StageParams& p, const Wind& wind, const std::vector<double>& smoothness,
               double voxelSize, double halfWidth, bool trace);

  /// Packages outside [lo, hi] have left the domain. Set once, before the first advance().
  void setDomain(const Vec3d& lo, const Vec3d& hi) { lo_ = lo, hi_ = hi; }
  /// Where the wind shears the bed. Set once, before the first advance().
  void setSaltation(Saltation s) { saltation_ = std::move(s); }

  /// Advance @a pk in the frozen @a field until its advance ends; @a ev says how.
  void advance(Package& pk, UnionField& field, Event& ev) const;

  const MotionModel& model() const { return model_; }
  const Vec3d& down() const { return down_; }  ///< unit vector along gravity
  double thetaAorRad() const { return flying_.thetaAorRad; }
  double beta() const { return beta_; }    ///< collision distance (halfWidth - 1) voxels [m]
  double bandWidth() const { return w_; }  ///< halfWidth voxels [m]

 private:
  /// The union phi last read at a point: a flight step ends where the next one starts, and
  /// the field is frozen for the whole advance, so that value needs no second read.
  struct PhiAt {
    Vec3d x{0.0};
    double phi = 0.0;
    bool valid = false;
  };
  /// One flight / slide step; true when the advance ended (@a ev filled).
  bool fly(Package& pk, UnionField& field, PhiAt& last, Event& ev) const;
  bool slide(Package& pk, UnionField& field, Event& ev) const;
  bool snap(UnionField& field, Vec3d& x) const;
  bool escape(UnionField& field, Vec3d& x) const;
  /// Where the step from @a from (outside the snow) to @a x (inside) went in: @a x is moved
  /// there; false when @a from is inside too.
  bool crossing(UnionField& field, const Vec3d& from, Vec3d& x) const;
  /// Counts a step; true (with @a ev filled) past @a maxSteps or outside the domain.
  bool outOfBounds(Package& pk, int maxSteps, Event& ev) const;
  bool trapped(Package& pk, Event& ev) const;
  void release(Package& pk, Event& ev) const {
    pk.mode = PackageMode::kFlying;
    ev.released = true;
  }
  bool inDomain(const Vec3d& x) const {
    for (int a = 0; a < 3; ++a)
      if (!(x[a] >= lo_[a] && x[a] <= hi_[a])) return false;
    return true;
  }

  const StageParams& p_;
  const Wind& wind_;
  std::vector<double> smoothness_;
  double dx_, w_, beta_;
  bool trace_;
  MotionModel model_;
  CollisionSettings flying_, sliding_;
  Vec3d down_, lo_{0.0}, hi_{0.0};
  Saltation saltation_;
};

/// Result of simulatePackage: one package's trajectory in the wind, no scene.
struct Trajectory {
  std::vector<double> t;
  std::vector<Vec3d> x, v;
  double uMax = 0, terminalSpeed = 0;
};

/// Integrate one snow package for @a duration seconds with the stage's motion model and the
/// time step of a scene of @a voxelSize / @a halfWidth (no collisions). @a uMax overrides the
/// drawn terminal-velocity parameter, @a velocity the initial velocity (default: at rest).
Trajectory simulatePackage(const Wind& wind, const StageParams& params, const Vec3d& position,
                           double duration, double voxelSize, double halfWidth,
                           std::optional<double> uMax, std::optional<Vec3d> velocity);

}  // namespace snow
