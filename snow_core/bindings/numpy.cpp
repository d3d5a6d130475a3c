// The one numpy converter of the bindings. See numpy.h.
#include "numpy.h"

#include <cmath>
#include <stdexcept>

namespace snow::py {

nb::ndarray<nb::numpy, double> toNumpy(const std::vector<Vec3d>& v) {
  std::vector<double> flat(3 * v.size());
  for (size_t i = 0; i < v.size(); ++i)
    for (int a = 0; a < 3; ++a) flat[3 * i + a] = v[i][a];
  return toNumpy(std::move(flat), {v.size(), 3});
}

std::vector<Vec3d> points3(const Points& a, const std::string& what) {
  if (a.shape(1) != 3)
    throw std::invalid_argument(what + " must have shape (N, 3), got (" +
                                std::to_string(a.shape(0)) + ", " + std::to_string(a.shape(1)) +
                                ")");
  std::vector<Vec3d> out(a.shape(0));
  const double* d = a.data();
  for (size_t i = 0; i < out.size(); ++i) {
    out[i] = Vec3d(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    if (!std::isfinite(out[i].x()) || !std::isfinite(out[i].y()) || !std::isfinite(out[i].z()))
      throw std::invalid_argument(what + " has non-finite values");
  }
  return out;
}

}  // namespace snow::py
