#pragma once
/// @file package_deposition.h
/// @brief What happens when a package settles, done per package as the thesis does (Hinks
/// 2006 §3.5): each valid collision's f_c shape is buffered and written into the snow level
/// sets every updateEvery collisions, what a shape did not gain goes back out as slide
/// packages, and the angle-of-repose relaxation follows each update.
/// @details This is the one seam between the stage's packages and its level sets: the stage
/// calls settle() for every valid collision, pack() for every package held in place,
/// update() when due() and once no package is left to advance, and releaseCrumbs() when
/// every package settled. New slide packages go back to the stage through the SpawnFn.

#include <tbb/task_arena.h>

#include <functional>
#include <utility>
#include <vector>

#include "snow_core/deposit.h"
#include "snow_core/level_set_update.h"
#include "snow_core/package.h"
#include "snow_core/scene.h"
#include "snow_core/stage_params.h"
#include "snow_core/trace.h"
#include "snow_core/volume_ledger.h"

namespace snow {

/// Volume the level set did not take, to go back out as slide packages (thesis §3.5.2).
struct Rest {
  double volume = 0;
  Vec3d at{0.0}, normal{0.0, 0.0, 1.0};  ///< the impact and its surface normal
  double x1 = 0;                         ///< the packages start this far from @a at
  int generation = 1;                    ///< re-emissions so far, this one included
  bool stopped = false;                  ///< of a stopped saltation (SaltationHistory::kStopped)
  int batch = -1;                        ///< the packages' batch (Package::batch)
};

class PackageDeposition {
 public:
  using SpawnFn = std::function<void(const Rest&)>;

  /// Grows the snow level sets of @a scene with the deposits of a stage with parameters
  /// @a p; books every volume in @a ledger, the counters in @a stats, the deposits in
  /// @a trace. @a thetaAorRad and @a down (unit, along gravity) set the repose rule and the
  /// packed shape; the relaxation runs in @a arena.
  PackageDeposition(Scene& scene, const StageParams& p, double thetaAorRad, const Vec3d& down,
                    VolumeLedger& ledger, StageStats& stats, TraceRecorder& trace,
                    tbb::task_arena& arena, SpawnFn spawn);

  /// Package @a pk came to rest with the valid collision @a d: buffer its deposit.
  void settle(const Package& pk, const Deposit& d);
  /// True when updateEvery deposits wait for the next update().
  bool due() const { return buffer_.size() >= size_t(p_.updateEvery); }
  /// Write the buffered deposits into the level sets, renormalise the changed voxels, send
  /// the rests back out, relax the slopes steeper than the angle of repose.
  void update();
  /// Settle @a volume where it stopped at @a at as the f_c shape flat ground would hold (axis
  /// up, flanks at 90 deg - theta_AOR), grown until the level set gains it: for packages
  /// squeezed into gaps the grid cannot resolve (where a sphere rests on the ground).
  void pack(double volume, const Vec3d& at);
  /// Once every package settled: the crumbs left go out as one last slide package, or are
  /// discarded when they make less than 1e-3 of a minimum one.
  void releaseCrumbs();
  /// Once no more rounds follow (the flux deposition's closing round): the crumbs left are
  /// packed where the last came from, and what the grid still cannot take is discarded.
  void packCrumbs();

  std::vector<UpdateRecord> releaseLog() { return std::move(log_); }

  /// The angle-of-repose relaxation (an avalanche step) around the voxels written since the
  /// last call: what it takes off the level set goes back out as slide packages. Returns the
  /// removals (the flux deposition books them against its settles).
  std::vector<LocalLevelSetUpdater::Removal> avalanche();
  /// The level sets were grown elsewhere (flux_deposition.h) in @a voxels: the next
  /// avalanche() looks at them too.
  void written(const std::vector<Coord>& voxels) { updater_.written(voxels); }
  /// What the grid gained beyond the volume that came in (the ledger's debt, which the rests
  /// could not pay) is taken off the level set over @a region, where it was gained: the grid
  /// makes no snow.
  void payDebt(const std::vector<Coord>& region);

 private:
  /// Book what the relaxation took off and send it back out as slide packages.
  void reEmit(const std::vector<LocalLevelSetUpdater::Removal>& removals);
  void poolCrumb(double volume, const Vec3d& at, const Vec3d& n, double x1, int generation);

  Scene& scene_;
  const StageParams& p_;
  double thetaAorRad_, vMin_;
  Vec3d down_;
  VolumeLedger& ledger_;
  StageStats& stats_;
  TraceRecorder& trace_;
  tbb::task_arena& arena_;
  SpawnFn spawn_;
  std::vector<const FloatGrid*> snows_, solids_;
  LocalLevelSetUpdater updater_;
  std::vector<Deposit> buffer_;
  std::vector<char> stopped_;  ///< per buffered deposit: its package's saltation was stopped
  std::vector<UpdateRecord> log_;
};

}  // namespace snow
