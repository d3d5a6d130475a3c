// Local growth of the snow level sets by buffered deposits. See level_set_update.h; the
// angle-of-repose relaxation is in level_set_relax.cpp.
#include "snow_core/level_set_update.h"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "snow_core/field.h"
#include "snow_core/interior_sweep.h"

namespace snow {

LocalLevelSetUpdater::LocalLevelSetUpdater(const std::vector<FloatGrid*>& snow, double voxelSize,
                                           double halfWidth)
    : grids_(snow), dx_(voxelSize), w_(halfWidth * voxelSize), changed_(snow.size()) {
  // Inactive values must equal the background exactly (checkLevelSet test 8).
  if (!grids_.empty()) w_ = grids_[0]->background();
  acc_.reserve(snow.size());
  for (FloatGrid* g : grids_) acc_.emplace_back(g->tree());
}

double LocalLevelSetUpdater::heaviside(double phi) const {
  return std::clamp(0.5 - phi / dx_, 0.0, 1.0);
}

float LocalLevelSetUpdater::others(size_t object, const Coord& ijk) {
  float m = std::numeric_limits<float>::max();
  for (size_t g = 0; g < acc_.size(); ++g)
    if (g != object) m = std::min(m, acc_[g].getValue(ijk));
  return m;
}

double LocalLevelSetUpdater::write(const Deposit& d, std::vector<Rec>& recs,
                                   std::vector<Coord>& touched) {
  const DepositShape shape(d);
  Vec3d lo, hi;
  shape.bounds(w_ + dx_, lo, hi);
  const float w = float(w_);
  auto& acc = acc_[d.object];
  double gain = 0.0;
  const int i0 = int(std::floor(lo.x() / dx_)), i1 = int(std::ceil(hi.x() / dx_));
  const int j0 = int(std::floor(lo.y() / dx_)), j1 = int(std::ceil(hi.y() / dx_));
  const int k0 = int(std::floor(lo.z() / dx_)), k1 = int(std::ceil(hi.z() / dx_));
  const double zmax = d.height + w_, rmax = d.radius + w_;
  for (int i = i0; i <= i1; ++i)
    for (int j = j0; j <= j1; ++j)
      for (int k = k0; k <= k1; ++k) {
        double rho, z;
        if (!shape.localWithin(Vec3d(i * dx_, j * dx_, k * dx_), -w_ - d.skirt, zmax, rmax, rho, z))
          continue;
        const Coord ijk(i, j, k);
        const float old = acc.getValue(ijk);
        if (old <= -w) continue;  // already deep inside
        const double keep = std::min(double(old), w_);
        // Most voxels of the box are left as they are: decide those without the exact distance.
        const bool unchanged =
            shape.lowerBound(rho, z) >= keep + 1e-9 * dx_ || shape.sdfLocal(rho, z) >= keep;
        if (unchanged) {
          // Unchanged but inside: it may now be buried under the deposit (a stale small
          // |phi| that would read as a ghost interface), so renormalise it too.
          if (old < 0.0f && old > -2.0f * float(dx_)) touched.push_back(ijk);
          continue;
        }
        const float nv = std::max(float(shape.sdfLocal(rho, z)), -w);
        recs.push_back({ijk, old, acc.isValueOn(ijk)});
        if (nv <= -w)
          acc.setValueOff(ijk, -w);
        else
          acc.setValueOn(ijk, nv);
        const float m = others(d.object, ijk);
        gain += heaviside(std::min(nv, m)) - heaviside(std::min(old, m));
      }
  return gain * dx_ * dx_ * dx_;
}

void LocalLevelSetUpdater::undo(size_t object, const std::vector<Rec>& recs) {
  auto& acc = acc_[object];
  for (auto it = recs.rbegin(); it != recs.rend(); ++it) {
    if (it->on)
      acc.setValueOn(it->ijk, it->old);
    else
      acc.setValueOff(it->ijk, it->old);
  }
}

void LocalLevelSetUpdater::keep(size_t object, const std::vector<Rec>& recs,
                                const std::vector<Coord>& touched) {
  auto& ch = changed_[object];
  for (const Rec& r : recs) ch.push_back(r.ijk);
  ch.insert(ch.end(), touched.begin(), touched.end());
  if (trackRecent_) {
    for (const Rec& r : recs) recent_.push_back(r.ijk);
    recentUnique_ = recentUnique_ && recs.empty();
  }
  written_ += recs.size();
}

double LocalLevelSetUpdater::pack(Deposit& d) {
  // Bisection on a scale of the shape (radius and height together): the gain grows with it.
  d.skirt = dx_;
  const double x1 = d.radius, h = d.height;
  std::vector<Rec> recs;
  std::vector<Coord> touched;
  auto tryScale = [&](double s, bool renormalized) {
    undo(d.object, recs);
    recs.clear();
    touched.clear();
    d.radius = x1 * s;
    d.height = h * s;
    return renormalized ? writeRenormalized(d, recs, touched) : write(d, recs, touched);
  };
  auto within = [&](double g) { return g <= d.volume && g >= 0.9 * d.volume; };
  double gain = 0.0;
  auto bisect = [&](double& lo, double& hi, bool renormalized) {
    for (int it = 0; it < 24 && !within(gain); ++it) {
      const double mid = 0.5 * (lo + hi);
      gain = tryScale(mid, renormalized);
      (gain > d.volume ? hi : lo) = mid;
    }
  };
  // First on the gain of what is written, which is cheap; then on the gain after the
  // renormalisation of what the shape buried, which can only be more, from the scale found.
  double lo = 0.0, hi = 1.0;
  gain = tryScale(hi, false);
  // Grow until it holds the volume, to at most 64 voxels across (a larger rest is left to the
  // caller rather than written over half the scene).
  for (int it = 0; it < 12 && gain < d.volume && x1 * hi * 1.5 < 32.0 * dx_; ++it) {
    lo = hi;
    hi *= 1.5;
    gain = tryScale(hi, false);
  }
  bisect(lo, hi, false);
  const double s = gain > d.volume ? lo : d.radius / x1;
  gain = s > 0.0 ? tryScale(s, true) : 0.0;
  if (gain > d.volume) {
    hi = s;
    lo = 0.0;
    bisect(lo, hi, true);
    if (gain > d.volume) gain = lo > 0.0 ? tryScale(lo, true) : 0.0;
  }
  if (gain == 0.0) {
    undo(d.object, recs);
    recs.clear();
    touched.clear();
  }
  keep(d.object, recs, touched);
  return gain;
}

double LocalLevelSetUpdater::writeRenormalized(const Deposit& d, std::vector<Rec>& recs,
                                               std::vector<Coord>& touched) {
  const double written = write(d, recs, touched);
  std::vector<Coord> region;
  region.reserve(recs.size() + touched.size());
  for (const Rec& r : recs) region.push_back(r.ijk);
  region.insert(region.end(), touched.begin(), touched.end());
  return written + sweep(size_t(d.object), region, &recs);
}

double LocalLevelSetUpdater::apply(Deposit& d) {
  d.skirt = dx_;
  std::vector<Rec> recs;
  std::vector<Coord> touched;
  double gain = write(d, recs, touched);
  // Never gain more than the package carried: shrink h (gain is ~linear in h) and rewrite.
  for (int it = 0; it < 4 && gain > d.volume * (1.0 + 1e-6) && gain > 0.0; ++it) {
    undo(d.object, recs);
    recs.clear();
    touched.clear();
    d.height *= d.volume / gain * (1.0 - 1e-4);
    gain = write(d, recs, touched);
  }
  keep(d.object, recs, touched);
  return gain;
}

void LocalLevelSetUpdater::written(const std::vector<Coord>& voxels) {
  for (auto& a : acc_) a.clear();
  if (!trackRecent_) return;
  recentUnique_ = recent_.empty();
  recent_.insert(recent_.end(), voxels.begin(), voxels.end());
}

double LocalLevelSetUpdater::renormalize() {
  double delta = 0.0;
  renormalized_ = 0;
  lastRegion_.clear();
  for (size_t o = 0; o < grids_.size(); ++o) {
    auto& ch = changed_[o];
    if (ch.empty()) continue;
    delta += sweep(o, ch, nullptr);
    lastRegion_.insert(lastRegion_.end(), ch.begin(), ch.end());
    ch.clear();
  }
  return delta;
}

double LocalLevelSetUpdater::shave(const std::vector<const FloatGrid*>& solids,
                                   std::vector<Coord> voxels, double volume) {
  if (!(volume > 0.0) || voxels.empty() || solids.size() != grids_.size()) return 0.0;
  tbb::parallel_sort(voxels.begin(), voxels.end());
  voxels.erase(std::unique(voxels.begin(), voxels.end()), voxels.end());
  const size_t n = grids_.size(), m = voxels.size();
  std::vector<FloatGrid::ConstAccessor> solid;
  for (const FloatGrid* g : solids) solid.emplace_back(g->tree());
  std::vector<float> phi(m * n), cap(m * n);
  // Only voxels whose union reads within a raise of a voxel of the ramp can change the measure.
  std::vector<size_t> ramp;
  double before = 0.0;
  for (size_t v = 0; v < m; ++v) {
    float u = std::numeric_limits<float>::max();
    for (size_t o = 0; o < n; ++o) {
      phi[v * n + o] = acc_[o].getValue(voxels[v]);
      cap[v * n + o] = std::min(solid[o].getValue(voxels[v]), float(w_));
      u = std::min(u, phi[v * n + o]);
    }
    if (u > -1.5 * dx_ && u < 0.5 * dx_) {
      ramp.push_back(v);
      before += heaviside(u);
    }
  }
  auto raised = [&](size_t i, double delta) {
    return std::max(phi[i], std::min(float(phi[i] + delta), cap[i]));
  };
  // The loss grows with the raise, piecewise linearly: bisect for it.
  auto loss = [&](double delta) {
    double after = 0.0;
    for (size_t v : ramp) {
      float u = std::numeric_limits<float>::max();
      for (size_t o = 0; o < n; ++o) u = std::min(u, raised(v * n + o, delta));
      after += heaviside(u);
    }
    return (before - after) * dx_ * dx_ * dx_;
  };
  double lo = 0.0, hi = dx_, got = loss(hi);
  if (got > volume) {
    got = 0.0;
    for (int it = 0; it < 48 && got < volume * (1.0 - 1e-9); ++it) {
      const double mid = 0.5 * (lo + hi), l = loss(mid);
      if (l > volume) {
        hi = mid;
      } else {
        lo = mid;
        got = l;
      }
    }
    hi = lo;
  }
  for (size_t v = 0; v < m; ++v)
    for (size_t o = 0; o < n; ++o) {
      const float nv = raised(v * n + o, hi);
      if (nv == phi[v * n + o]) continue;
      if (nv >= float(w_))
        acc_[o].setValueOff(voxels[v], float(w_));
      else
        acc_[o].setValueOn(voxels[v], nv);
    }
  return got;
}

double LocalLevelSetUpdater::sweep(size_t o, std::vector<Coord>& ch, std::vector<Rec>* recs) {
  const InteriorSweep sw = sweepInterior(*grids_[o], ch, dx_, w_);
  auto& acc = acc_[o];
  double delta = 0.0;
  for (const InteriorSweep::Deepened& d : sw.deepened) {
    if (recs) recs->push_back({d.ijk, d.before, acc.isValueOn(d.ijk)});
    if (d.after <= -float(w_))
      acc.setValueOff(d.ijk, -float(w_));
    else
      acc.setValueOn(d.ijk, d.after);
    const float mo = others(o, d.ijk);
    delta += heaviside(std::min(d.after, mo)) - heaviside(std::min(d.before, mo));
  }
  renormalized_ += sw.swept;
  return delta * dx_ * dx_ * dx_;
}

}  // namespace snow
