#pragma once
/// @file scene.h
/// @brief The snow scene: dual level sets per object (Hinks 2006 §3.1), the measures of its
/// snow and .vdb resume files. Stages of snowfall (stage.h) and erosion (erosion.h) grow and
/// lower its snow through the accessors.
/// @details Every object holds a solid level set (meshToLevelSet, static) and a snow level set
/// (snow union solid, grown by deposits). Collisions and sliding see the union over objects
/// of the snow level sets; output is the snow-only material: union of snows minus union of
/// solids. All grids share one linear transform (voxel centres at integer multiples of the
/// voxel size) and one band half width.

#include <openvdb/openvdb.h>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "snow_core/settles.h"
#include "snow_core/trace.h"
#include "snow_core/wind.h"

namespace snow {

using openvdb::FloatGrid;
using openvdb::Vec3I;
using openvdb::Vec3s;

/// Raised for unreadable or unwritable files (mapped to Python OSError).
struct FileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct MeshData {
  std::vector<Vec3s> points;
  std::vector<Vec3I> triangles;
};

class Scene {
 public:
  /// @throw std::invalid_argument if voxelSize <= 0 or halfWidth < 2.
  Scene(double voxelSize, double halfWidth);

  /// Add a closed triangle mesh as a solid (meshToLevelSet); its snow starts as a copy.
  /// @throw std::invalid_argument for a duplicate/empty name, bad indices, non-finite points,
  ///        smoothness outside [0, 1] or a mesh that gives an empty level set.
  void addObject(const std::string& name, const std::vector<Vec3s>& points,
                 const std::vector<Vec3I>& triangles, double smoothness);
  std::vector<std::string> objectNames() const;
  double voxelSize() const { return dx_; }
  double halfWidth() const { return halfWidth_; }

  /// Write grids snow_<name> and solid_<name> to @a path atomically (temporary, rename).
  void save(const std::string& path) const;
  /// Replace every object's snow by snow_<name> from @a path.
  /// @throw FileError if unreadable, std::invalid_argument if a grid is missing, not a float
  ///        level set, or has another voxel size. The scene is unchanged on error.
  void load(const std::string& path);

  MeshData meshSnow(double adaptivity) const;
  MeshData meshSurface(double voxelSize, double adaptivity) const;
  /// Snow-only volume [m^3]: the voxels of the union of snows less those of the union of
  /// solids, each weighted by the one-voxel ramp Heaviside the deposits are measured with.
  double snowVolume() const;
  std::vector<double> depthRaster(double ox, double oy, double spacing, int nx, int ny) const;
  /// 99th area-weighted percentile of the snow-only surface's slope [deg] over its free
  /// surface (facets at least sqrt(6) voxels from every solid, facing up: contact faces
  /// between snow and solid are not slopes, and nearer a solid the normal's stencil reads the
  /// solid's face), with each facet's slope taken from the level-set normal at its centroid.
  /// A percentile, since a plain maximum is set by single facets and crests.
  double maxSlopeDeg() const;
  uint64_t voxelCount() const;
  /// World bounds of the union snow union solid; false when the scene is empty.
  bool bounds(Vec3d& lo, Vec3d& hi) const;
  /// The union of the snow level sets at @a p (trilinear), or the snow of the object named
  /// @a object alone, which the union hides where another object's snow holds it.
  std::vector<double> samplePhi(const std::vector<Vec3d>& p, const std::string& object = "") const;
  std::vector<double> sampleSolidPhi(const std::vector<Vec3d>& p) const;
  std::string checkLevelSets() const;
  /// Voxels failing OpenVDB's Eikonal test (|grad phi|^2 in [0.5, 1.5] at the zero crossing)
  /// per snow grid, by object name. With @a redistanced, of the exact distance field of the
  /// same surface instead (volumeToMesh, then meshToLevelSet): features under a voxel fail
  /// there too, so the difference is what the local updates add.
  std::vector<std::pair<std::string, uint64_t>> eikonalFailures(bool redistanced) const;

  /// @name The objects' grids, for the stage and erosion
  /// All share the scene's transform and band; a snow grid is snow union solid.
  /// @{
  size_t objectCount() const { return objects_.size(); }
  FloatGrid& snow(size_t i) { return *objects_.at(i).snow; }
  const FloatGrid& snow(size_t i) const { return *objects_.at(i).snow; }
  const FloatGrid& solid(size_t i) const { return *objects_.at(i).solid; }
  double smoothness(size_t i) const { return objects_.at(i).smoothness; }  ///< C_smooth
  /// @}

  /// What the last stage recorded (stage.h): its trace (empty unless asked for) and one
  /// record per level-set update; partial when the stage was interrupted.
  const Trace& lastTrace() const { return trace_; }
  const std::vector<UpdateRecord>& lastUpdateLog() const { return updateLog_; }
  /// Where the last stage settled its snow, per batch (flux deposition; empty otherwise).
  const Settles& lastSettles() const { return settles_; }
  void setLastStage(Trace trace, std::vector<UpdateRecord> updateLog, Settles settles = {}) {
    trace_ = std::move(trace);
    updateLog_ = std::move(updateLog);
    settles_ = std::move(settles);
  }

  /// Write one f_c deposit (axis @a normal, base centre @a base) into object @a name's snow
  /// through the same local update as run_stage; returns the measured gain [m^3].
  double applyDeposit(const std::string& name, const Vec3d& base, const Vec3d& normal,
                      double height, double radius);
  /// Seconds of one LevelSetTracker::normalize over a copy of the first snow grid
  /// (with @a masked, restricted to a mask of @a maskVoxels voxels): the global
  /// renormalisation the local update avoids, for the benchmark.
  double timeTrackerNormalize(bool masked, uint64_t maskVoxels) const;

 private:
  struct Object {
    std::string name;
    FloatGrid::Ptr solid, snow;
    double smoothness;
  };
  FloatGrid::Ptr unionOf(bool snow) const;
  FloatGrid::Ptr snowOnlyGrid() const;
  size_t indexOf(const std::string& name) const;

  double dx_, halfWidth_;
  openvdb::math::Transform::Ptr xform_;
  std::vector<Object> objects_;
  Trace trace_;
  std::vector<UpdateRecord> updateLog_;
  Settles settles_;
};

}  // namespace snow
