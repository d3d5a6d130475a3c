#pragma once
/// @file scene.h
/// @brief The snow scene: dual level sets per object (§3.1), one stage of snowfall
/// (§3.3-§3.5 with docs/design.md's corrections), measures and .vdb resume files.
/// @details Every object holds a solid level set (meshToLevelSet, static) and a snow level set
/// (snow union solid, grown by deposits). Collisions and sliding see the union over objects
/// of the snow level sets; output is the snow-only material: union of snows minus union of
/// solids. All grids share one linear transform (voxel centres at integer multiples of the
/// voxel size) and one band half width.

#include <openvdb/openvdb.h>

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "snow_core/wind.h"

namespace snow {

using openvdb::FloatGrid;
using openvdb::Vec3I;
using openvdb::Vec3s;

/// Raised for unreadable or unwritable files (mapped to Python OSError).
struct FileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
/// Raised when the progress callback asks to stop (e.g. a pending KeyboardInterrupt).
struct Interrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Parameters of one stage (defaults as in docs/design.md's snowProperties).
struct StageParams {
  double temperature = -3.0;  ///< [C], <= 0
  std::array<double, 3> gravity{0.0, 0.0, -9.81};
  double airDensity = 1.29;  ///< [kg/m^3]
  uint64_t seed = 1;
  uint64_t stage = 0;
  double volume = 0.0;                                ///< snow volume emitted this stage [m^3]
  std::array<double, 3> sourceOrigin{0.0, 0.0, 0.0};  ///< spawn rectangle origin + a u + b v
  std::array<double, 3> sourceU{1.0, 0.0, 0.0};
  std::array<double, 3> sourceV{0.0, 1.0, 0.0};
  double packageRadius = 0.1;    ///< [m]
  double minSlideRadius = 0.03;  ///< [m]
  int slideSplit = 4;
  int updateEvery = 200;           ///< valid collisions per level-set update
  double slideAcceleration = 0.5;  ///< alpha of eq. 3.13
  bool turbulentDispersion = false;
  std::optional<std::array<double, 3>> domainMin, domainMax;  ///< default: scene + source box
  int threads = 0;                                            ///< 0: all cores
  double liftRadiusMax = 0.2;         ///< R of eq. 3.6 drawn in [0, this]; 0 disables lift
  double slideDepositFraction = 0.5;  ///< slide packages rest where h >= this share of flat h
  int maxGenerations = 24;            ///< rest-volume re-emissions before a rest is packed
  /// Angle-of-repose relaxation after each level-set update (an avalanche step,
  /// LocalLevelSetUpdater::relax): depth of the repose cone every snow point must carry, in
  /// package radii; the snow cut off goes back out as slide packages. 0 disables it.
  double avalancheDepth = 1.0;
  int maxFlightSteps = 200000;
  int maxSlideSteps = 20000;
  /// Extra packages (erosion re-entrainment, erosion.h): emitted after the source packages
  /// at these positions with these volumes [m^3] (each at most a package's volume).
  std::vector<std::array<double, 3>> entrainPositions;
  std::vector<double> entrainVolumes;
  /// Scour (scour.h): CFD wall faces (centre, size sqrt(area) [m], friction velocity u*
  /// [m/s]). Of the packages landing near a face, the share scourLaw gives for its u* and
  /// scourThreshold settles; the rest saltates on. Empty (the default): every landing settles.
  std::vector<std::array<double, 3>> scourPoints;
  std::vector<double> scourSizes, scourUStar;
  double scourThreshold = 0.0;         ///< u*t [m/s]
  std::string scourLaw = "threshold";  ///< or "tominaga": the share that sticks (scour.h)

  /// @throw std::invalid_argument naming the parameter and the accepted range.
  void validate(double voxelSize) const;
};

/// Volumes [m^3] and counters of one stage. emitted + eroded = deposited + left + discarded +
/// inFlight + sliding holds exactly (up to rounding).
struct StageStats {
  double emitted = 0, deposited = 0, left = 0, discarded = 0, inFlight = 0, sliding = 0;
  double eroded = 0;    ///< volume of the entrained packages (StageParams::entrainVolumes)
  double levelSet = 0;  ///< measured change of the snow-only volume (levelSetVolume)
  uint64_t packages = 0, slidePackages = 0, collisions = 0, updates = 0;
  uint64_t unstable = 0, cancelled = 0, released = 0, discardedPackages = 0;
  /// Discards at the flight or slide step limits (maxFlightSteps, maxSlideSteps).
  uint64_t discardedSteps = 0;
  /// Part of deposited: rests still unplaced after maxGenerations re-emissions, packages held
  /// in place 400 steps or shut in closed snow, settled where they stopped as the f_c
  /// shape flat ground holds (squeezed into gaps the grid cannot resolve).
  double packed = 0;
  uint64_t packedPackages = 0;
  /// Landings in a scour zone (StageParams::scourPoints) that saltated on instead of settling.
  uint64_t hops = 0;
  uint64_t scourLandings = 0;  ///< landings tested against the scour zones (hops among them)
  /// Saltating packages held in place 400 steps (against a wall, where surface winds meet):
  /// their saltation stops and they settle like any package (flux convergence).
  uint64_t saltationStops = 0;
  /// Snow the angle-of-repose relaxation took off the level set and re-emitted as slide
  /// packages (deposited is net of it), and the number of removals.
  double avalanched = 0;
  uint64_t avalanches = 0;
  double maxSlopeDeg = 0, thetaAorDeg = 0;
  uint64_t voxels = 0;
  double seconds = 0, updateSeconds = 0;
};

/// Progress report passed to the callback about every 0.5 s.
struct Progress {
  uint64_t packagesDone = 0, packagesTotal = 0, packagesEmitted = 0, slidePackages = 0;
  uint64_t collisions = 0, updates = 0;
  double deposited = 0, seconds = 0;
};
/// Return false to stop the stage (Scene::runStage then throws Interrupted).
using ProgressFn = std::function<bool(const Progress&)>;

/// What trace=true records.
struct Trace {
  std::vector<Vec3d> deposits;           ///< impact points of buffered deposits
  std::vector<double> depositVolumes;    ///< volume each gained on the level set
  std::vector<Vec3d> slidePaths;         ///< successive slide package positions
  std::vector<uint32_t> slidePathIds;    ///< package id per slide path point
  std::vector<Vec3d> left;               ///< where packages left the domain
  std::vector<Vec3d> discards;           ///< where volume was discarded
  std::vector<double> discardVolumes;    ///< volume discarded there
  std::vector<Vec3d> packs;              ///< where squeezed rests were packed (StageStats::packed)
  std::vector<double> packVolumes;       ///< volume packed there
  std::vector<Vec3d> avalanches;         ///< where the repose relaxation took snow off
  std::vector<double> avalancheVolumes;  ///< volume taken off there (re-emitted)
  void clear() { *this = Trace(); }
};

/// One level-set update, for the benchmark: cost against snow added.
struct UpdateRecord {
  uint64_t collisions = 0, writtenVoxels = 0, renormalizedVoxels = 0, packagesSoFar = 0;
  double writeSeconds = 0, renormSeconds = 0, gained = 0;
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

  /// Run one stage until every package emitted in it has settled.
  StageStats runStage(const Wind& wind, const StageParams& params, const ProgressFn& progress,
                      bool trace);

  MeshData meshSnow(double adaptivity) const;
  MeshData meshSurface(double voxelSize, double adaptivity) const;
  double snowVolume() const;
  std::vector<double> depthRaster(double ox, double oy, double spacing, int nx, int ny) const;
  /// 99th area-weighted percentile of the free snow-only surface's slope [deg] (docs/design.md),
  /// with each facet's slope taken from the level-set normal at its centroid.
  double maxSlopeDeg() const;
  uint64_t voxelCount() const;
  /// World bounds of the union snow union solid; false when the scene is empty.
  bool bounds(Vec3d& lo, Vec3d& hi) const;
  std::vector<double> samplePhi(const std::vector<Vec3d>& p) const;
  std::vector<double> sampleSolidPhi(const std::vector<Vec3d>& p) const;
  std::string checkLevelSets() const;
  /// Voxels failing OpenVDB's Eikonal test (|grad phi|^2 in [0.5, 1.5] at the zero crossing)
  /// per snow grid, by object name. With @a redistanced, of the exact distance field of the
  /// same surface instead (volumeToMesh, then meshToLevelSet): features under a voxel fail
  /// there too, so the difference is what the local updates add.
  std::vector<std::pair<std::string, uint64_t>> eikonalFailures(bool redistanced) const;
  const Trace& lastTrace() const { return trace_; }
  const std::vector<UpdateRecord>& lastUpdateLog() const { return updateLog_; }

  /// Write one f_c deposit (axis @a normal, base centre @a base) into object @a name's snow
  /// through the same local update as run_stage; returns the measured gain [m^3].
  double applyDeposit(const std::string& name, const Vec3d& base, const Vec3d& normal,
                      double height, double radius);
  /// Seconds of one LevelSetTracker::normalize over a copy of the first snow grid
  /// (with @a masked, restricted to a mask of @a maskVoxels voxels): the global
  /// renormalisation the local update avoids, for the benchmark.
  double timeTrackerNormalize(bool masked, uint64_t maskVoxels) const;

 private:
  friend class StageRunner;
  friend class Eroder;  // erosion.cpp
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
