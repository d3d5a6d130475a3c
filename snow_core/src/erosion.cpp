// Wind erosion of the snow-only material: lower the snow level sets by a depth field given at
// scattered surface points, never into the solid; measure the loss on the grid and hand it
// back as packages to re-entrain. See erosion.h.
#include "snow_core/erosion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

#include "snow_core/field.h"

namespace snow {

/// The erosion's passes over the objects' grids.
class Eroder {
 public:
  Eroder(Scene& s, const ErosionParams& p) : s_(s), p_(p), dx_(s.voxelSize()) {}
  ErosionResult run(const std::vector<Vec3d>& points, const std::vector<double>& depths);

 private:
  struct Bin {
    double loss = 0;
    Vec3d weighted{0.0};
  };
  double heaviside(double phi) const { return std::clamp(0.5 - phi / dx_, 0.0, 1.0); }
  float others(size_t object, const Coord& ijk);
  /// Set voxel @a c of object @a o to @a v (band state kept valid); book the loss.
  void write(size_t o, const Coord& c, float v);
  void sweep(size_t o, const std::vector<Coord>& candidates);
  /// The Shepard-averaged depth on the voxels in reach of the points that erode (@a region).
  void depthField(const std::vector<Vec3d>& points, const std::vector<double>& depths,
                  double radius, double maxDepth, std::vector<Coord>& region,
                  std::vector<double>& remaining) const;
  /// Lower every object's snow by @a remaining over @a region, a voxel a pass.
  void lower(const std::vector<Coord>& region, std::vector<double>& remaining);
  /// The packages that carry out.volume, from the bins' losses.
  void release(ErosionResult& out) const;

  Scene& s_;
  const ErosionParams& p_;
  double dx_, w_ = 0, binSize_ = 0;
  std::vector<FloatGrid::Accessor> snow_;
  std::vector<FloatGrid::ConstAccessor> solid_;
  std::map<Coord, Bin> bins_;
  double loss_ = 0;
  uint64_t written_ = 0;
};

float Eroder::others(size_t object, const Coord& ijk) {
  float m = std::numeric_limits<float>::max();
  for (size_t g = 0; g < snow_.size(); ++g)
    if (g != object) m = std::min(m, snow_[g].getValue(ijk));
  return m;
}

void Eroder::write(size_t o, const Coord& c, float v) {
  auto& acc = snow_[o];
  const float old = acc.getValue(c);
  const float w = float(w_);
  v = std::clamp(v, -w, w);
  if (v == old) return;
  if (v <= -w || v >= w)
    acc.setValueOff(c, v);
  else
    acc.setValueOn(c, v);
  const float m = others(o, c);
  const double loss = (heaviside(std::min(old, m)) - heaviside(std::min(v, m))) * dx_ * dx_ * dx_;
  if (loss == 0.0) return;
  loss_ += loss;
  ++written_;
  const Vec3d x(c.x() * dx_, c.y() * dx_, c.z() * dx_);
  const Coord key(int(std::floor(x.x() / binSize_)), int(std::floor(x.y() / binSize_)),
                  int(std::floor(x.z() / binSize_)));
  Bin& b = bins_[key];
  b.loss += loss;
  b.weighted += x * loss;
}

void Eroder::sweep(size_t o, const std::vector<Coord>& candidates) {
  // Interior voxels not touching the interface: their |phi| is stale after the shift (too
  // large where the surface came closer, clamped at -w where the band must grow inward).
  // Recompute them by Gauss-Seidel sweeps of the first-order Godunov eikonal update seeded by
  // the interface voxels, as the deposit update does, then keep the solid inside.
  static const Coord kNb[6] = {Coord(1, 0, 0),  Coord(-1, 0, 0), Coord(0, 1, 0),
                               Coord(0, -1, 0), Coord(0, 0, 1),  Coord(0, 0, -1)};
  auto& acc = snow_[o];
  const float w = float(w_);
  const double h = dx_;
  std::vector<Coord> in;
  for (const Coord& c : candidates) {
    if (!(acc.getValue(c) < 0.0f)) continue;
    bool interior = true;
    for (const Coord& nb : kNb)
      if (!(acc.getValue(c + nb) < 0.0f)) {
        interior = false;
        break;
      }
    if (interior) in.push_back(c);
  }
  std::vector<float> dist(in.size(), w);  // D = -phi, from the interface inward
  std::map<Coord, size_t> index;
  for (size_t n = 0; n < in.size(); ++n) index.emplace(in[n], n);
  auto value = [&](const Coord& c) -> double {
    auto it = index.find(c);
    return it != index.end() ? double(dist[it->second]) : -double(acc.getValue(c));
  };
  const int passes = 2 * int(std::ceil(w_ / dx_)) + 4;
  for (int pass = 0; pass < passes; ++pass) {
    double change = 0.0;
    const bool fwd = (pass % 2) == 0;
    for (size_t m = 0; m < in.size(); ++m) {
      const size_t n = fwd ? m : in.size() - 1 - m;
      const Coord& c = in[n];
      double a[3];
      for (int ax = 0; ax < 3; ++ax)
        a[ax] = std::min(value(c + kNb[2 * ax]), value(c + kNb[2 * ax + 1]));
      std::sort(a, a + 3);
      double dnew = a[0] + h;
      if (dnew > a[1]) {
        dnew = 0.5 *
               (a[0] + a[1] + std::sqrt(std::max(0.0, 2 * h * h - (a[0] - a[1]) * (a[0] - a[1]))));
        if (dnew > a[2]) {
          const double sum = a[0] + a[1] + a[2];
          const double q = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] - h * h;
          dnew = (sum + std::sqrt(std::max(0.0, sum * sum - 3.0 * q))) / 3.0;
        }
      }
      if (dnew < dist[n]) {
        change = std::max(change, double(dist[n]) - dnew);
        dist[n] = float(dnew);
      }
    }
    if (change < 1e-6 * h) break;
  }
  for (size_t n = 0; n < in.size(); ++n) {
    const float solid = solid_[o].getValue(in[n]);
    write(o, in[n], std::min(-dist[n], solid));
  }
}

