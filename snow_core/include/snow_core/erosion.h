#pragma once
/// @file erosion.h
/// @brief Wind erosion of the snow-only material (Hinks 2006 §5 "redistribution"):
/// a local level-set operation that lowers the snow surface by a depth field and returns
/// the eroded volume as packages to re-entrain into the wind.
/// @details Depths are given at scattered surface points (CFD wall faces). On the voxels of
/// the snow bands within the kernel reach of a point (R horizontally, R + max depth
/// vertically, so the region follows the surface down), d(x) is the Shepard (normalised
/// kernel-weighted) average of the point depths, kernel (1 - r²)² in the scaled distance. Each
/// object's snow (snow union solid) is lowered in passes of at most (halfWidth - 1) voxels: phi <-
/// min(phi + d(x), phi_solid) — the min keeps the solid inside, so erosion never cuts into a solid
/// and does nothing where there is no snow (phi_snow == phi_solid). The interior voxels not
/// touching the interface are recomputed by a local fast sweep (as the deposit update does). The
/// volume lost is measured on the grid with the same one-voxel linear-ramp Heaviside of the union
/// as deposits, so it closes the bookkeeping exactly. Cost follows the region eroded, never the
/// size of the scene.

#include <array>
#include <vector>

#include "snow_core/scene.h"
#include "snow_core/stage_params.h"

namespace snow {

/// Result of erode(): the measured volume and the packages that carry it.
struct ErosionResult {
  double volume = 0;             ///< snow-only volume removed [m^3] (>= 0)
  std::vector<Vec3d> positions;  ///< release points just above the new surface
  std::vector<double> volumes;   ///< volume per package [m^3], sums to volume
  uint64_t voxels = 0;           ///< voxels changed
  double maxDepth = 0;           ///< largest requested depth [m]
};

/// Parameters of erode().
struct ErosionParams {
  double radius = 0;         ///< kernel radius R [m]; 0: 2 voxels
  double releaseHeight = 0;  ///< release height above the new surface [m]; 0: band + 1 voxel
  double packageVolume = 0;  ///< max volume per package [m^3]; 0: a sphere of radius 0.1 m
  double binSize = 0;        ///< packages gather the loss of bins of this size [m]; 0: 2 R
};

/// Lower the snow-only surface of @a scene by @a depths [m] (>= 0) given at @a points.
/// @throw std::invalid_argument for mismatched sizes, negative or non-finite depths, or
///        negative parameters.
ErosionResult erode(Scene& scene, const std::vector<Vec3d>& points,
                    const std::vector<double>& depths, const ErosionParams& params);

/// Check StageParams::entrainPositions / entrainVolumes (same length, finite, volumes >= 0)
/// and return the total entrained volume [m^3] (StageStats::eroded).
/// @throw std::invalid_argument naming the field.
double validateEntrainment(const StageParams& params);

}  // namespace snow
