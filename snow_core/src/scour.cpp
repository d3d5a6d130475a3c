// Scour zones: the CFD wall faces where u* > u*t, looked up by nearest face centre. See scour.h.
#include "snow_core/scour.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace snow {

ScourZones::ScourZones(const std::vector<std::array<double, 3>>& points,
                       const std::vector<double>& sizes, const std::vector<double>& uStar,
                       double threshold)
    : threshold_(threshold) {
  if (sizes.size() != points.size() || uStar.size() != points.size())
    throw std::invalid_argument("scour_points (" + std::to_string(points.size()) +
                                "), scour_sizes (" + std::to_string(sizes.size()) +
                                ") and scour_u_star (" + std::to_string(uStar.size()) +
                                ") must have the same length");
  if (!std::isfinite(threshold) || threshold < 0.0)
    throw std::invalid_argument("scour_threshold must be finite and >= 0 [m/s]");
  bool any = false;
  for (size_t i = 0; i < points.size(); ++i) {
    for (double x : points[i])
      if (!std::isfinite(x)) throw std::invalid_argument("scour_points must be finite");
    if (!std::isfinite(sizes[i]) || sizes[i] <= 0.0)
      throw std::invalid_argument("scour_sizes must be finite and > 0 [m]");
    if (!std::isfinite(uStar[i]) || uStar[i] < 0.0)
      throw std::invalid_argument("scour_u_star must be finite and >= 0 [m/s]");
    any = any || uStar[i] > threshold;
  }
  if (!any) return;
  // Every face is kept (not only the scouring ones): a point nearer a calm face is calm.
  for (size_t i = 0; i < points.size(); ++i) {
    points_.emplace_back(points[i][0], points[i][1], points[i][2]);
    binSize_ = std::max(binSize_, sizes[i]);
  }
  sizes_ = sizes;
  uStar_ = uStar;
  for (size_t i = 0; i < points_.size(); ++i) bins_[bin(points_[i])].push_back(uint32_t(i));
}

openvdb::math::Coord ScourZones::bin(const Vec3d& x) const {
  return openvdb::math::Coord(int(std::floor(x.x() / binSize_)), int(std::floor(x.y() / binSize_)),
                              int(std::floor(x.z() / binSize_)));
}

double ScourZones::frictionVelocity(const Vec3d& x) const {
  if (empty()) return 0.0;
  // The bins are as large as the largest face, so the nearest centre within any face's size
  // lies in the 27 bins around x.
  const openvdb::math::Coord c = bin(x);
  double best = std::numeric_limits<double>::max();
  int nearest = -1;
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j)
      for (int k = -1; k <= 1; ++k) {
        const auto it = bins_.find(c.offsetBy(i, j, k));
        if (it == bins_.end()) continue;
        for (uint32_t p : it->second) {
          const double d2 = (points_[p] - x).lengthSqr();
          if (d2 < best) best = d2, nearest = int(p);
        }
      }
  if (nearest < 0 || best > sizes_[size_t(nearest)] * sizes_[size_t(nearest)]) return 0.0;
  const double u = uStar_[size_t(nearest)];
  return u > threshold_ ? u : 0.0;
}

}  // namespace snow
