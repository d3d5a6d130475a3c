#pragma once
/// @file scour.h
/// @brief Where the wind is too strong for snow to settle (issue 8): the wall faces of the CFD
/// mesh whose friction velocity u* exceeds the threshold u*t.
/// @details The faces are scattered points (centre, size, u*). A surface point belongs to the
/// nearest face centre (a Voronoi partition of the wall), and only within that face's size,
/// so a point far from every face is never scoured. Where that face has u* > u*t a landing
/// package does not deposit: it saltates (stage.cpp). Thread-safe for concurrent reads.

#include <openvdb/math/Coord.h>
#include <openvdb/math/Vec3.h>

#include <array>
#include <unordered_map>
#include <vector>

namespace snow {

using Vec3d = openvdb::math::Vec3d;

class ScourZones {
 public:
  ScourZones() = default;
  /// @a points face centres [m], @a sizes face sizes sqrt(area) [m], @a uStar [m/s].
  /// Nothing is stored when no face exceeds @a threshold (the stage runs as without).
  /// @throw std::invalid_argument on mismatched lengths, non-finite values, negative u*,
  ///        sizes <= 0 or a negative threshold.
  ScourZones(const std::vector<std::array<double, 3>>& points, const std::vector<double>& sizes,
             const std::vector<double>& uStar, double threshold);

  bool empty() const { return points_.empty(); }
  /// u* of the face @a x belongs to when it exceeds the threshold, else 0.
  double frictionVelocity(const Vec3d& x) const;

 private:
  openvdb::math::Coord bin(const Vec3d& x) const;
  struct CoordHash {
    size_t operator()(const openvdb::math::Coord& c) const {
      return size_t(c.x()) * 73856093u ^ size_t(c.y()) * 19349663u ^ size_t(c.z()) * 83492791u;
    }
  };
  std::vector<Vec3d> points_;
  std::vector<double> sizes_, uStar_;
  double threshold_ = 0.0, binSize_ = 0.0;
  std::unordered_map<openvdb::math::Coord, std::vector<uint32_t>, CoordHash> bins_;
};

/// Lift-off speed of a saltating package from a bed with friction velocity @a uStar [m/s]:
/// sqrt(2 g h) for the saltation height h = 1.6 u*²/(2 g) (Pomeroy & Gray 1990), sqrt(1.6) u*.
inline double saltationLiftOff(double uStar) { return 1.2649110640673518 * uStar; }

}  // namespace snow
