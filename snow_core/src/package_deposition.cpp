// What happens when a package settles, per package as the thesis does. See
// package_deposition.h.
#include "snow_core/package_deposition.h"

#include <chrono>
#include <cmath>

#include "snow_core/field.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;
// The repose relaxation starts where the central-difference normal reads steeper than the angle
// of repose by more than its scatter on a resolved face (an exact cone reads +0.4..+1.8 deg,
// test_core_scene), and cuts down to the angle of repose itself.
constexpr double kAvalancheTriggerRad = 2.5 * kPi / 180.0;
// Relaxation passes after an update at most (each shaves a face by the cone's depth).
constexpr int kRelaxPasses = 64;

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::vector<FloatGrid*> snowGrids(Scene& scene) {
  std::vector<FloatGrid*> out;
  for (size_t i = 0; i < scene.objectCount(); ++i) out.push_back(&scene.snow(i));
  return out;
}
}  // namespace

PackageDeposition::PackageDeposition(Scene& scene, const StageParams& p, double thetaAorRad,
                                     const Vec3d& down, VolumeLedger& ledger, StageStats& stats,
                                     TraceRecorder& trace, tbb::task_arena& arena, SpawnFn spawn)
    : scene_(scene),
      p_(p),
      thetaAorRad_(thetaAorRad),
      vMin_(packageVolume(p.minSlideRadius)),
      down_(down),
      ledger_(ledger),
      stats_(stats),
      trace_(trace),
      arena_(arena),
      spawn_(std::move(spawn)),
      updater_(snowGrids(scene), scene.voxelSize(), scene.halfWidth()) {
  for (size_t i = 0; i < scene.objectCount(); ++i) {
    snows_.push_back(&scene.snow(i));
    solids_.push_back(&scene.solid(i));
  }
  updater_.trackForRelax(p.avalancheDepth > 0.0);
}

void PackageDeposition::settle(const Package& pk, const Deposit& d) {
  buffer_.push_back(d);
  buffer_.back().package = pk.id;
  buffer_.back().generation = pk.generation;
  stopped_.push_back(pk.stopped());
}

void PackageDeposition::pack(double volume, const Vec3d& at) {
  UnionField field(snows_, scene_.voxelSize());
  Deposit d;
  d.impact = d.base = at;
  d.normal = -down_;
  d.radius = p_.packageRadius;
  d.height = p_.packageRadius * std::tan(0.5 * kPi - thetaAorRad_);
  d.object = int(field.nearest(at));
  d.smoothness = scene_.smoothness(size_t(d.object));
  d.volume = volume;
  const double gain = updater_.pack(d);
  const double dr = updater_.renormalize();
  ledger_.pack(volume, gain, dr);
  payDebt(updater_.lastRegion());
  ++stats_.packedPackages;
  trace_.pack(at, gain + dr);
}

void PackageDeposition::payDebt(const std::vector<Coord>& region) {
  if (ledger_.debt() > 0.0) ledger_.shaved(updater_.shave(solids_, region, ledger_.debt()));
}

void PackageDeposition::update() {
  if (buffer_.empty()) return;
  UpdateRecord rec;
  const auto t0 = Clock::now();
  const size_t written0 = updater_.writtenVoxels();
  std::vector<double> rest(buffer_.size());
  double gained = 0.0;
  for (size_t i = 0; i < buffer_.size(); ++i) {
    const double g = updater_.apply(buffer_[i]);
    gained += g;
    rest[i] = buffer_[i].volume - g;
    trace_.deposit(buffer_[i].impact, g);
  }
  rec.writeSeconds = since(t0);
  const auto t1 = Clock::now();
  const double dr = updater_.renormalize();
  rec.renormSeconds = since(t1);
  gained += dr;
  ledger_.deposit(gained);
  // Exact bookkeeping: what the level set did not gain goes back out as slide packages.
  // Over-gains (discretisation) and the renormalisation change are taken off the rests.
  const double scale = ledger_.restScale(rest, dr);
  for (size_t i = 0; i < buffer_.size(); ++i) {
    if (rest[i] <= 0.0) continue;
    const double v = rest[i] * scale;
    const Deposit& d = buffer_[i];
    if (v < 0.05 * vMin_) {  // discretisation crumbs: pool them
      poolCrumb(v, d.impact, d.normal, d.radius, d.generation + 1);
      continue;
    }
    spawn_(Rest{v, d.impact, d.normal, d.radius, d.generation + 1, bool(stopped_[i])});
  }
  payDebt(updater_.lastRegion());
  if (p_.avalancheDepth > 0.0) avalanche();
  rec.collisions = buffer_.size();
  rec.writtenVoxels = updater_.writtenVoxels() - written0;
  rec.renormalizedVoxels = updater_.renormalizedVoxels();
  rec.packagesSoFar = stats_.packages;
  rec.gained = gained;
  log_.push_back(rec);
  stats_.updateSeconds += rec.writeSeconds + rec.renormSeconds;
  ++stats_.updates;
  buffer_.clear();
  stopped_.clear();
}