ErosionResult Eroder::run(const std::vector<Vec3d>& points, const std::vector<double>& depths) {
  ErosionResult out;
  if (points.size() != depths.size())
    throw std::invalid_argument("erode: points (" + std::to_string(points.size()) +
                                ") and depths (" + std::to_string(depths.size()) +
                                ") must have the same length");
  for (double d : depths) {
    if (!std::isfinite(d) || d < 0.0)
      throw std::invalid_argument("erode: depths must be finite and >= 0");
    out.maxDepth = std::max(out.maxDepth, d);
  }
  for (double v : {p_.radius, p_.releaseHeight, p_.packageVolume, p_.binSize})
    if (!std::isfinite(v) || v < 0.0)
      throw std::invalid_argument(
          "erode: radius, release_height, package_volume, bin_size "
          "must be finite and >= 0");
  if (s_.objectCount() == 0) throw std::invalid_argument("erode: the scene has no objects");
  if (out.maxDepth <= 0.0) return out;

  w_ = s_.snow(0).background();
  // The kernel must reach the new inner edge of the band below each point.
  const double radius = std::max(p_.radius > 0.0 ? p_.radius : 2.0 * dx_, w_ + 2.0 * dx_);
  binSize_ = p_.binSize > 0.0 ? p_.binSize : 2.0 * radius;
  for (size_t o = 0; o < s_.objectCount(); ++o) {
    snow_.emplace_back(s_.snow(o).tree());
    solid_.emplace_back(s_.solid(o).tree());
  }
  std::vector<Coord> region;
  std::vector<double> remaining;
  depthField(points, depths, radius, out.maxDepth, region, remaining);
  lower(region, remaining);
  out.volume = std::max(0.0, loss_);
  out.voxels = written_;
  if (out.volume > 0.0) release(out);
  return out;
}

