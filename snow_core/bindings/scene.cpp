// Python bindings of the snow scene (snow_core/scene.h): objects, resume files, measures.
// run_stage and erode are bound onto the class by stage.cpp and erosion.cpp.
#include "snow_core/scene.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <string>
#include <vector>

#include "bind.h"
#include "numpy.h"

namespace snow::py {

using namespace nb::literals;

namespace {

Vec3d v3(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

nb::tuple meshToNumpy(MeshData&& m) {
  std::vector<float> p(3 * m.points.size());
  for (size_t i = 0; i < m.points.size(); ++i)
    for (int a = 0; a < 3; ++a) p[3 * i + a] = m.points[i][a];
  std::vector<int32_t> t(3 * m.triangles.size());
  for (size_t i = 0; i < m.triangles.size(); ++i)
    for (int a = 0; a < 3; ++a) t[3 * i + a] = int32_t(m.triangles[i][a]);
  const size_t np = m.points.size(), nt = m.triangles.size();
  return nb::make_tuple(toNumpy(std::move(p), {np, 3}), toNumpy(std::move(t), {nt, 3}));
}

/// Scene's measures of its snow and checks of its level sets.
void bindMeasures(nb::class_<Scene>& scene) {
  scene
      .def("snow_volume", &Scene::snowVolume, nb::call_guard<nb::gil_scoped_release>(),
           "Snow-only volume [m^3]: the ramp Heaviside summed over union snow less union solid.")
      .def(
          "depth_raster",
          [](const Scene& s, std::array<double, 2> o, double spacing, int nx, int ny) {
            std::vector<double> d;
            {
              nb::gil_scoped_release r;
              d = s.depthRaster(o[0], o[1], spacing, nx, ny);
            }
            return toNumpy(std::move(d), {size_t(nx), size_t(ny)});
          },
          "origin_xy"_a, "spacing"_a, "nx"_a, "ny"_a,
          "Vertical thickness [m] of snow-only material per column at origin + spacing*(i,j), "
          "summed over all intervals: float64 (nx, ny).")
      .def("max_slope_deg", &Scene::maxSlopeDeg, nb::call_guard<nb::gil_scoped_release>(),
           "99th area-weighted percentile of the snow slope [deg] over free-surface faces "
           "(>= sqrt(6) voxels from every solid, facing up).")
      .def("voxel_count", &Scene::voxelCount, "Active voxels of all snow grids.")
      .def(
          "bounds",
          [](const Scene& s) {
            Vec3d lo(0.0), hi(0.0);
            if (!s.bounds(lo, hi)) throw std::invalid_argument("the scene has no objects");
            return nb::make_tuple(nb::make_tuple(lo.x(), lo.y(), lo.z()),
                                  nb::make_tuple(hi.x(), hi.y(), hi.z()));
          },
          "((xmin,ymin,zmin),(xmax,ymax,zmax)) of the union of snow and solid active voxels.")
      .def(
          "sample_phi",
          [](const Scene& s, const Points& pts, const std::string& object) {
            auto v = s.samplePhi(points3(pts, "points"), object);
            const size_t n = v.size();
            return toNumpy(std::move(v), {n});
          },
          "points"_a, "object"_a = "",
          "Union snow level set (trilinear) at points (N,3), or one object's snow alone.")
      .def(
          "sample_solid_phi",
          [](const Scene& s, const Points& pts) {
            auto v = s.sampleSolidPhi(points3(pts, "points"));
            const size_t n = v.size();
            return toNumpy(std::move(v), {n});
          },
          "points"_a, "Union solid level set (trilinear) at points (N,3).")
      .def(
          "eikonal_failures",
          [](const Scene& s, bool redistanced) {
            std::vector<std::pair<std::string, uint64_t>> r;
            {
              nb::gil_scoped_release g;
              r = s.eikonalFailures(redistanced);
            }
            nb::dict d;
            for (const auto& [name, n] : r) d[name.c_str()] = n;
            return d;
          },
          "redistanced"_a = false,
          "Voxels failing OpenVDB's Eikonal test (|grad phi|^2 in [0.5, 1.5] at the zero "
          "crossing) per snow grid {name: count}; with redistanced=True, of the exact distance "
          "field of the same surface (volumeToMesh then meshToLevelSet), which fails on "
          "features under a voxel too.")
      .def("check_level_sets", &Scene::checkLevelSets, nb::call_guard<nb::gil_scoped_release>(),
           "'' if OpenVDB checkLevelSet passes for every grid, else the messages.")
      .def(
          "apply_deposit",
          [](Scene& s, const std::string& name, std::array<double, 3> base,
             std::array<double, 3> normal, double height,
             double radius) { return s.applyDeposit(name, v3(base), v3(normal), height, radius); },
          "name"_a, "base"_a, "normal"_a, "height"_a, "radius"_a,
          "Write one f_c deposit (base centre, axis normal, h1, x1) into an object's snow with "
          "the local update of run_stage; returns the measured volume gained [m^3].")
      .def("time_tracker_normalize", &Scene::timeTrackerNormalize, "masked"_a = false,
           "mask_voxels"_a = 1000, nb::call_guard<nb::gil_scoped_release>(),
           "Seconds of one OpenVDB LevelSetTracker::normalize (optionally with a mask of "
           "mask_voxels voxels) on a copy of the first snow grid: the global renormalisation "
           "the local update avoids (benchmark reference).");
}

}  // namespace

nb::class_<Scene> bindScene(nb::module_& m) {
  nb::class_<Scene> scene(m, "Scene",
                          "Objects with a solid and a snow level set; runs stages of snowfall.");
  scene.def(nb::init<double, double>(), "voxel_size"_a = 0.02, "half_width"_a = 3.0)
      .def_prop_ro("voxel_size", &Scene::voxelSize)
      .def_prop_ro("half_width", &Scene::halfWidth)
      .def(
          "add_object",
          [](Scene& s, const std::string& name, const Points& points,
             nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> tris,
             double smoothness) {
            const auto p = points3(points, "points");
            if (tris.shape(1) != 3) throw std::invalid_argument("triangles must have shape (M, 3)");
            std::vector<Vec3s> pts(p.size());
            for (size_t i = 0; i < p.size(); ++i) pts[i] = Vec3s(p[i]);
            std::vector<Vec3I> t(tris.shape(0));
            const int32_t* d = tris.data();
            for (size_t i = 0; i < t.size(); ++i) {
              for (int a = 0; a < 3; ++a)
                if (d[3 * i + a] < 0) throw std::invalid_argument("triangles has negative indices");
              t[i] = Vec3I(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
            }
            nb::gil_scoped_release r;
            s.addObject(name, pts, t, smoothness);
          },
          "name"_a, "points"_a, "triangles"_a, "smoothness"_a = 0.5,
          "Add a closed mesh (points (N,3) float, triangles (M,3) int32) as a solid level set "
          "(meshToLevelSet); its snow starts as a deep copy. smoothness is C_smooth in [0, 1].")
      .def_prop_ro("object_names", &Scene::objectNames)
      .def(
          "save",
          [](const Scene& s, const std::string& path) {
            nb::gil_scoped_release r;
            s.save(path);
          },
          "path"_a,
          "Write grids snow_<name> and solid_<name> (file metadata voxel_size, half_width) to "
          "a .vdb, atomically (temporary file, then rename).")
      .def(
          "load",
          [](Scene& s, const std::string& path) {
            nb::gil_scoped_release r;
            s.load(path);
          },
          "path"_a,
          "Resume: replace every object's snow by snow_<name> from the file. OSError if "
          "unreadable; ValueError if a grid is missing or has another voxel size / half width.")
      .def(
          "mesh_snow",
          [](const Scene& s, double adaptivity) {
            MeshData md;
            {
              nb::gil_scoped_release r;
              md = s.meshSnow(adaptivity);
            }
            return meshToNumpy(std::move(md));
          },
          "adaptivity"_a = 0.0,
          "Snow-only surface (union of snows minus union of solids), volumeToMesh: "
          "(points float32 (N,3), triangles int32 (M,3)).")
      .def(
          "mesh_surface",
          [](const Scene& s, double voxelSize, double adaptivity) {
            MeshData md;
            {
              nb::gil_scoped_release r;
              md = s.meshSurface(voxelSize, adaptivity);
            }
            return meshToNumpy(std::move(md));
          },
          "voxel_size"_a, "adaptivity"_a = 0.0,
          "Union over objects of snow and solid, resampled to voxel_size (for snappyHexMesh).");
  bindMeasures(scene);
  return scene;
}

}  // namespace snow::py
