#pragma once
/// @file saltation.h
/// @brief Saltation of a stage's packages where the wind shears the bed: which landings
/// settle (scour.h) and how a package that does not settle moves on along the surface.
/// @details A landing in a scour zone settles with the share the zone gives; the rest of the
/// time the package saltates on (PackageMode::kSaltating): it moves along the surface with the
/// wind at the saltation speed 2.8 u*t, a voxel a step, and lands once per hop length
/// (Pomeroy & Gray 1990: lift-off sqrt(1.6) u*, so a hop of 2 sqrt(1.6) u*/g s covers
/// 7.1 u*t u*/g m). A package whose saltation got nowhere is stopped (PackageMover) and
/// never saltates again. Without scour zones every landing settles. Thread-safe reads.

#include <utility>

#include "snow_core/package.h"
#include "snow_core/scour.h"
#include "snow_core/wind.h"

namespace snow {

class Saltation {
 public:
  Saltation() = default;
  /// @a zones the scour zones, @a threshold u*t [m/s], @a gravity [m/s^2].
  Saltation(ScourZones zones, double threshold, const Wind& wind, const Vec3d& gravity,
            double voxelSize)
      : zones_(std::move(zones)),
        wind_(&wind),
        threshold_(threshold),
        gravity_(gravity.length()),
        dx_(voxelSize),
        down_(gravity.unitSafe()) {}

  /// A package lands at @a at: true if it saltates on from there (it is then on the surface,
  /// at rest, PackageMode::kSaltating), false if it settles (a stopped package always does).
  /// Counts the landing (and the hop) in @a ev.
  bool land(Package& pk, const Vec3d& at, Event& ev) const;

  /// One step of a saltating package on the surface of unit normal @a n. Returns false once
  /// its saltation ended here (PackageMode::kSettling, at rest): it then rests as a slide
  /// package would. On a wall facing the wind it is blown off upward (PackageMode::kFlying).
  bool step(Package& pk, const Vec3d& n) const;

  /// Upward speed of a saltating package leaving the surface at @a x (saltationLiftOff).
  double liftOff(const Vec3d& x) const { return saltationLiftOff(zones_.landing(x).uStar); }

 private:
  ScourZones zones_;
  const Wind* wind_ = nullptr;
  double threshold_ = 0, gravity_ = 9.81, dx_ = 0;
  Vec3d down_{0.0, 0.0, -1.0};
};

}  // namespace snow