std::vector<LocalLevelSetUpdater::Removal> PackageDeposition::avalanche() {
  // Where the update left the snow steeper than the angle of repose, the snow above the repose
  // slope comes down (thesis §3.4.2's slide packages carry it): the level set loses it, the
  // packages take exactly that volume, so the bookkeeping stays closed.
  const double alpha = 0.5 * kPi - thetaAorRad_, x1 = p_.packageRadius;
  // One pass cuts faces up to the cone's depth and shaves taller ones by a layer, and its cut
  // is itself checked by the next pass: pass until nothing is removed.
  std::vector<LocalLevelSetUpdater::Removal> all;
  for (int pass = 0; pass < kRelaxPasses; ++pass) {
    std::vector<LocalLevelSetUpdater::Removal> removals;
    arena_.execute([&] {
      removals = updater_.relax(solids_, down_, alpha, kAvalancheTriggerRad, p_.avalancheDepth * x1,
                                2.0 * x1);
    });
    if (removals.empty()) break;
    reEmit(removals);
    all.insert(all.end(), removals.begin(), removals.end());
  }
  return all;
}

void PackageDeposition::reEmit(const std::vector<LocalLevelSetUpdater::Removal>& removals) {
  const double x1 = p_.packageRadius;
  for (const auto& r : removals) {
    ledger_.avalanche(r.volume);
    ++stats_.avalanches;
    trace_.avalanche(r.at, r.volume);
    // Less than a minimum slide package: pooled with the rests' crumbs, which go out as one
    // package once they make a quarter of one (a package per crumb would carry a shape the grid
    // cannot hold, re-emitted generation after generation until it is packed).
    if (r.volume < vMin_)
      poolCrumb(r.volume, r.at, r.normal, x1, 1);
    else
      spawn_(Rest{r.volume, r.at, r.normal, x1, 1, false});
  }
}

void PackageDeposition::poolCrumb(double volume, const Vec3d& at, const Vec3d& n, double x1,
                                  int generation) {
  // Crumbs go out as one slide package once they make a quarter of a minimum one.
  ledger_.addCrumb(volume, at, n);
  if (ledger_.crumbs().volume >= 0.25 * vMin_) {
    const VolumeLedger::Crumbs c = ledger_.takeCrumbs();
    spawn_(Rest{c.volume, c.at, c.normal, x1, generation, false});
  }
}

void PackageDeposition::releaseCrumbs() {
  if (!(ledger_.crumbs().volume > 0.0)) return;
  const VolumeLedger::Crumbs c = ledger_.takeCrumbs();
  if (c.volume >= 1e-3 * vMin_)
    spawn_(Rest{c.volume, c.at, c.normal, p_.minSlideRadius, 1, false});
  else
    ledger_.discard(c.volume);
}

void PackageDeposition::packCrumbs() {
  // Packing pools what the grid cannot take: that remainder is discarded (booked), not sent out.
  const VolumeLedger::Crumbs c = ledger_.takeCrumbs();
  if (c.volume > 0.0) pack(c.volume, c.at);
  ledger_.discard(ledger_.takeCrumbs().volume);
}

}  // namespace snow
