// The angle-of-repose relaxation of the snow level sets (an avalanche step). See
// LocalLevelSetUpdater::relax in level_set_update.h.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "snow_core/field.h"
#include "snow_core/level_set_update.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;

/// The cone beneath a point (apex at the origin, axis down against @a up, flanks at atan of
/// @a tanA, @a height deep): its axis and rings every voxel down, points half a voxel apart.
std::vector<Vec3d> reposeCone(const Vec3d& up, double tanA, double height, double dx, int rings) {
  Vec3d e1, e2;
  planeBasis(up, e1, e2);
  std::vector<Vec3d> cone;
  for (int j = 1; j <= rings; ++j) {
    const double t = height * j / rings, r = t / tanA;
    cone.push_back(-up * t);
    const int m = std::max(6, int(std::ceil(2.0 * kPi * r / (0.5 * dx))));
    for (int q = 0; q < m; ++q) {
      const double a = 2.0 * kPi * q / m;
      cone.push_back(-up * t + (e1 * std::cos(a) + e2 * std::sin(a)) * r);
    }
  }
  return cone;
}

/// Where the erosion can act for a seed q: the offsets of the points p whose cone reaches q,
/// the up-pointing cone above q (one voxel of margin).
std::vector<Coord> coneReach(const Vec3d& up, double tanA, double height, double dx, int rings) {
  std::vector<Coord> reach;
  const int n = rings + 2;
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j)
      for (int k = -n; k <= n; ++k) {
        const Vec3d o = Vec3d(i, j, k) * dx;
        const double t = o.dot(up);
        if (t < -1.5 * dx || t > height + 1.5 * dx) continue;
        const double rho = (o - up * t).length();
        if (rho > std::max(0.0, t) / tanA + 1.5 * dx) continue;
        reach.emplace_back(i, j, k);
      }
  return reach;
}
}  // namespace

