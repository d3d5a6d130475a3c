// Scour zones: the share of a landing that settles, from the nearest CFD wall face. See scour.h.
#include "snow_core/scour.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace snow {

ScourLaw scourLaw(const std::string& name) {
  if (name == "threshold") return ScourLaw::kThreshold;
  if (name == "tominaga") return ScourLaw::kTominaga;
  throw std::invalid_argument("scour_law must be 'threshold' or 'tominaga', got '" + name + "'");
}

ScourZones::ScourZones(const std::vector<std::array<double, 3>>& points,
                       const std::vector<double>& sizes, const std::vector<double>& uStar,
                       double threshold, ScourLaw law)
    : threshold_(threshold), law_(law) {
  if (sizes.size() != points.size() || uStar.size() != points.size())
    throw std::invalid_argument("scour_points (" + std::to_string(points.size()) +
                                "), scour_sizes (" + std::to_string(sizes.size()) +
                                ") and scour_u_star (" + std::to_string(uStar.size()) +
                                ") must have the same length");
  if (!points.empty() && !(std::isfinite(threshold) && threshold > 0.0))
    throw std::invalid_argument("scour_threshold must be finite and > 0 [m/s]");
  bool any = false;
  for (size_t i = 0; i < points.size(); ++i) {
    for (double x : points[i])
      if (!std::isfinite(x)) throw std::invalid_argument("scour_points must be finite");
    if (!std::isfinite(sizes[i]) || sizes[i] <= 0.0)
      throw std::invalid_argument("scour_sizes must be finite and > 0 [m]");
    if (!std::isfinite(uStar[i]) || uStar[i] < 0.0)
      throw std::invalid_argument("scour_u_star must be finite and >= 0 [m/s]");
    any = any || uStar[i] > (law == ScourLaw::kThreshold ? threshold : 0.0);
  }
  if (!any) return;
  // Every face is kept (not only the scouring ones): a point nearer a calm face is calm.
  std::vector<double> sorted = sizes;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  binSize_ = sorted[sorted.size() / 2];
  for (size_t i = 0; i < points.size(); ++i) {
    points_.emplace_back(points[i][0], points[i][1], points[i][2]);
    maxSize_ = std::max(maxSize_, sizes[i]);
  }
  sizes_ = sizes;
  uStar_ = uStar;
  for (size_t i = 0; i < points_.size(); ++i) bins_[bin(points_[i])].push_back(uint32_t(i));
}

openvdb::math::Coord ScourZones::bin(const Vec3d& x) const {
  return openvdb::math::Coord(int(std::floor(x.x() / binSize_)), int(std::floor(x.y() / binSize_)),
                              int(std::floor(x.z() / binSize_)));
}

ScourZones::Landing ScourZones::landing(const Vec3d& x) const {
  if (empty()) return {};
  // Nearest face centre by rings of bins (median face size) around x: after ring r every
  // unvisited centre is at least r bins away, so stop once the best is nearer than that.
  const openvdb::math::Coord c = bin(x);
  const int rings = int(std::ceil(maxSize_ / binSize_)) + 1;
  double best = std::numeric_limits<double>::max();
  int nearest = -1;
  for (int r = 0; r <= rings; ++r) {
    for (int i = -r; i <= r; ++i)
      for (int j = -r; j <= r; ++j)
        for (int k = -r; k <= r; ++k) {
          if (std::max({std::abs(i), std::abs(j), std::abs(k)}) != r) continue;
          const auto it = bins_.find(c.offsetBy(i, j, k));
          if (it == bins_.end()) continue;
          for (uint32_t p : it->second) {
            const double d2 = (points_[p] - x).lengthSqr();
            if (d2 < best) best = d2, nearest = int(p);
          }
        }
    if (nearest >= 0 && std::sqrt(best) <= r * binSize_) break;
  }
  if (nearest < 0 || best > sizes_[size_t(nearest)] * sizes_[size_t(nearest)]) return {};
  Landing l;
  l.uStar = uStar_[size_t(nearest)];
  const double r = l.uStar / threshold_;
  if (law_ == ScourLaw::kThreshold)
    l.stick = r > 1.0 ? 0.0 : 1.0;
  else
    l.stick = std::clamp(1.0 - r * r, 0.0, 1.0);
  return l;
}

}  // namespace snow
