#pragma once
/// @file field.h
/// @brief Read-only view of the union (minimum) of several narrow-band level sets on one
/// transform: what collisions and sliding see (the union over all objects of their snow).
/// @details One instance per thread: it owns value accessors, which are not thread-safe.
/// Requires every grid to use the same uniform linear transform with voxel centres at
/// integer multiples of the voxel size (Scene guarantees it).

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace snow {

using openvdb::Coord;
using openvdb::FloatGrid;
using Vec3d = openvdb::math::Vec3d;

/// One-voxel linear-ramp Heaviside of a level set value: exact for a plane at any offset. The
/// measure every snow volume and deposit gain is summed with.
inline double rampHeaviside(double phi, double dx) { return std::clamp(0.5 - phi / dx, 0.0, 1.0); }

/// Trilinear blend of the eight corners @a v of a cell (index bit 0 steps x, bit 1 y, bit 2 z)
/// at fractions (@a fx, @a fy, @a fz) across it.
inline double trilinear(const double v[8], double fx, double fy, double fz) {
  const double x00 = v[0] + fx * (v[1] - v[0]), x10 = v[2] + fx * (v[3] - v[2]);
  const double x01 = v[4] + fx * (v[5] - v[4]), x11 = v[6] + fx * (v[7] - v[6]);
  const double y0 = x00 + fy * (x10 - x00), y1 = x01 + fy * (x11 - x01);
  return y0 + fz * (y1 - y0);
}

/// Hash of a voxel coordinate, for unordered containers of voxels.
struct CoordHash {
  size_t operator()(const Coord& c) const {
    return size_t(c.x()) * 73856093u ^ size_t(c.y()) * 19349663u ^ size_t(c.z()) * 83492791u;
  }
};

class UnionField {
 public:
  UnionField(const std::vector<const FloatGrid*>& grids, double voxelSize)
      : dx_(voxelSize), inv_(1.0 / voxelSize) {
    acc_.reserve(grids.size());
    for (const FloatGrid* g : grids) acc_.emplace_back(g->tree());
  }

  double voxelSize() const { return dx_; }
  size_t size() const { return acc_.size(); }

  /// Minimum over grids of the voxel value at @a ijk.
  float voxel(const Coord& ijk) {
    float v = acc_[0].getValue(ijk);
    for (size_t g = 1; g < acc_.size(); ++g) v = std::min(v, acc_[g].getValue(ijk));
    return v;
  }
  /// Voxel value of grid @a g only.
  float voxel(size_t g, const Coord& ijk) { return acc_[g].getValue(ijk); }

  /// Trilinear union phi at world point @a p (min of the per-grid trilinear values).
  double phi(const Vec3d& p) {
    double best = 0.0;
    for (size_t g = 0; g < acc_.size(); ++g) {
      const double v = phi(g, p);
      if (g == 0 || v < best) best = v;
    }
    return best;
  }

  /// Trilinear phi of grid @a g at world point @a p.
  double phi(size_t g, const Vec3d& p) {
    const Vec3d s = p * inv_;
    const Coord c(int(std::floor(s.x())), int(std::floor(s.y())), int(std::floor(s.z())));
    const double fx = s.x() - c.x(), fy = s.y() - c.y(), fz = s.z() - c.z();
    auto& a = acc_[g];
    double v[8];
    for (int k = 0; k < 8; ++k) v[k] = a.getValue(c.offsetBy(k & 1, (k >> 1) & 1, (k >> 2) & 1));
    return trilinear(v, fx, fy, fz);
  }

  /// Index of the grid with the smallest phi at @a p (the object a package hit).
  size_t nearest(const Vec3d& p) {
    size_t best = 0;
    double bv = 0.0;
    for (size_t g = 0; g < acc_.size(); ++g) {
      const double v = phi(g, p);
      if (g == 0 || v < bv) bv = v, best = g;
    }
    return best;
  }

  /// Central-difference gradient (step one voxel) at @a p of the grid nearest to @a p.
  /// In a thin gap between two objects the gradient of the union vanishes (two opposite
  /// normals cancel); the nearest object's own gradient stays a unit normal.
  Vec3d grad(const Vec3d& p) {
    const size_t g0 = acc_.size() > 1 ? nearest(p) : 0;
    Vec3d g;
    for (int a = 0; a < 3; ++a) {
      Vec3d e(0.0);
      e[a] = dx_;
      g[a] = (phi(g0, p + e) - phi(g0, p - e)) * (0.5 * inv_);
    }
    return g;
  }

  /// Gradient (step one voxel) at @a p of grid @a g alone, read only where no other grid's snow
  /// hides it: a difference across a point inside another object is taken one-sided from the
  /// visible side, and an axis hidden on both sides reads 0. Where the ground meets a wall,
  /// the ground's snow under the wall is not its surface; read across it, the ground's normal
  /// at the wall's foot leans into the wall.
  Vec3d visibleGrad(size_t g, const Vec3d& p) {
    auto hidden = [&](const Vec3d& q) {
      for (size_t o = 0; o < acc_.size(); ++o)
        if (o != g && phi(o, q) < 0.0) return true;
      return false;
    };
    const double here = phi(g, p);
    Vec3d out(0.0);
    for (int a = 0; a < 3; ++a) {
      Vec3d e(0.0);
      e[a] = dx_;
      const bool hp = hidden(p + e), hm = hidden(p - e);
      if (!hp && !hm)
        out[a] = (phi(g, p + e) - phi(g, p - e)) * (0.5 * inv_);
      else if (!hp)
        out[a] = (phi(g, p + e) - here) * inv_;
      else if (!hm)
        out[a] = (here - phi(g, p - e)) * inv_;
    }
    return out;
  }

  /// Central-difference gradient of the union voxel values at grid point @a ijk.
  Vec3d gradVoxel(const Coord& ijk) {
    return Vec3d(voxel(ijk.offsetBy(1, 0, 0)) - voxel(ijk.offsetBy(-1, 0, 0)),
                 voxel(ijk.offsetBy(0, 1, 0)) - voxel(ijk.offsetBy(0, -1, 0)),
                 voxel(ijk.offsetBy(0, 0, 1)) - voxel(ijk.offsetBy(0, 0, -1))) *
           (0.5 * inv_);
  }

 private:
  double dx_, inv_;
  std::vector<FloatGrid::ConstAccessor> acc_;
};

}  // namespace snow
