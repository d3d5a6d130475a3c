// One stage of snowfall: emit packages, advance them in parallel against a frozen level set,
// resolve their events in a fixed order, grow the snow level sets from what settled. See
// stage.h.
#include "snow_core/stage.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "snow_core/erosion.h"
#include "snow_core/physics.h"
#include "snow_core/scour.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;
Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

/// The box packages stay in: the parameters' domain, or the scene and the source rectangle
/// padded by what a package can drift outside them (lift circle, band).
void stageDomain(const Scene& scene, const StageParams& p, double band, Vec3d& lo, Vec3d& hi) {
  if (p.domainMin) {
    lo = vec(*p.domainMin);
    hi = vec(*p.domainMax);
    return;
  }
  Vec3d a, b;
  scene.bounds(a, b);
  const Vec3d o = vec(p.sourceOrigin), u = vec(p.sourceU), v = vec(p.sourceV);
  for (const Vec3d& c : {o, o + u, o + v, o + u + v}) {
    a = openvdb::math::minComponent(a, c);
    b = openvdb::math::maxComponent(b, c);
  }
  const Vec3d pad(0.5 + 2.0 * p.liftRadiusMax + 2.0 * band);
  lo = a - pad;
  hi = b + pad;
}
}  // namespace

StageRunner::StageRunner(Scene& scene, const Wind& wind, const StageParams& params,
                         const ProgressFn& progress, bool trace)
    : scene_(scene), wind_(wind), p_(params), progress_(progress), trace_(trace) {}

void StageRunner::setUp() {
  const double dx = scene_.voxelSize();
  p_.validate(dx);
  if (scene_.objectCount() == 0) throw std::invalid_argument("run_stage: the scene has no objects");
  std::vector<double> smoothness;
  for (size_t i = 0; i < scene_.objectCount(); ++i) {
    smoothness.push_back(scene_.smoothness(i));
    snows_.push_back(&scene_.snow(i));
  }
  mover_ =
      std::make_unique<PackageMover>(p_, wind_, smoothness, dx, scene_.halfWidth(), trace_.on());
  st_.thetaAORDeg = thetaAorDeg(p_.temperature);
  vMin_ = packageVolume(p_.minSlideRadius);
  const double vPkg = packageVolume(p_.packageRadius);
  nEmit_ = p_.volume > 0.0 ? uint64_t(std::ceil(p_.volume / vPkg - 1e-9)) : 0;
  if (p_.flux() && p_.volume > 0.0 && p_.packageCount > 0) nEmit_ = p_.packageCount;
  nAsked_ = nEmit_;
  steps_ = p_.flux() ? fluxSteps() : 1;
  if (p_.flux() && p_.volume > 0.0 && p_.targetError > 0.0) nEmit_ = std::max(nEmit_, pilotFloor());
  pkgVolume_ = nEmit_ > 0 ? p_.volume / double(nEmit_) : 0.0;
  batches_ = p_.flux() ? p_.batches : 1;
  for (int k = 0; k < batches_; ++k) {
    Rng offsets(p_.seed, p_.stage, ~uint64_t(k));  // streams no package id reaches
    spawnOffset_.push_back({offsets.uniform(), offsets.uniform()});
  }
  if (nEmit_ > 50000000) throw std::invalid_argument("run_stage: more than 5e7 packages");
  ledger_ = std::make_unique<VolumeLedger>(nEmit_ > 0 ? p_.volume : 0.0, validateEntrainment(p_));
  nEntrain_ = p_.entrainPositions.size();
  mover_->setSaltation(Saltation(ScourZones(p_.scourPoints, p_.scourSizes, p_.scourUStar,
                                            p_.scourThreshold, scourLaw(p_.scourLaw)),
                                 p_.scourThreshold, wind_, mover_->model().gravity, dx));
  Vec3d lo, hi;
  stageDomain(scene_, p_, mover_->bandWidth(), lo, hi);
  mover_->setDomain(lo, hi);
  pk_.reserve(size_t(std::min<uint64_t>(nEmit_ * 2 + 16, 1 << 24)));
  // A copy: task_arena::automatic has no definition a reference could bind to.
  const int threads = p_.threads > 0 ? p_.threads : int(tbb::task_arena::automatic);
  arena_ = std::make_unique<tbb::task_arena>(threads);
  deposition_ = std::make_unique<PackageDeposition>(scene_, p_, mover_->thetaAorRad(),
                                                    mover_->down(), *ledger_, st_, trace_, *arena_,
                                                    [this](const Rest& r) { spawnSlides(r); });
  if (p_.flux())
    flux_ = std::make_unique<FluxDeposition>(scene_, p_, mover_->thetaAorRad(), mover_->down(),
                                             *ledger_, st_, *arena_, *deposition_);
}

