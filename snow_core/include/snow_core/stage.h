#pragma once
/// @file stage.h
/// @brief One stage of snowfall (Hinks 2006 §3.3-§3.5): runStage() for the common call,
/// StageRunner to keep what the stage recorded.
/// @details A stage emits its packages from the source rectangle (and the entrained ones of
/// erosion.h), advances them in parallel against the frozen snow level sets (flight.h,
/// saltation.h), resolves what each advance ended with in a fixed order, and grows the level
/// sets from what settled (package_deposition.h) until every package has settled. Every
/// volume is booked in the VolumeLedger. The result depends on the seed only, never on the
/// thread count: each package draws from its own random stream and the events are resolved
/// in emission order.
///
/// @code
/// snow::StageParams p;
/// p.volume = 0.5;
/// p.sourceOrigin = {0, 0, 3};
/// const snow::StageStats stats = snow::runStage(scene, snow::Wind(0.0), p);
/// @endcode

#include <tbb/task_arena.h>

#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <stdexcept>
#include <vector>

#include "snow_core/flight.h"
#include "snow_core/flux_deposition.h"
#include "snow_core/package.h"
#include "snow_core/package_deposition.h"
#include "snow_core/scene.h"
#include "snow_core/stage_params.h"
#include "snow_core/trace.h"
#include "snow_core/volume_ledger.h"
#include "snow_core/wind.h"

namespace snow {

/// Raised when the progress callback asks to stop (e.g. a pending KeyboardInterrupt).
struct Interrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Progress report passed to the callback about every 0.5 s.
struct Progress {
  uint64_t packagesDone = 0, packagesTotal = 0, packagesEmitted = 0, slidePackages = 0;
  uint64_t collisions = 0, updates = 0;
  double deposited = 0, seconds = 0;
};
/// Return false to stop the stage (it then throws Interrupted).
using ProgressFn = std::function<bool(const Progress&)>;

/// @brief Run one stage of snowfall on @a scene until every package emitted in it has settled,
/// and keep its trace (with @a trace) and update log in the scene (Scene::lastTrace).
/// @throw std::invalid_argument naming the parameter when @a params are out of range.
/// @throw Interrupted when @a progress returns false (the scene keeps the snow so far).
StageStats runStage(Scene& scene, const Wind& wind, const StageParams& params,
                    const ProgressFn& progress = {}, bool trace = false);

class StageRunner {
 public:
  StageRunner(Scene& scene, const Wind& wind, const StageParams& params,
              const ProgressFn& progress = {}, bool trace = false);

  /// Run the stage (once). @throw as runStage.
  StageStats run();

  /// What the stage recorded: its trace (empty without trace) and one record per update.
  Trace releaseTrace() { return trace_.release(); }
  std::vector<UpdateRecord> releaseUpdateLog() {
    return deposition_ ? deposition_->releaseLog() : std::vector<UpdateRecord>();
  }
  /// Where the flux deposition settled its snow, per batch (empty for the per-package one).
  Settles releaseSettles() { return flux_ ? flux_->releaseSettles() : Settles(); }

 private:
  using Clock = std::chrono::steady_clock;
  void setUp();
  void emit(Package& pk, uint32_t id);
  bool nextBatch(std::vector<uint32_t>& batch, size_t size, uint64_t limit);
  void advance(const std::vector<uint32_t>& batch);
  void runPackages();
  void runFlux();
  /// Flux with a target error: the fewest packages a stage traces, so that its pilot sub-step
  /// can measure the error it has.
  uint64_t pilotFloor() const;
  /// Flux: the stage's growths, subSteps or more, so that each grows the snowfall's mean
  /// layer by at most half a voxel.
  int fluxSteps() const;
  void adaptPackageCount();
  double relativeError(uint64_t& cells) const;
  void resolve(Package& pk, Event& ev);
  void spawnSlides(const Rest& r);
  void report(bool force);

  Scene& scene_;
  const Wind& wind_;
  const StageParams& p_;
  const ProgressFn& progress_;
  TraceRecorder trace_;

  double vMin_ = 0;
  std::vector<std::array<double, 2>> spawnOffset_;  // random shift of each batch's sequence
  int batches_ = 1;
  int steps_ = 1;           // flux: growths of the traced shares (fluxSteps)
  double pkgVolume_ = 0;    // volume of a source package
  double snowfallOut_ = 0;  // snowfall volume emitted so far (a target error resizes packages)
  double snowfallSq_ = 0;   // the sum of its packages' squared volumes
  uint64_t nEmit_ = 0, nEntrain_ = 0, emitted_ = 0, done_ = 0;
  uint64_t nAsked_ = 0;  // the count asked (packages.count, or from the package size)
  std::vector<Package> pk_;
  std::deque<uint32_t> queue_;  // slide packages waiting for a batch
  std::vector<const FloatGrid*> snows_;
  std::unique_ptr<PackageMover> mover_;
  std::unique_ptr<VolumeLedger> ledger_;
  std::unique_ptr<tbb::task_arena> arena_;
  std::unique_ptr<PackageDeposition> deposition_;
  std::unique_ptr<FluxDeposition> flux_;  // with StageParams::deposition "flux"
  StageStats st_;
  Clock::time_point t0_, lastReport_;
};

}  // namespace snow
