// Deepening of interior voxels by a local fast sweep. See interior_sweep.h.
#include "snow_core/interior_sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "snow_core/field.h"

namespace snow {

namespace {
/// First-order Godunov update of |grad D| = 1 (distance D = -phi) from the smaller neighbour
/// value on each axis, @a a (reordered in place).
double godunov(double a[3], double h) {
  std::sort(a, a + 3);
  double d = a[0] + h;
  if (d > a[1]) {
    d = 0.5 * (a[0] + a[1] + std::sqrt(std::max(0.0, 2 * h * h - (a[0] - a[1]) * (a[0] - a[1]))));
    if (d > a[2]) {
      const double s = a[0] + a[1] + a[2];
      const double q = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] - h * h;
      d = (s + std::sqrt(std::max(0.0, s * s - 3.0 * q))) / 3.0;
    }
  }
  return d;
}
}  // namespace

InteriorSweep sweepInterior(const FloatGrid& grid, std::vector<Coord>& voxels, double dx,
                            double w) {
  static const Coord kNb[6] = {Coord(1, 0, 0),  Coord(-1, 0, 0), Coord(0, 1, 0),
                               Coord(0, -1, 0), Coord(0, 0, 1),  Coord(0, 0, -1)};
  const float fw = float(w);
  std::sort(voxels.begin(), voxels.end());
  voxels.erase(std::unique(voxels.begin(), voxels.end()), voxels.end());
  FloatGrid::ConstAccessor acc = grid.getConstAccessor();
  std::vector<Coord> in;
  std::vector<float> before;
  for (const Coord& c : voxels) {
    const float v = acc.getValue(c);
    if (!(v < 0.0f) || v <= -fw) continue;
    bool interior = true;
    for (const Coord& nb : kNb)
      if (!(acc.getValue(c + nb) < 0.0f)) {
        interior = false;
        break;
      }
    if (!interior) continue;
    in.push_back(c);
    before.push_back(v);
  }
  // Sweep on flat arrays: each voxel's six neighbours are either swept voxels (an index into
  // `in`) or fixed values read once from the tree.
  const size_t m = in.size();
  std::vector<float> val(m, -fw), fixed(6 * m);
  std::vector<int64_t> idx(6 * m, -1);
  // `in` is sorted (a filter of the sorted voxels): find a neighbour by bisection.
  for (size_t n = 0; n < m; ++n)
    for (int q = 0; q < 6; ++q) {
      const Coord nc = in[n] + kNb[q];
      const auto it = std::lower_bound(in.begin(), in.end(), nc);
      if (it != in.end() && *it == nc)
        idx[6 * n + q] = int64_t(it - in.begin());
      else
        fixed[6 * n + q] = acc.getValue(nc);
    }
  auto neighbour = [&](size_t n, int q) {
    const int64_t i = idx[6 * n + q];
    return i >= 0 ? val[size_t(i)] : fixed[6 * n + q];
  };
  const int passes = 2 * int(std::ceil(w / dx)) + 4;
  for (int pass = 0; pass < passes; ++pass) {
    double change = 0.0;
    const bool fwd = (pass % 2) == 0;
    for (size_t k = 0; k < m; ++k) {
      const size_t n = fwd ? k : m - 1 - k;
      double a[3];
      for (int ax = 0; ax < 3; ++ax) {
        const double lo = -double(neighbour(n, 2 * ax));
        const double hi = -double(neighbour(n, 2 * ax + 1));
        a[ax] = std::min(lo, hi);
      }
      const double dnew = godunov(a, dx);
      const double dold = -double(val[n]);
      if (dnew < dold) {
        val[n] = -float(dnew);
        change = std::max(change, dold - dnew);
      }
    }
    if (change < 1e-6 * dx) break;
  }
  InteriorSweep out;
  out.swept = m;
  for (size_t n = 0; n < m; ++n) {
    const float v = std::max(std::min(val[n], before[n]), -fw);
    if (v != before[n]) out.deepened.push_back({in[n], before[n], v});
  }
  return out;
}

}  // namespace snow
