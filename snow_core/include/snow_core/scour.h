#pragma once
/// @file scour.h
/// @brief How much of the snow landing on a wall sticks, from the friction velocity u* of the
/// CFD wall faces and the threshold u*t (wind erosion, erosion.h).
/// @details The faces are scattered points (centre, size, u*). A surface point belongs to the
/// nearest face centre (a Voronoi partition of the wall), and only within that face's size,
/// so a point far from every face is never scoured (the coupler widens the sizes by how far
/// the snow surface moved since the wind was solved on it). The share that sticks:
/// - ScourLaw::kThreshold: 1 where u* <= u*t, 0 where u* > u*t;
/// - ScourLaw::kTominaga: 1 - u*^2/u*t^2 where u* < u*t, else 0, the deposition flux
///   w_f phi (1 - u*^2/u*t^2) of Tominaga, Okaze & Mochida (2011) and driftScalarDyFoam.
/// A landing package that does not stick saltates on (saltation.h). Thread-safe reads.

#include <openvdb/math/Coord.h>
#include <openvdb/math/Vec3.h>

#include <array>
#include <string>
#include <unordered_map>
#include <vector>

namespace snow {

using Vec3d = openvdb::math::Vec3d;

enum class ScourLaw { kThreshold, kTominaga };

/// "threshold" or "tominaga". @throw std::invalid_argument naming scour_law otherwise.
ScourLaw scourLaw(const std::string& name);

class ScourZones {
 public:
  ScourZones() = default;
  /// @a points face centres [m], @a sizes face sizes sqrt(area) [m], @a uStar [m/s].
  /// Nothing is stored when every landing would stick (the stage runs as without).
  /// @throw std::invalid_argument on mismatched lengths, non-finite values, negative u*,
  ///        sizes <= 0 or a threshold <= 0 with faces given.
  ScourZones(const std::vector<std::array<double, 3>>& points, const std::vector<double>& sizes,
             const std::vector<double>& uStar, double threshold, ScourLaw law);

  struct Landing {
    double uStar = 0.0;  ///< of the face the point belongs to; 0 out of every face's reach
    double stick = 1.0;  ///< share of a landing package that settles, in [0, 1]
  };
  bool empty() const { return points_.empty(); }
  Landing landing(const Vec3d& x) const;

 private:
  openvdb::math::Coord bin(const Vec3d& x) const;
  struct CoordHash {
    size_t operator()(const openvdb::math::Coord& c) const {
      return size_t(c.x()) * 73856093u ^ size_t(c.y()) * 19349663u ^ size_t(c.z()) * 83492791u;
    }
  };
  std::vector<Vec3d> points_;
  std::vector<double> sizes_, uStar_;
  double threshold_ = 0.0, binSize_ = 0.0, maxSize_ = 0.0;
  ScourLaw law_ = ScourLaw::kThreshold;
  std::unordered_map<openvdb::math::Coord, std::vector<uint32_t>, CoordHash> bins_;
};

/// Lift-off speed of a saltating package from a bed with friction velocity @a uStar [m/s]:
/// sqrt(2 g h) for the saltation height h = 1.6 u*²/(2 g) (Pomeroy & Gray 1990), sqrt(1.6) u*.
inline double saltationLiftOff(double uStar) { return 1.2649110640673518 * uStar; }

}  // namespace snow