LocalLevelSetUpdater::ConeStencil::ConeStencil(const std::vector<Vec3d>& cone, double dx) {
  // From a voxel centre, a cone point's trilinear corners and weights are the same at every
  // voxel: gather the distinct corners once, and each cone point keeps its eight indices.
  std::vector<Coord> all;
  for (const Vec3d& k : cone) {
    const Vec3d s = k / dx;
    const Coord b(int(std::floor(s.x())), int(std::floor(s.y())), int(std::floor(s.z())));
    for (int c = 0; c < 8; ++c) all.push_back(b.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
  }
  offsets = all;
  std::sort(offsets.begin(), offsets.end());
  offsets.erase(std::unique(offsets.begin(), offsets.end()), offsets.end());
  for (size_t n = 0; n < cone.size(); ++n) {
    const Vec3d s = cone[n] / dx;
    Point q;
    q.fx = s.x() - std::floor(s.x());
    q.fy = s.y() - std::floor(s.y());
    q.fz = s.z() - std::floor(s.z());
    for (int c = 0; c < 8; ++c)
      q.corner[c] =
          int(std::lower_bound(offsets.begin(), offsets.end(), all[8 * n + c]) - offsets.begin());
    points.push_back(q);
  }
}

std::vector<LocalLevelSetUpdater::Removal> LocalLevelSetUpdater::relax(
    const std::vector<const FloatGrid*>& solids, const Vec3d& down, double alphaRad,
    double triggerRad, double height, double cell) {
  // A flux growth's region comes unique (a few million voxels): only a mix is sorted to dedupe.
  // The seeds' order does not matter: what the cone reaches from them is sorted below.
  if (!recentUnique_) {
    tbb::parallel_sort(recent_.begin(), recent_.end());
    recent_.erase(std::unique(recent_.begin(), recent_.end()), recent_.end());
  }
  recentUnique_ = true;  // empty from here on
  if (recent_.empty() || solids.size() != grids_.size()) {
    recent_.clear();
    return {};
  }
  const Vec3d up = -down.unitSafe();
  const double tanA = std::tan(alphaRad), cosT = std::cos(alphaRad + triggerRad);
  const std::vector<Coord> seeds = steepVoxels(up, cosT);
  recent_.clear();
  if (seeds.empty()) return {};
  const int rings = std::max(1, int(std::ceil(height / dx_ - 1e-9)));
  const std::vector<Vec3d> cone = reposeCone(up, tanA, height, dx_, rings);
  const std::vector<Coord> reach = coneReach(up, tanA, height, dx_, rings);
  std::vector<Coord> eval;
  eval.reserve(seeds.size() * reach.size());
  for (const Coord& q : seeds)
    for (const Coord& o : reach) eval.push_back(q + o);
  tbb::parallel_sort(eval.begin(), eval.end());
  eval.erase(std::unique(eval.begin(), eval.end()), eval.end());
  // Read the frozen field, then write.
  const std::vector<Change> changes = coneErosion(eval, ConeStencil(cone, dx_), solids);
  if (changes.empty()) return {};
  std::vector<Removal> out = writeErosion(changes, solids, up, cell);
  // Deterministic order (the cells' map's is not).
  std::sort(out.begin(), out.end(), [](const Removal& a, const Removal& b) {
    for (int i = 0; i < 3; ++i)
      if (a.at[i] != b.at[i]) return a.at[i] < b.at[i];
    return a.volume < b.volume;
  });
  return out;
}

std::vector<Coord> LocalLevelSetUpdater::steepVoxels(const Vec3d& up, double cosT) const {
  // Interface voxels steeper than the bound (central-difference normal, the one the collision
  // test and the slope measure read), facing up or not: a vertical or overhanging face of snow
  // (a deposit hanging over a solid's edge) has air under it, and is cut back like any other.
  // A solid's own faces are interface voxels too, but the erosion never goes below a solid.
  // Chunks of the sorted recent voxels in parallel, joined in order: the same seeds on any
  // thread count.
  constexpr size_t kChunk = size_t(1) << 14;
  const std::vector<const FloatGrid*> cgrids(grids_.begin(), grids_.end());
  const size_t n = recent_.size(), chunks = (n + kChunk - 1) / kChunk;
  std::vector<std::vector<Coord>> part(chunks);
  tbb::parallel_for(size_t(0), chunks, [&](size_t k) {
    UnionField uni(cgrids, dx_);
    for (size_t i = k * kChunk; i < std::min(n, (k + 1) * kChunk); ++i) {
      const Coord& c = recent_[i];
      if (!(std::fabs(uni.voxel(c)) < dx_)) continue;
      const Vec3d g(uni.voxel(c.offsetBy(1, 0, 0)) - uni.voxel(c.offsetBy(-1, 0, 0)),
                    uni.voxel(c.offsetBy(0, 1, 0)) - uni.voxel(c.offsetBy(0, -1, 0)),
                    uni.voxel(c.offsetBy(0, 0, 1)) - uni.voxel(c.offsetBy(0, 0, -1)));
      const double gl = g.length();
      if (!(gl > 1e-9)) continue;
      if (g.dot(up) / gl < cosT) part[k].push_back(c);
    }
  });
  std::vector<Coord> seeds;
  for (const auto& q : part) seeds.insert(seeds.end(), q.begin(), q.end());
  return seeds;
}

std::vector<LocalLevelSetUpdater::Change> LocalLevelSetUpdater::coneErosion(
    const std::vector<Coord>& voxels, const ConeStencil& cone,
    const std::vector<const FloatGrid*>& solids) const {
  const size_t grids = grids_.size(), corners = cone.offsets.size();
  const float w = float(w_);
  // Each voxel reads the frozen field only: in parallel, one accessor set per task.
  std::vector<float> eroded(voxels.size(), std::numeric_limits<float>::quiet_NaN());
  auto erode = [&](const tbb::blocked_range<size_t>& r) {
    std::vector<FloatGrid::ConstAccessor> snow, solid;
    for (size_t g = 0; g < grids; ++g) {
      snow.emplace_back(grids_[g]->tree());
      solid.emplace_back(solids[g]->tree());
    }
    std::vector<double> v(grids * corners);
    for (size_t n = r.begin(); n < r.end(); ++n) {
      const Coord& c = voxels[n];
      // A voxel whose snow is its solid in every grid cannot be cut (the cut never goes below
      // a solid): no cone to test.
      bool cuttable = false;
      float u0 = 0.0f;
      for (size_t g = 0; g < grids; ++g) {
        const float s = snow[g].getValue(c);
        cuttable = cuttable || s < solid[g].getValue(c);
        u0 = g == 0 ? s : std::min(u0, s);
      }
      if (!cuttable || !(u0 > -w) || !(u0 < w)) continue;
      for (size_t g = 0; g < grids; ++g)
        for (size_t i = 0; i < corners; ++i)
          v[g * corners + i] = snow[g].getValue(c + cone.offsets[i]);
      // The union's trilinear phi at each cone point (as UnionField::phi), its maximum.
      double m = u0;
      for (const ConeStencil::Point& q : cone.points) {
        double best = 0.0;
        for (size_t g = 0; g < grids; ++g) {
          const double* a = v.data() + g * corners;
          double cell[8];
          for (int k = 0; k < 8; ++k) cell[k] = a[q.corner[k]];
          const double phi = trilinear(cell, q.fx, q.fy, q.fz);
          if (g == 0 || phi < best) best = phi;
        }
        m = std::max(m, best);
      }
      if (m > double(u0) + 1e-6 * dx_) eroded[n] = float(std::min(m, w_));
    }
  };
  tbb::parallel_for(tbb::blocked_range<size_t>(0, voxels.size(), 64), erode);
  std::vector<Change> changes;
  for (size_t n = 0; n < voxels.size(); ++n)
    if (!std::isnan(eroded[n])) changes.push_back({voxels[n], eroded[n]});
  return changes;
}

bool LocalLevelSetUpdater::unresolvedGap(const Coord& c) {
  const double u = others(acc_.size(), c);
  if (!(u > 0.0)) return false;
  for (int a = 0; a < 3; ++a) {
    Coord e(0, 0, 0);
    e[a] = 1;
    const double lo = others(acc_.size(), c - e), hi = others(acc_.size(), c + e);
    if (!(lo < 0.0) || !(hi < 0.0)) continue;
    // The air of the linear interpolants from c to either neighbour, in voxels.
    if (u / (u - lo) + u / (u - hi) < kUnresolvedGap) return true;
  }
  return false;
}

std::vector<LocalLevelSetUpdater::Removal> LocalLevelSetUpdater::writeErosion(
    const std::vector<Change>& changes, const std::vector<const FloatGrid*>& solids,
    const Vec3d& up, double cell) {
  auto uni = [&](const Coord& c) { return others(acc_.size(), c); };
  const float w = float(w_);
  std::vector<FloatGrid::ConstAccessor> sacc;
  for (const FloatGrid* g : solids) sacc.emplace_back(g->tree());
  struct Cell {
    double volume = 0;
    Vec3d sum{0.0};
  };
  std::unordered_map<Coord, Cell, CoordHash> cells;
  const size_t grids = acc_.size();
  auto set = [&](size_t g, const Coord& c, float v) {
    if (v >= w)
      acc_[g].setValueOff(c, w);
    else
      acc_[g].setValueOn(c, v);
  };
  // Write every cut, keeping the old values, then take back the cuts that opened air the grid
  // does not resolve.
  std::vector<float> before(changes.size()), old(changes.size() * grids);
  std::vector<bool> changed(changes.size(), false);
  for (size_t n = 0; n < changes.size(); ++n) {
    const Change& ch = changes[n];
    before[n] = uni(ch.ijk);
    for (size_t g = 0; g < grids; ++g) {
      old[n * grids + g] = acc_[g].getValue(ch.ijk);
      // Never below the solid: the snow grid is snow union solid.
      const float nv = std::max(old[n * grids + g], std::min(ch.value, sacc[g].getValue(ch.ijk)));
      if (!(nv > old[n * grids + g])) continue;
      set(g, ch.ijk, nv);
      changed[n] = true;
    }
  }
  for (size_t n = 0; n < changes.size(); ++n) {
    if (!changed[n] || !unresolvedGap(changes[n].ijk)) continue;
    for (size_t g = 0; g < grids; ++g) set(g, changes[n].ijk, old[n * grids + g]);
    changed[n] = false;
  }
  for (size_t n = 0; n < changes.size(); ++n) {
    if (!changed[n]) continue;
    const Change& ch = changes[n];
    // The cut is new surface: the next relax() checks it (a face taller than the cone is
    // shaved a layer per pass). Its new interface runs between a cut voxel and the uncut ones
    // beside it, which may now be the steep side: both are checked.
    if (trackRecent_) {
      recentUnique_ = false;
      recent_.push_back(ch.ijk);
      for (const Coord& o : {Coord(1, 0, 0), Coord(-1, 0, 0), Coord(0, 1, 0), Coord(0, -1, 0),
                             Coord(0, 0, 1), Coord(0, 0, -1)})
        recent_.push_back(ch.ijk + o);
    }
    const double lost = (heaviside(before[n]) - heaviside(uni(ch.ijk))) * dx_ * dx_ * dx_;
    if (!(lost > 0.0)) continue;
    const Vec3d p(ch.ijk.x() * dx_, ch.ijk.y() * dx_, ch.ijk.z() * dx_);
    const Coord key(int(std::floor(p.x() / cell)), int(std::floor(p.y() / cell)),
                    int(std::floor(p.z() / cell)));
    Cell& cl = cells[key];
    cl.volume += lost;
    cl.sum += p * lost;
  }
  const std::vector<const FloatGrid*> cgrids(grids_.begin(), grids_.end());
  UnionField after(cgrids, dx_);
  std::vector<Removal> out;
  for (const auto& kv : cells) {
    Removal r;
    r.volume = kv.second.volume;
    r.at = kv.second.sum / kv.second.volume;
    // Onto the new surface (the removed snow's centroid may lie voxels above it).
    for (int it = 0; it < 3; ++it) {
      const Vec3d g = after.grad(r.at);
      const double gl2 = g.lengthSqr();
      if (!(gl2 > 0.04)) break;
      r.at -= g * (after.phi(r.at) / gl2);
    }
    const Vec3d g = after.grad(r.at);
    r.normal = g.length() > 1e-6 ? g.unitSafe() : up;
    out.push_back(r);
  }
  return out;
}

}  // namespace snow
