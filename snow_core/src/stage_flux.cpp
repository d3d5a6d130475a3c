// The sub-steps of a stage with the flux deposition (flux_deposition.h): shares of the packages
// traced against the frozen snow, each followed by one growth; the package count a target
// error asks for; the stage's Monte-Carlo error. See stage.h.
#include <algorithm>
#include <cmath>
#include <limits>

#include "snow_core/stage.h"

namespace snow {

namespace {
Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }
/// The source rectangle's area [m^2].
double sourceArea(const StageParams& p) { return vec(p.sourceU).cross(vec(p.sourceV)).length(); }
}  // namespace

void StageRunner::runFlux() {
  // Rounds: a share of the packages traced against the frozen snow, then one growth. After the
  // last share, at most kSettleRounds settle what the angle-of-repose relaxation shed, the
  // crumbs and what crowded past the last share's cap (flux_deposition.h); a closing round without
  // relaxation settles the last slides, and the crumbs left then are packed where they are. So a
  // stage takes at most steps_ + kSettleRounds + 1 growths, each of a bounded number of passes
  // (flux_deposit.h), and every round's tracing ends (a rest's slide packages are packed after
  // maxGenerations).
  constexpr int kSettleRounds = 8;
  const size_t size = std::max<size_t>(size_t(p_.updateEvery), 4096);
  const int steps = steps_, closing = steps + kSettleRounds;
  std::vector<uint32_t> batch;
  for (int round = 0; round <= closing; ++round) {
    const uint64_t total = nEmit_ + nEntrain_;
    const uint64_t limit =
        round + 1 >= steps
            ? total
            : std::min(total, uint64_t(std::ceil(double(total) * (round + 1) / steps)));
    while (nextBatch(batch, size, limit)) {
      advance(batch);
      report(false);
    }
    if (round + 1 < steps && p_.targetError > 0.0) adaptPackageCount();
    flux_->update(round < steps     ? FluxRound::share
                  : round < closing ? FluxRound::settle
                                    : FluxRound::closing);
    report(false);
    if (emitted_ < nEmit_ + nEntrain_ || !queue_.empty() || flux_->pending() || round == closing)
      continue;
    deposition_->releaseCrumbs();
    if (!queue_.empty()) continue;
    break;
  }
  deposition_->packCrumbs();
  flux_->close();
}

void StageRunner::adaptPackageCount() {
  // A deposit's variance is the sum of its packages' squared volumes (times what the geometry
  // makes of each), so with W and Q = sum v^2 emitted so far reading a relative error e, all of
  // the snowfall V would read e sqrt(Q_f / Q) W / V with Q_f in all. The target t asks for
  // Q_f = Q (t V / (e W))^2, and the m packages left, sharing V - W, add (V - W)^2 / m. With
  // equal packages this is N = n (e / t)^2; unlike that rule it also counts the earlier
  // packages' weight when the count changed after them (the pilot's were heavier). The first
  // sub-step is the pilot; each later share but the last measures again.
  if (emitted_ == 0 || emitted_ > nEmit_) return;  // no pilot, or entrained packages are out
  uint64_t cells = 0;
  const double e = relativeError(cells);
  const double V = p_.volume, W = snowfallOut_, Q = snowfallSq_, left = V - W;
  if (!(e > 0.0) || !(left > 0.0) || !(W > 0.0)) return;
  const double r = p_.targetError * V / (e * W);
  const double budget = Q * (r * r - 1.0);  // what the packages left may add to Q
  const double need = budget > 0.0 ? double(emitted_) + std::ceil(left * left / budget)
                                   : std::numeric_limits<double>::infinity();
  if (need > double(p_.maxPackages)) st_.packagesNeeded = uint64_t(std::min(need, 1e15));
  const double least = double(std::max(nAsked_, emitted_ + 1));
  const uint64_t total = uint64_t(std::clamp(need, least, std::max(least, double(p_.maxPackages))));
  pkgVolume_ = left / double(total - emitted_);
  nEmit_ = total;
}

int StageRunner::fluxSteps() const {
  // A growth's thick spots over the band's half width wait for later growths (flux_deposit.h),
  // and thick growths make steep, rough snow for the relaxation to cut: a deep snowfall (ten
  // voxels a stage on flat ground put 43 % of its snow over the cap in four growths) takes
  // more, thinner growths instead, each of about two passes of the level set.
  constexpr double kLayerPerGrowth = 0.5;
  constexpr int kMaxSteps = 256;
  const double area = sourceArea(p_);
  if (!(area > 0.0) || !(p_.volume > 0.0)) return p_.subSteps;
  const double layer = p_.volume / area / scene_.voxelSize();  // voxels
  const double need = std::ceil(layer / kLayerPerGrowth);
  return std::max(p_.subSteps, int(std::min(need, double(kMaxSteps))));
}

uint64_t StageRunner::pilotFloor() const {
  // The stage's first count, of which the pilot carries 1/steps_. n packages of equal volume
  // in a cell read a relative error of about 1/sqrt(n) (Poisson), so the stage needs about
  // cells / target^2: with that count the pilot's packages weigh what the later ones will, and
  // its noise is its share of the target's. And at least kPilotPerCell a cell in the pilot: a
  // cell of a few packages, all of one batch, reads a relative error of exactly 1 whatever the
  // convergence.
  constexpr double kPilotPerCell = 16.0;
  const double area = sourceArea(p_);
  const double cells = area / (p_.errorCell * p_.errorCell);
  const double poisson = cells / (p_.targetError * p_.targetError);
  const double floor = std::max(kPilotPerCell * cells * double(steps_), poisson);
  return uint64_t(std::min(std::ceil(floor), double(p_.maxPackages)));
}

double StageRunner::relativeError(uint64_t& cells) const {
  // Snow-covered: a tenth of what the snowfall's mean depth puts in a cell.
  const double area = sourceArea(p_);
  const double c = p_.errorCell;
  const double covered = area > 0.0 ? 0.1 * p_.volume / area * c * c : 0.0;
  return snow::relativeError(flux_->settles(), c, covered, cells);
}

}  // namespace snow
