#include "snow_core/deposit.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "snow_core/physics.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;

double segmentDistance2(double px, double pz, double ax, double az, double bx, double bz) {
  const double vx = bx - ax, vz = bz - az;
  const double l2 = vx * vx + vz * vz;
  double t = l2 > 0.0 ? ((px - ax) * vx + (pz - az) * vz) / l2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double dx = px - (ax + t * vx), dz = pz - (az + t * vz);
  return dx * dx + dz * dz;
}
}  // namespace

DepositShape::DepositShape(const Deposit& d)
    : base_(d.base), n_(d.normal), h_(d.height), x1_(d.radius), c_(d.smoothness), skirt_(d.skirt) {
  x0_ = c_ * x1_;
  a_ = h_ * (1.0 - 0.5 * c_);
  // A vanishing parabola (C -> 0) is the cone's apex: treat it as the line alone.
  if (x0_ < 1e-9 * x1_) x0_ = 0.0;
  b_ = x0_ > 0.0 ? h_ / (2.0 * c_ * x1_ * x1_) : 0.0;
  flankNorm_ = 1.0 / std::sqrt(x1_ * x1_ + h_ * h_);
}

void DepositShape::local(const Vec3d& p, double& rho, double& z) const {
  const Vec3d r = p - base_;
  z = r.dot(n_);
  rho = std::sqrt(std::max(0.0, r.lengthSqr() - z * z));
}

// Squared distance from (rho, z) to the parabola z = a - b t^2, t in [0, x0]: the roots of
// d/dt = 0 are those of the cubic 2b^2 t^3 + (1 - 2b(a - z)) t - rho = 0.
double DepositShape::parabolaDistance2(double rho, double z) const {
  auto d2 = [&](double t) {
    const double dz = a_ - b_ * t * t - z;
    return (t - rho) * (t - rho) + dz * dz;
  };
  double best = std::min(d2(0.0), d2(x0_));
  const double p = (1.0 - 2.0 * b_ * (a_ - z)) / (2.0 * b_ * b_);
  const double q = -rho / (2.0 * b_ * b_);
  const double disc = 0.25 * q * q + p * p * p / 27.0;
  auto consider = [&](double t) {
    if (t > 0.0 && t < x0_) best = std::min(best, d2(t));
  };
  if (disc >= 0.0) {
    const double s = std::sqrt(disc);
    consider(std::cbrt(-0.5 * q + s) + std::cbrt(-0.5 * q - s));
  } else {
    const double r = 2.0 * std::sqrt(-p / 3.0);
    const double arg = std::clamp(3.0 * q / (p * r), -1.0, 1.0);
    const double phi = std::acos(arg) / 3.0;
    for (int k = 0; k < 3; ++k) consider(r * std::cos(phi - 2.0943951023931957 * k));
  }
  return best;
}

double DepositShape::sdfLocal(double rho, double z) const {
  // Boundary pieces: the skirt (bottom z = -skirt, side rho = x1), the flank line from
  // (x1, 0) to (x0, f(x0)) and the parabola cap.
  // The skirt tapers at 45 degrees (bottom radius x1 - skirt): where a convex surface leaves
  // its rim uncovered, it shows a face no steeper than the flank instead of a wall.
  const double zb = -skirt_, rb = std::max(0.0, x1_ - skirt_);
  double d2 = rho <= rb ? (z - zb) * (z - zb) : (rho - rb) * (rho - rb) + (z - zb) * (z - zb);
  d2 = std::min(d2, segmentDistance2(rho, z, rb, zb, x1_, 0.0));
  const double fx0 = x0_ > 0.0 ? a_ - b_ * x0_ * x0_ : h_;
  d2 = std::min(d2, segmentDistance2(rho, z, x0_, fx0, x1_, 0.0));
  if (x0_ > 0.0) d2 = std::min(d2, parabolaDistance2(rho, z));
  const bool inside =
      z >= zb && rho <= x1_ + std::min(0.0, z) && z <= collisionFunction(rho, h_, x1_, c_);
  const double d = std::sqrt(d2);
  return inside ? -d : d;
}

double DepositShape::sdf(const Vec3d& p) const {
  double rho, z;
  local(p, rho, z);
  return sdfLocal(rho, z);
}

void DepositShape::bounds(double pad, Vec3d& lo, Vec3d& hi) const {
  // The solid lies in the cylinder of radius x1 and height h over the base disc.
  for (int a = 0; a < 3; ++a) {
    const double radial = x1_ * std::sqrt(std::max(0.0, 1.0 - n_[a] * n_[a]));
    const double top = base_[a] + h_ * n_[a], bottom = base_[a] - skirt_ * n_[a];
    lo[a] = std::min(bottom, top) - radial - pad;
    hi[a] = std::max(bottom, top) + radial + pad;
  }
}