void StageRunner::emit(Package& pk, uint32_t id) {
  const MotionModel& model = mover_->model();
  pk.id = id;
  pk.rng = Rng(p_.seed, p_.stage, id);
  drawFlyerProperties(model, pk.rng, pk.f);
  // Spawn points follow the R2 low-discrepancy sequence (Roberts 2018) shifted by a random
  // offset per (seed, stage): uniform on the rectangle, and every part of it gets its share of
  // the packages to about one package (independent draws scatter by sqrt(N): 2 % on `flat`).
  // The flux deposition interleaves its batches, each its own sequence with its own shift, so
  // the batches are independent samples of the same deposit (randomised quasi-Monte Carlo).
  const uint64_t nb = uint64_t(batches_);
  pk.batch = p_.flux() ? int(emitted_ % nb) : -1;
  const auto& shift = spawnOffset_[p_.flux() ? size_t(pk.batch) : 0];
  const double k = double(emitted_ / nb + 1), g = 1.32471795724474602596;
  const double a = std::fmod(shift[0] + k / g, 1.0);
  const double b = std::fmod(shift[1] + k / (g * g), 1.0);
  pk.f.x = vec(p_.sourceOrigin) + vec(p_.sourceU) * a + vec(p_.sourceV) * b;
  const bool entrained = emitted_ >= nEmit_;
  if (entrained) pk.f.x = vec(p_.entrainPositions[emitted_ - nEmit_]);
  pk.anchor = pk.f.x;
  // Enter at equilibrium with the local wind: falling at terminal speed.
  pk.f.u = wind_.velocity(pk.f.x) + mover_->down() * model.terminalSpeed(pk.f.uMax);
  pk.volume = entrained ? p_.entrainVolumes[emitted_ - nEmit_] : pkgVolume_;
  if (!entrained) {
    snowfallOut_ += pk.volume;
    snowfallSq_ += pk.volume * pk.volume;
  }
  pk.radius = p_.packageRadius;
}

void StageRunner::spawnSlides(const Rest& r) {
  if (r.volume <= 0.0) return;
  if (r.generation > p_.maxGenerations) {
    deposition_->pack(r.volume, r.at);
    return;
  }
  // Split into slideSplit packages no smaller than minSlideRadius; a rest smaller than one
  // minimum package still travels as one, carrying less volume (no volume is dropped).
  const int count = int(std::clamp(std::floor(r.volume / vMin_), 1.0, double(p_.slideSplit)));
  const double v = r.volume / count;
  const double radius = std::max(p_.minSlideRadius, std::cbrt(3.0 * v / (4.0 * kPi)));
  Vec3d e1, e2;
  planeBasis(r.normal, e1, e2);
  for (int c = 0; c < count; ++c) {
    const uint32_t id = uint32_t(pk_.size());
    pk_.emplace_back();
    Package& pk = pk_.back();
    pk.id = id;
    pk.rng = Rng(p_.seed, p_.stage, id);
    drawFlyerProperties(mover_->model(), pk.rng, pk.f);
    const double ang = pk.rng.uniform(0.0, 2.0 * kPi);
    // On the collision plane at distance x1 from the impact (§3.5.2), half a voxel out.
    pk.f.x = r.at + (e1 * std::cos(ang) + e2 * std::sin(ang)) * r.x1 +
             r.normal * (0.5 * scene_.voxelSize());
    pk.anchor = pk.f.x;
    pk.f.u = Vec3d(0.0);
    pk.volume = v;
    pk.radius = radius;
    pk.generation = r.generation;
    pk.batch = r.batch;
    pk.mode = PackageMode::kSliding;
    // The rest of a stopped saltation stays put.
    pk.saltation = r.stopped ? SaltationHistory::kStopped : SaltationHistory::kNone;
    queue_.push_back(id);
    ++st_.slidePackages;
  }
}

