#pragma once
/// @file deposit.h
/// @brief Stable deposition (Hinks 2006 §3.5.1-3.5.2): the valid-collision test, the
/// h = min(h_max, h_vc) height, the eps shift of the collision plane (eq. 3.24, read as
/// max(0, phi(p) - d_p) over the grid points p below the plane) and the exact signed distance
/// of the deposited f_c solid. The collision radius x1 is the package radius (the text's
/// "x0 = r" is a typo).

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "snow_core/field.h"

namespace snow {

/// One buffered collision: the f_c solid of revolution standing on the (shifted) plane.
struct Deposit {
  Vec3d impact{0.0};      ///< point of impact on the interface
  Vec3d base{0.0};        ///< centre of the collision plane after the eps shift
  Vec3d normal{0.0};      ///< unit interface normal at the impact (the solid's axis)
  double height = 0;      ///< h1
  double radius = 0;      ///< x1 (the package radius)
  double smoothness = 0;  ///< C_smooth of the object hit
  double volume = 0;      ///< snow volume the package carried [m^3]
  int object = 0;         ///< index of the object whose snow grows
  uint32_t package = 0;
  int generation = 0;
  /// Depth of the skirt (a 45-degree frustum) below the plane [m]. The plane lies beneath the
  /// surface (eps shift), so the skirt is buried in existing material and adds no volume; it keeps
  /// the min() from leaving a zero-distance ghost face where the base touches the surface.
  double skirt = 0;
};

/// @brief Exact signed distance (negative inside) to the deposit solid
/// { -skirt <= z <= f_c(rho), rho <= x1 + min(0, z) } in the frame (rho radial, z along the
/// normal).
/// @details The meridian region is convex (f_c concave and decreasing), so its 2D distance,
/// rotated about the axis, is the 3D distance. Min-ing it into a signed distance field keeps
/// the field exact outside the union, which is what collisions and sliding read.
class DepositShape {
 public:
  explicit DepositShape(const Deposit& d);
  /// Signed distance at world point @a p.
  double sdf(const Vec3d& p) const;
  /// Signed distance in the meridian plane (rho >= 0 radial, z along the axis).
  double sdfLocal(double rho, double z) const;
  /// A cheap lower bound of sdfLocal: the solid lies in the cylinder rho <= x1, the slab
  /// -skirt <= z <= h and the cone under the flank line, so each one's distance bounds it.
  double lowerBound(double rho, double z) const {
    const double flank = (z * x1_ + h_ * rho - h_ * x1_) * flankNorm_;
    return std::max(std::max(z - h_, -skirt_ - z), std::max(rho - x1_, flank));
  }
  /// Height above the plane and radial distance of world point @a p.
  void local(const Vec3d& p, double& rho, double& z) const;
  /// local(), false (rho unset) when z is outside [zlo, zhi] or rho > rmax; the sqrt is only
  /// taken for points in reach, which most of a deposit's box is not.
  bool localWithin(const Vec3d& p, double zlo, double zhi, double rmax, double& rho,
                   double& z) const {
    const Vec3d r = p - base_;
    z = r.dot(n_);
    if (z < zlo || z > zhi) return false;
    const double rho2 = r.lengthSqr() - z * z;
    if (rho2 > rmax * rmax * (1.0 + 1e-9)) return false;
    rho = std::sqrt(std::max(0.0, rho2));
    return rho <= rmax;
  }
  /// World-space axis-aligned bounds of the solid padded by @a pad.
  void bounds(double pad, Vec3d& lo, Vec3d& hi) const;

 private:
  double parabolaDistance2(double rho, double z) const;
  Vec3d base_, n_;
  double h_, x1_, c_, skirt_, x0_, a_, b_, flankNorm_;
};

/// Unit vectors @a e1, @a e2 spanning the plane normal to unit @a n.
inline void planeBasis(const Vec3d& n, Vec3d& e1, Vec3d& e2) {
  const Vec3d ref = std::fabs(n.x()) < 0.9 ? Vec3d(1, 0, 0) : Vec3d(0, 1, 0);
  e1 = (ref - n * ref.dot(n)).unitSafe();
  e2 = n.cross(e1);
}

/// Why a collision was accepted or rejected.
enum class CollisionVerdict { kValid, kUnstable, kNoGridPoint, kCancelled, kTooSmall };

/// Result of testCollision.
struct CollisionTest {
  CollisionVerdict verdict = CollisionVerdict::kUnstable;
  double thetaRad = 0;  ///< elevation angle of the normal
  double hMax = 0, hVc = 0, eps = 0;
  Deposit deposit;  ///< filled when valid
};

/// Parameters of testCollision.
struct CollisionSettings {
  double thetaAorRad = 0;
  Vec3d gravity{0, 0, -9.81};
  /// Slide packages only deposit where h >= this fraction of the height flat ground would
  /// allow, min(h_vc, x1 tan(90 deg - theta_AOR)) (else they keep sliding); 0 for falling
  /// packages.
  double minFraction = 0.0;
  /// The flux deposition: a package is a share of a layer, which may grow to the stable
  /// shape's height x1 tan(theta_c - theta_AOR) whatever the package's own volume. Without
  /// this, a light package's h_vc is so small that a voxel's roughness cancels most landings
  /// on flat ground and scatters them by x1.
  bool layer = false;
};

/// @brief Valid-collision test and deposit construction at @a impact with unit normal @a n.
/// @details Valid when theta_c > theta_AOR and n.g < 0 (§3.5.1), a grid point lies within
/// the radius x1, and eps <= f_c(0), where eps = max(0, phi(p) - d_p) over grid points p of
/// the collision domain below the plane (d_p < 0) whose gradient faces n (eq. 3.24). The
/// height is min(h_max, h_vc), h_max alone with CollisionSettings::layer.
/// Reads the frozen union field only, so it can run in parallel.
CollisionTest testCollision(UnionField& field, const Vec3d& impact, const Vec3d& n, double volume,
                            double radius, double smoothness, const CollisionSettings& s);

}  // namespace snow
