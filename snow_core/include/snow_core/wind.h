#pragma once
/// @file wind.h
/// @brief The wind a snow package sees: a sampled Cartesian field (trilinear, node-centred)
/// inside its box, the global log-law profile outside it, zero inside solids and below ground.

#include <openvdb/math/Vec3.h>

#include <cstdint>
#include <vector>

namespace snow {

using Vec3d = openvdb::math::Vec3d;

/// @brief Wind field for the motion model.
/// @details Outside the sampled grid (or without one) the wind is the global profile
/// u(z) = speed ln((z - zg + z0)/z0) / ln((zref + z0)/z0) along the horizontal unit direction,
/// zero for z <= zg. Inside the grid, node (i,j,k) sits at origin + spacing (i,j,k) and values
/// are trilinear; solid nodes (mask 0) count as zero velocity and zero k.
/// speed == 0 without a grid is "no wind". Thread-safe for concurrent reads.
class Wind {
 public:
  /// @throw std::invalid_argument for a non-finite or negative speed, a zero direction,
  ///        roughness <= 0 or reference height <= 0.
  Wind(double speed, const Vec3d& direction, double roughness, double referenceHeight,
       double groundLevel = 0.0);

  /// Attach a sampled grid. @a velocity has nx*ny*nz*3 floats (C order, (nx,ny,nz,3)),
  /// @a fluidMask nx*ny*nz bytes (1 fluid, 0 solid) or empty, @a k nx*ny*nz floats or empty.
  /// @throw std::invalid_argument on size mismatches, n < 2, spacing <= 0 or non-finite values.
  void setGrid(std::vector<float> velocity, std::vector<uint8_t> fluidMask, std::vector<float> k,
               int nx, int ny, int nz, const Vec3d& origin, double spacing);

  /// Wind velocity [m/s] at world point @a p.
  Vec3d velocity(const Vec3d& p) const;
  /// Turbulent kinetic energy [m^2/s^2] at @a p (0 where no k field was given).
  double turbulentKineticEnergy(const Vec3d& p) const;
  /// The global log-law profile at @a p (ignores the grid).
  Vec3d globalVelocity(const Vec3d& p) const;

  bool hasGrid() const { return nx_ > 0; }
  bool hasK() const { return !k_.empty(); }
  /// True when the wind is zero everywhere.
  bool calm() const { return speed_ == 0.0 && !hasGrid(); }
  double gridSpacing() const { return spacing_; }
  double speed() const { return speed_; }
  const Vec3d& direction() const { return dir_; }

 private:
  bool cell(const Vec3d& p, int& i, int& j, int& k, double w[3]) const;
  size_t node(int i, int j, int k) const { return (size_t(i) * ny_ + j) * nz_ + k; }

  double speed_, z0_, zref_, zg_, norm_;
  Vec3d dir_;
  std::vector<float> u_, k_;
  std::vector<uint8_t> mask_;
  int nx_ = 0, ny_ = 0, nz_ = 0;
  Vec3d origin_{0.0};
  double spacing_ = 0.0;
};

}  // namespace snow
