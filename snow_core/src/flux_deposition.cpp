// What happens when a package settles, done by accumulated flux. See flux_deposition.h.
#include "snow_core/flux_deposition.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace snow {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
// The layer holds its volume as far as the smeared delta measures its area: the difference is
// grown (or taken back) on the same pattern this many times at most, to this tolerance.
constexpr int kCorrections = 3;
constexpr double kCorrectionTolerance = 1e-4;
}  // namespace

FluxDeposition::FluxDeposition(Scene& scene, const StageParams& p, double thetaAorRad,
                               const Vec3d& down, VolumeLedger& ledger, StageStats& stats,
                               tbb::task_arena& arena, PackageDeposition& packages)
    : scene_(scene),
      p_(p),
      ledger_(ledger),
      stats_(stats),
      arena_(arena),
      packages_(packages),
      acc_(scene.objectCount(), scene.voxelSize()) {
  for (size_t i = 0; i < scene.objectCount(); ++i) {
    snows_.push_back(&scene.snow(i));
    solids_.push_back(&scene.solid(i));
  }
  settings_.kernelRadius = p.kernelRadius * scene.voxelSize();
  settings_.maxPass = 1.0 * scene.voxelSize();
  // A layer reaches at most the band's half width out from the surface (spreadFlux extends
  // it no further), and no thicker than one kernel's bump can stand: the biweight bump
  // A (1 - d^2/R^2)^2 is steepest at d = R/sqrt(3), with slope 8A / (3 sqrt(3) R), so it
  // holds the angle of repose while A <= (3 sqrt(3) / 8) R tan(90 deg - theta_AOR). Thicker
  // crowds wait for a later growth, or are piled (update()).
  const double reposeBump =
      3.0 * std::sqrt(3.0) / 8.0 * settings_.kernelRadius / std::tan(thetaAorRad);
  settings_.thicknessCap = std::min(double(scene.snow(0).background()), reposeBump);
  settings_.up = -down;
  settings_.minUp = std::sin(thetaAorRad);
  settles_.batches = p.batches;
}

void FluxDeposition::settle(const Package& pk, const Event& ev) {
  acc_.add(size_t(ev.deposit.object), ev.impact, ev.objectNormal, pk.volume);
  settles_.add(ev.impact, pk.volume, pk.batch);
  lastAt_ = ev.impact;
  lastNormal_ = ev.normal;
}

void FluxDeposition::update(FluxRound round) {
  // What crowded past the last share's cap grows with this growth's settles.
  for (const FluxRest& w : waiting_) acc_.add(w.object, w.at, w.normal, w.volume);
  waiting_.clear();
  if (acc_.empty()) return;
  const auto t0 = Clock::now();
  FluxLayer layer;
  FluxGrowth g;
  arena_.execute([&] {
    layer = spreadFlux(snows_, acc_, settings_);
    g = growLayer(snows_, solids_, layer, settings_.maxPass, regionVolume(snows_, layer));
  });
  const double placed = layer.spread;
  double gained = g.gain;
  stats_.growthPasses += uint64_t(g.passes);
  // The layer holds its volume as far as the smeared delta measures its area, less what the
  // grid gained beyond the volume before it (the debt, mostly the interior renormalisation
  // after packed shapes): the difference is grown (or taken back) on the same pattern, a
  // bounded number of times.
  const double target = std::max(0.0, placed - ledger_.debt());
  for (int it = 0; it < kCorrections && placed > 0.0 &&
                   std::fabs(target - gained) > kCorrectionTolerance * placed;
       ++it) {
    const double scale = (target - gained) / placed;
    arena_.execute(
        [&] { g = growLayer(snows_, solids_, layer, settings_.maxPass, g.volume, scale); });
    gained += g.gain;
    stats_.growthPasses += uint64_t(g.passes);
  }
  ledger_.deposit(gained);
  // What the measure still misses pays the debt, and the rest goes out again with the crumbs;
  // an over-gain is a debt.
  ledger_.rest(placed - gained, lastAt_, lastNormal_);
  acc_.clear();
  packages_.written(layer.region);
  grown_ = std::move(layer.region);
  for (const FluxRest& s : layer.strays) {
    stats_.stray += s.volume;
    packages_.pack(s.volume, s.at);
  }
  // Where a share's settles crowded past the cap, the rest waits for the next growth, which
  // starts from the surface this one raised: a drift at a wall's foot builds up layer by layer,
  // as the level set can hold it. What still crowds after the shares (the relaxation's slides
  // gathering at a foot) is piled where it settled, as the per-package deposition builds a
  // drift: grown a cap a round instead, a crowd that the settle rounds do not drain would be
  // piled at the closing round, and stand steeper than the angle of repose with no relaxation
  // after it.
  double over = 0.0;
  for (const FluxRest& r : layer.over) over += r.volume;
  if (round == FluxRound::share) {
    waiting_ = std::move(layer.over);
    stats_.deferred += over;
  } else {
    for (const FluxRest& r : layer.over) packages_.pack(r.volume, r.at);
    stats_.piled += over;
  }
  if (round != FluxRound::closing && p_.avalancheDepth > 0.0)
    for (const auto& r : packages_.avalanche()) settles_.add(r.at, -r.volume, -1);
  ++stats_.updates;
  ++stats_.subSteps;
  stats_.updateSeconds += since(t0);
}

void FluxDeposition::close() {
  // Each growth pays the last one's over-gain by growing less; after the last, none follows.
  packages_.payDebt(grown_);
  grown_.clear();
}

}  // namespace snow
