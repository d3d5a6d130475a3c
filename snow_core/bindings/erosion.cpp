// Python bindings of wind erosion (snow_core/erosion.h): Scene.erode, hooked into module.cpp
// after the Scene class is bound.
#include "snow_core/erosion.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cmath>
#include <string>
#include <vector>

namespace nb = nanobind;
using namespace nb::literals;
using snow::Vec3d;

namespace {

template <typename T>
nb::ndarray<nb::numpy, T> owned(std::vector<T>&& v, std::initializer_list<size_t> shape) {
  auto* heap = new std::vector<T>(std::move(v));
  nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

using Points = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Values = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

nb::dict erode(snow::Scene& scene, const Points& points, const Values& depths, double radius,
               double releaseHeight, double packageVolume, double binSize) {
  if (points.shape(1) != 3)
    throw std::invalid_argument("erode: points must have shape (N, 3), got (" +
                                std::to_string(points.shape(0)) + ", " +
                                std::to_string(points.shape(1)) + ")");
  std::vector<Vec3d> p(points.shape(0));
  const double* d = points.data();
  for (size_t i = 0; i < p.size(); ++i) {
    p[i] = Vec3d(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    if (!std::isfinite(p[i].x()) || !std::isfinite(p[i].y()) || !std::isfinite(p[i].z()))
      throw std::invalid_argument("erode: points has non-finite values");
  }
  std::vector<double> dep(depths.data(), depths.data() + depths.shape(0));
  snow::ErosionParams params;
  params.radius = radius;
  params.releaseHeight = releaseHeight;
  params.packageVolume = packageVolume;
  params.binSize = binSize;
  snow::ErosionResult r;
  {
    nb::gil_scoped_release release;
    r = snow::erode(scene, p, dep, params);
  }
  std::vector<double> flat(3 * r.positions.size());
  for (size_t i = 0; i < r.positions.size(); ++i)
    for (int a = 0; a < 3; ++a) flat[3 * i + a] = r.positions[i][a];
  const size_t n = r.positions.size();
  nb::dict out;
  out["volume"] = r.volume;
  out["positions"] = owned(std::move(flat), {n, 3});
  out["volumes"] = owned(std::move(r.volumes), {n});
  out["voxels"] = r.voxels;
  out["max_depth"] = r.maxDepth;
  return out;
}

}  // namespace

void bindErosion(nb::module_& m) {
  nb::handle cls = nb::type<snow::Scene>();
  nb::setattr(
      cls, "erode",
      nb::cpp_function(
          &erode, nb::is_method(), nb::scope(cls), nb::name("erode"), "points"_a, "depths"_a,
          "radius"_a = 0.0, "release_height"_a = 0.0, "package_volume"_a = 0.0, "bin_size"_a = 0.0,
          "Wind erosion: lower the snow-only surface by depths (N,) [m] given at "
          "surface points (N,3), never into a solid and only where snow exists. depths are "
          "spread to the voxels by a Shepard average, kernel radius `radius` (default 2 "
          "voxels, at least the band + 2 voxels). Returns a dict: volume (snow-only volume "
          "removed, measured on the grid [m^3]), positions (M,3) and volumes (M,) of the "
          "packages that carry it, released `release_height` above the new surface (default "
          "band + 1 voxel), at most `package_volume` each, one group per `bin_size` cell; "
          "voxels (changed), max_depth. Pass positions/volumes to "
          "StageParams.entrain_positions / entrain_volumes to re-entrain them."));
  (void)m;
}
