// Python bindings of wind erosion (snow_core/erosion.h): Scene.erode.
#include "snow_core/erosion.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <vector>

#include "bind.h"
#include "numpy.h"

namespace snow::py {

using namespace nb::literals;

namespace {

using Values = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

nb::dict erodeInPython(Scene& scene, const Points& points, const Values& depths, double radius,
                       double releaseHeight, double packageVolume, double binSize) {
  const std::vector<Vec3d> p = points3(points, "erode: points");
  std::vector<double> dep(depths.data(), depths.data() + depths.shape(0));
  ErosionParams params;
  params.radius = radius;
  params.releaseHeight = releaseHeight;
  params.packageVolume = packageVolume;
  params.binSize = binSize;
  ErosionResult r;
  {
    nb::gil_scoped_release release;
    r = erode(scene, p, dep, params);
  }
  const size_t n = r.positions.size();
  nb::dict out;
  out["volume"] = r.volume;
  out["positions"] = toNumpy(r.positions);
  out["volumes"] = toNumpy(std::move(r.volumes), {n});
  out["voxels"] = r.voxels;
  out["max_depth"] = r.maxDepth;
  return out;
}

}  // namespace

void bindErosion(nb::class_<Scene>& scene) {
  scene.def("erode", &erodeInPython, "points"_a, "depths"_a, "radius"_a = 0.0,
            "release_height"_a = 0.0, "package_volume"_a = 0.0, "bin_size"_a = 0.0,
            "Wind erosion: lower the snow-only surface by depths (N,) [m] given at surface points "
            "(N,3), never into a solid and only where snow exists. depths are spread to the voxels "
            "by a Shepard average, kernel radius `radius` (default 2 voxels, at least the band + 2 "
            "voxels). Returns a dict: volume (snow-only volume removed, measured on the grid "
            "[m^3]), positions (M,3) and volumes (M,) of the packages that carry it, released "
            "`release_height` above the new surface (default band + 1 voxel), at most "
            "`package_volume` each, one group per `bin_size` cell; voxels (changed), max_depth. "
            "Pass positions/volumes to StageParams.entrain_positions / entrain_volumes to "
            "re-entrain them.");
}

}  // namespace snow::py