void Eroder::depthField(const std::vector<Vec3d>& points, const std::vector<double>& depths,
                        double radius, double maxDepth, std::vector<Coord>& region,
                        std::vector<double>& remaining) const {
  // Depth field: Shepard average of the point depths, kernel (1 - r^2/R^2)^2, on the voxels
  // within R of a point that erodes; points that do not erode still weigh in there.
  openvdb::DoubleGrid sumWD(0.0), sumW(0.0);
  auto accWD = sumWD.getAccessor();
  auto accW = sumW.getAccessor();
  // Vertically the kernel reaches maxDepth further, so the region follows the surface down.
  const double radiusZ = radius + maxDepth;
  const int reach = int(std::ceil(radius / dx_)), reachZ = int(std::ceil(radiusZ / dx_));
  for (int positive = 1; positive >= 0; --positive)
    for (size_t i = 0; i < points.size(); ++i) {
      if ((depths[i] > 0.0) != bool(positive)) continue;
      const Vec3d& p = points[i];
      const Coord c0(int(std::lround(p.x() / dx_)), int(std::lround(p.y() / dx_)),
                     int(std::lround(p.z() / dx_)));
      for (int a = -reach; a <= reach; ++a)
        for (int b = -reach; b <= reach; ++b)
          for (int k = -reachZ; k <= reachZ; ++k) {
            const Coord c = c0.offsetBy(a, b, k);
            const Vec3d x(c.x() * dx_, c.y() * dx_, c.z() * dx_);
            const Vec3d e = x - p;
            const double r2 = (e.x() * e.x() + e.y() * e.y()) / (radius * radius) +
                              e.z() * e.z() / (radiusZ * radiusZ);
            if (r2 >= 1.0) continue;
            if (!positive && !accW.isValueOn(c)) continue;  // only where something erodes
            const double wk = (1.0 - r2) * (1.0 - r2);
            accW.setValue(c, accW.getValue(c) + wk);
            accWD.setValue(c, accWD.getValue(c) + wk * depths[i]);
          }
    }
  for (auto it = sumW.cbeginValueOn(); it; ++it) {
    const double d = accWD.getValue(it.getCoord()) / *it;
    if (d > 1e-9) {
      region.push_back(it.getCoord());
      remaining.push_back(d);
    }
  }
}

void Eroder::lower(const std::vector<Coord>& region, std::vector<double>& remaining) {
  // Passes of at most one voxel: phi <- min(phi + step, phi_solid), then the local sweep.
  const double step = dx_;  // at most one voxel per pass keeps the shifted band valid
  const float w = float(w_);
  std::vector<Coord> changed;
  for (bool more = true; more;) {
    more = false;
    std::vector<double> steps(region.size(), 0.0);
    for (size_t n = 0; n < region.size(); ++n) {
      steps[n] = std::min(step, remaining[n]);
      remaining[n] -= steps[n];
      if (remaining[n] > 1e-12) more = true;
    }
    for (size_t o = 0; o < s_.objectCount(); ++o) {
      changed.clear();
      // The deposited snow is not an exact distance near its surface (|grad phi| < 1 where
      // deposits met): shift by step |grad phi| so the surface moves by step along its normal.
      std::vector<float> shifted;
      auto& acc = snow_[o];
      for (size_t n = 0; n < region.size(); ++n) {
        if (steps[n] <= 0.0) continue;
        const Coord& c = region[n];
        const float old = acc.getValue(c);
        const float solid = solid_[o].getValue(c);
        if (old >= w || !(old < solid)) continue;  // far outside, or no snow here
        changed.push_back(c);
        if (old <= -w) {  // deep inside: the sweep decides
          shifted.push_back(old);
          continue;
        }
        Vec3d g;
        for (int ax = 0; ax < 3; ++ax) {
          Coord e(0, 0, 0);
          e[ax] = 1;
          g[ax] = (double(acc.getValue(c + e)) - double(acc.getValue(c - e))) / (2.0 * dx_);
        }
        double gl = g.length();
        if (!(gl > 0.1 && gl < 1.5)) gl = 1.0;  // medial axis or band edge: trust distance
        shifted.push_back(std::min(float(old + steps[n] * gl), solid));
      }
      for (size_t n = 0; n < changed.size(); ++n)
        if (shifted[n] > -w) write(o, changed[n], shifted[n]);
      sweep(o, changed);
    }
  }
}