void StageRunner::resolve(Package& pk, Event& ev) {
  if (ev.released) ++st_.released;
  st_.hops += ev.hops;
  st_.scourLandings += ev.landings;
  st_.saltationStops += ev.stops;
  trace_.slidePath(ev.path, pk.id);
  ++done_;
  switch (ev.kind) {
    case EventKind::kLeft:
      ledger_->left(pk.volume);
      trace_.left(ev.impact);
      break;
    case EventKind::kDiscard:
      trace_.discard(pk.f.x, pk.volume);
      ledger_->discard(pk.volume);
      ++st_.discardedPackages;
      ++st_.discardedSteps;
      break;
    case EventKind::kPack:
      deposition_->pack(pk.volume, ev.impact);
      break;
    case EventKind::kDeposit:
      if (flux_)
        flux_->settle(pk, ev);
      else
        deposition_->settle(pk, ev.deposit);
      ++st_.collisions;
      break;
    case EventKind::kSplit:
      if (ev.verdict == CollisionVerdict::kCancelled)
        ++st_.cancelled;
      else
        ++st_.unstable;
      spawnSlides(Rest{pk.volume, ev.impact, ev.normal, pk.radius, pk.generation + 1, pk.stopped(),
                       pk.batch});
      break;
  }
}

bool StageRunner::nextBatch(std::vector<uint32_t>& batch, size_t size, uint64_t limit) {
  // Waiting slide packages first, then new ones up to the @a limit-th, @a size at most.
  batch.clear();
  while (batch.size() < size && !queue_.empty()) {
    batch.push_back(queue_.front());
    queue_.pop_front();
  }
  while (batch.size() < size && emitted_ < limit) {
    const uint32_t id = uint32_t(pk_.size());
    pk_.emplace_back();
    emit(pk_.back(), id);
    ++emitted_;
    ++st_.packages;
    batch.push_back(id);
  }
  return !batch.empty();
}

void StageRunner::advance(const std::vector<uint32_t>& batch) {
  std::vector<Event> events(batch.size());
  const double dx = scene_.voxelSize();
  arena_->execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, batch.size(), 4),
                      [&](const tbb::blocked_range<size_t>& r) {
                        UnionField field(snows_, dx);
                        for (size_t i = r.begin(); i < r.end(); ++i)
                          mover_->advance(pk_[batch[i]], field, events[i]);
                      });
  });
  for (size_t i = 0; i < batch.size(); ++i) resolve(pk_[batch[i]], events[i]);
}

void StageRunner::report(bool force) {
  if (!progress_) return;
  const auto since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  if (!force && since(lastReport_) < 0.5) return;
  lastReport_ = Clock::now();
  Progress pr;
  pr.packagesDone = done_;
  pr.packagesTotal = nEmit_ + nEntrain_;
  pr.packagesEmitted = emitted_;
  pr.slidePackages = st_.slidePackages;
  pr.collisions = st_.collisions;
  pr.updates = st_.updates;
  pr.deposited = ledger_->deposited();
  pr.seconds = since(t0_);
  if (!progress_(pr)) throw Interrupted("run_stage interrupted");
}

StageStats StageRunner::run() {
  t0_ = lastReport_ = Clock::now();
  setUp();
  const double before = scene_.snowVolume();
  if (flux_)
    runFlux();
  else
    runPackages();
  ledger_->close(st_);
  if (flux_) st_.relativeError = relativeError(st_.errorCells);
  st_.levelSet = scene_.snowVolume() - before;
  st_.maxSlopeDeg = scene_.maxSlopeDeg();
  st_.voxels = scene_.voxelCount();
  st_.seconds = std::chrono::duration<double>(Clock::now() - t0_).count();
  report(true);
  return st_;
}

void StageRunner::runPackages() {
  std::vector<uint32_t> batch;
  for (;;) {
    if (nextBatch(batch, size_t(p_.updateEvery), nEmit_ + nEntrain_)) {
      advance(batch);
      if (deposition_->due()) deposition_->update();
      report(false);
      continue;
    }
    // Nothing left to advance: the last update may send rests out again.
    deposition_->update();
    if (!queue_.empty()) continue;
    deposition_->releaseCrumbs();
    if (!queue_.empty()) continue;
    break;
  }
}

StageStats runStage(Scene& scene, const Wind& wind, const StageParams& params,
                    const ProgressFn& progress, bool trace) {
  StageRunner runner(scene, wind, params, progress, trace);
  try {
    StageStats st = runner.run();
    scene.setLastStage(runner.releaseTrace(), runner.releaseUpdateLog(), runner.releaseSettles());
    return st;
  } catch (...) {
    scene.setLastStage(runner.releaseTrace(), runner.releaseUpdateLog(), runner.releaseSettles());
    throw;
  }
}

}  // namespace snow
