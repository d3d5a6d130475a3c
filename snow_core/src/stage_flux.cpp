// The sub-steps of a stage with the flux deposition (flux_deposition.h): shares of the packages
// traced against the frozen snow, each followed by one growth; the package count a target
// error asks for; the stage's Monte-Carlo error. See stage.h.
#include <algorithm>
#include <cmath>

#include "snow_core/stage.h"

namespace snow {

namespace {
Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }
}  // namespace

void StageRunner::runFlux() {
  // Rounds: a share of the packages traced against the frozen snow, then one growth. After the
  // last share, at most kSettleRounds settle what the angle-of-repose relaxation shed and the
  // crumbs; a closing round without relaxation settles the last slides, and the crumbs left
  // then are packed where they are. So a stage takes at most subSteps + kSettleRounds + 1
  // growths, each of a bounded number of passes (flux_deposit.h), and every round's tracing
  // ends (a rest's slide packages are packed after maxGenerations).
  constexpr int kSettleRounds = 8;
  const size_t size = std::max<size_t>(size_t(p_.updateEvery), 4096);
  const int steps = p_.subSteps, closing = steps + kSettleRounds;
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
    flux_->update(round < closing);
    report(false);
    if (emitted_ < nEmit_ + nEntrain_ || !queue_.empty() || round == closing) continue;
    deposition_->releaseCrumbs();
    if (!queue_.empty()) continue;
    break;
  }
  deposition_->packCrumbs();
}

void StageRunner::adaptPackageCount() {
  // The first sub-step is the pilot: its deposit's relative error e1 with n1 packages says how
  // many the stage needs, N = n1 (e1 / target)^2, as the error falls with 1/sqrt(N). Each
  // later share but the last measures again with all the packages so far and may add more:
  // the pilot's few packages a cell read the error low (on houses, 0.103 reached for 0.087).
  if (emitted_ == 0 || emitted_ > nEmit_) return;  // no pilot, or entrained packages are out
  uint64_t cells = 0;
  const double e1 = relativeError(cells);
  if (!(e1 > 0.0)) return;
  const double need = std::ceil(double(emitted_) * (e1 / p_.targetError) * (e1 / p_.targetError));
  if (need > double(p_.maxPackages)) st_.packagesNeeded = uint64_t(std::min(need, 1e15));
  const uint64_t total = uint64_t(std::clamp(need, double(nEmit_), double(p_.maxPackages)));
  if (total <= nEmit_) return;
  pkgVolume_ = (p_.volume - snowfallOut_) / double(total - emitted_);
  nEmit_ = total;
}

uint64_t StageRunner::pilotFloor() const {
  // A cell the pilot reaches with a few packages, all of one batch, reads a relative error of
  // exactly 1 whatever the convergence, and the stage would ask for (1 / target)^2 times the
  // pilot. So the pilot brings at least kPilotPerCell packages to every errorCell cell of the
  // source: enough that each of its batches puts some in most cells.
  constexpr double kPilotPerCell = 16.0;
  const double area = vec(p_.sourceU).cross(vec(p_.sourceV)).length();
  const double cells = area / (p_.errorCell * p_.errorCell);
  const double floor = std::ceil(kPilotPerCell * cells) * double(p_.subSteps);
  return uint64_t(std::min(floor, double(p_.maxPackages)));
}

double StageRunner::relativeError(uint64_t& cells) const {
  // Snow-covered: a tenth of what the snowfall's mean depth puts in a cell.
  const double area = vec(p_.sourceU).cross(vec(p_.sourceV)).length();
  const double c = p_.errorCell;
  const double covered = area > 0.0 ? 0.1 * p_.volume / area * c * c : 0.0;
  return snow::relativeError(flux_->settles(), c, covered, cells);
}

}  // namespace snow