void Eroder::release(ErosionResult& out) const {
  // Packages: the loss of each bin, released above the new surface at its centroid.
  const double height = p_.releaseHeight > 0.0 ? p_.releaseHeight : w_ + dx_;
  const double pkgVolume =
      p_.packageVolume > 0.0 ? p_.packageVolume : 4.0 / 3.0 * 3.14159265358979323846 * 1e-3;
  double positive = 0.0;
  for (const auto& kv : bins_)
    if (kv.second.loss > 0.0) positive += kv.second.loss;
  const double scale = out.volume / positive;
  std::vector<const FloatGrid*> grids;
  for (size_t o = 0; o < s_.objectCount(); ++o) grids.push_back(&s_.snow(o));
  UnionField field(grids, dx_);
  double pooled = 0.0;
  Vec3d pooledAt(0.0);
  double biggest = 0.0;
  for (const auto& kv : bins_) {
    const Bin& b = kv.second;
    if (b.loss <= 0.0) continue;
    const double v = b.loss * scale;
    Vec3d x = b.weighted / b.loss;
    const double phi = field.phi(x);
    Vec3d n = field.grad(x);
    n = n.length() > 0.2 ? n.unitSafe() : Vec3d(0.0, 0.0, 1.0);
    x += n * (height - phi);
    if (v < 0.01 * pkgVolume) {  // crumbs travel with the largest bin
      pooled += v;
      continue;
    }
    if (v > biggest) {
      biggest = v;
      pooledAt = x;
    }
    const int count = int(std::ceil(v / pkgVolume - 1e-9));
    for (int k = 0; k < count; ++k) {
      out.positions.push_back(x);
      out.volumes.push_back(v / count);
    }
  }
  if (pooled <= 0.0) return;
  if (!out.positions.empty()) {
    out.positions.push_back(pooledAt);
    out.volumes.push_back(pooled);
    return;
  }
  // Only crumbs: one package at the centroid of all the loss.
  Vec3d sum(0.0);
  double l = 0.0;
  for (const auto& kv : bins_)
    if (kv.second.loss > 0.0) {
      sum += kv.second.weighted;
      l += kv.second.loss;
    }
  Vec3d x = sum / l;
  Vec3d n = field.grad(x);
  n = n.length() > 0.2 ? n.unitSafe() : Vec3d(0.0, 0.0, 1.0);
  x += n * (height - field.phi(x));
  out.positions.push_back(x);
  out.volumes.push_back(pooled);
}

double validateEntrainment(const StageParams& p) {
  if (p.entrainPositions.size() != p.entrainVolumes.size())
    throw std::invalid_argument("entrain_positions (" + std::to_string(p.entrainPositions.size()) +
                                ") and entrain_volumes (" +
                                std::to_string(p.entrainVolumes.size()) +
                                ") must have the same length");
  if (p.entrainVolumes.size() > 50000000)
    throw std::invalid_argument("entrain_volumes: more than 5e7 packages");
  double total = 0.0;
  for (size_t i = 0; i < p.entrainVolumes.size(); ++i) {
    const double v = p.entrainVolumes[i];
    if (!std::isfinite(v) || v < 0.0)
      throw std::invalid_argument("entrain_volumes must be finite and >= 0");
    for (double x : p.entrainPositions[i])
      if (!std::isfinite(x)) throw std::invalid_argument("entrain_positions must be finite");
    total += v;
  }
  return total;
}

ErosionResult erode(Scene& scene, const std::vector<Vec3d>& points,
                    const std::vector<double>& depths, const ErosionParams& params) {
  Eroder e(scene, params);
  return e.run(points, depths);
}

}  // namespace snow