CollisionTest testCollision(UnionField& field, const Vec3d& impact, const Vec3d& n, double volume,
                            double radius, double smoothness, const CollisionSettings& s) {
  CollisionTest out;
  const Vec3d down = s.gravity.unitSafe();
  const double elev = std::clamp(-n.dot(down), -1.0, 1.0);
  out.thetaRad = std::asin(elev);
  if (!(n.dot(down) < 0.0) || !(out.thetaRad > s.thetaAorRad)) {
    out.verdict = CollisionVerdict::kUnstable;
    return out;
  }
  const double x1 = radius;
  out.hMax = x1 * std::tan(out.thetaRad - s.thetaAorRad);
  out.hVc = s.layer ? std::numeric_limits<double>::infinity()
                    : collisionHeightForVolume(volume, x1, smoothness);
  const double h = std::min(out.hMax, out.hVc);
  // Slide packages rest only where they can build at least minFraction of the height flat
  // ground would allow them; on steeper spots they keep sliding.
  const double hFlat = std::min(out.hVc, x1 * std::tan(0.5 * kPi - s.thetaAorRad));
  if (s.minFraction > 0.0 && h < s.minFraction * hFlat) {
    out.verdict = CollisionVerdict::kTooSmall;
    return out;
  }
  // Collision domain: grid points within x1 of the impact (§3.5.2).
  const double dx = field.voxelSize();
  const Vec3d c = impact / dx;
  const double r = x1 / dx;
  const Coord lo(int(std::ceil(c.x() - r)), int(std::ceil(c.y() - r)), int(std::ceil(c.z() - r)));
  const Coord hi(int(std::floor(c.x() + r)), int(std::floor(c.y() + r)),
                 int(std::floor(c.z() + r)));
  size_t points = 0;
  double eps = 0.0;
  for (int i = lo.x(); i <= hi.x(); ++i)
    for (int j = lo.y(); j <= hi.y(); ++j)
      for (int k = lo.z(); k <= hi.z(); ++k) {
        const Vec3d p(i * dx, j * dx, k * dx);
        const Vec3d rel = p - impact;
        if (rel.lengthSqr() > x1 * x1) continue;
        ++points;
        const double dp = rel.dot(n);
        if (dp >= 0.0) continue;
        const Coord ijk(i, j, k);
        if (!(field.gradVoxel(ijk).dot(n) > 0.0)) continue;
        eps = std::max(eps, double(field.voxel(ijk)) - dp);
      }
  if (points == 0) {
    out.verdict = CollisionVerdict::kNoGridPoint;
    return out;
  }
  // eq. 3.24 reads the drop below the plane as phi, which is the drop only where the surface
  // is parallel to the plane: on a crest the surface falls away faster than phi grows, the
  // deposit's rim overhangs, and stacked deposits build walls steeper than the angle of repose.
  // So also march down along -n from 8 points of the plane at 0.6 x1 (measured: at 1.0 x1,
  // flat ground loses 1.3 % to slide cascades; at 0.6 x1 it keeps 99.4 % and the sphere's
  // heap at -8 C drops from 84 to 63 deg).
  {
    Vec3d e1, e2;
    planeBasis(n, e1, e2);
    const double limit = collisionFunction(0.0, h, x1, smoothness);
    for (int a = 0; a < 8 && eps <= limit; ++a) {
      const double ang = a * 0.25 * kPi;
      const Vec3d start = impact + (e1 * std::cos(ang) + e2 * std::sin(ang)) * (0.6 * x1);
      double t = 0.0;  // sphere tracing: phi never over-estimates the distance to the surface
      for (int it = 0; it < 64 && t <= limit; ++it) {
        const double v = field.phi(start - n * t);
        if (v <= 0.05 * dx) break;
        t += std::max(v, 0.25 * dx);
      }
      eps = std::max(eps, t);
    }
  }
  out.eps = eps;
  if (eps > collisionFunction(0.0, h, x1, smoothness)) {
    out.verdict = CollisionVerdict::kCancelled;
    return out;
  }
  out.verdict = CollisionVerdict::kValid;
  Deposit& d = out.deposit;
  d.impact = impact;
  d.base = impact - n * eps;
  d.normal = n;
  d.height = h;
  d.radius = x1;
  d.smoothness = smoothness;
  d.volume = volume;
  return out;
}

}  // namespace snow
