// Python bindings of snow_core (nanobind). Arrays cross as numpy; bad input raises ValueError.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <cstring>
#include <string>

#include "snow_core/physics.h"
#include "snow_core/scene.h"
#include "snow_core/version.h"
#include "snow_core/wind.h"

namespace nb = nanobind;
using namespace nb::literals;
using snow::Vec3d;

namespace {

using Array2d = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

template <typename T>
nb::ndarray<nb::numpy, T> toNumpy(std::vector<T>&& v, std::initializer_list<size_t> shape) {
  auto* heap = new std::vector<T>(std::move(v));
  nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

std::vector<Vec3d> points3(const Array2d& a, const char* what) {
  if (a.shape(1) != 3)
    throw std::invalid_argument(std::string(what) + " must have shape (N, 3), got (" +
                                std::to_string(a.shape(0)) + ", " + std::to_string(a.shape(1)) +
                                ")");
  std::vector<Vec3d> out(a.shape(0));
  const double* d = a.data();
  for (size_t i = 0; i < out.size(); ++i) {
    out[i] = Vec3d(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    if (!std::isfinite(out[i].x()) || !std::isfinite(out[i].y()) || !std::isfinite(out[i].z()))
      throw std::invalid_argument(std::string(what) + " has non-finite values");
  }
  return out;
}

nb::ndarray<nb::numpy, double> vec3ToNumpy(const std::vector<Vec3d>& v) {
  std::vector<double> flat(3 * v.size());
  for (size_t i = 0; i < v.size(); ++i)
    for (int a = 0; a < 3; ++a) flat[3 * i + a] = v[i][a];
  return toNumpy(std::move(flat), {v.size(), 3});
}

nb::tuple meshToNumpy(snow::MeshData&& m) {
  std::vector<float> p(3 * m.points.size());
  for (size_t i = 0; i < m.points.size(); ++i)
    for (int a = 0; a < 3; ++a) p[3 * i + a] = m.points[i][a];
  std::vector<int32_t> t(3 * m.triangles.size());
  for (size_t i = 0; i < m.triangles.size(); ++i)
    for (int a = 0; a < 3; ++a) t[3 * i + a] = int32_t(m.triangles[i][a]);
  const size_t np = m.points.size(), nt = m.triangles.size();
  return nb::make_tuple(toNumpy(std::move(p), {np, 3}), toNumpy(std::move(t), {nt, 3}));
}

Vec3d v3(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

snow::Wind makeWind(double speed, std::array<double, 3> direction, double roughness,
                    double referenceHeight, nb::object velocity, std::array<double, 3> origin,
                    double spacing, nb::object mask, nb::object k, double groundLevel) {
  snow::Wind w(speed, v3(direction), roughness, referenceHeight, groundLevel);
  if (velocity.is_none()) {
    if (!mask.is_none() || !k.is_none())
      throw std::invalid_argument("Wind: fluid_mask and k need a velocity grid");
    return w;
  }
  using F4 = nb::ndarray<const float, nb::ndim<4>, nb::c_contig, nb::device::cpu>;
  using F3 = nb::ndarray<const float, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
  using U3 = nb::ndarray<const uint8_t, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
  F4 vel;
  if (!nb::try_cast(velocity, vel))
    throw std::invalid_argument("Wind: velocity must be a float32 array of shape (nx,ny,nz,3)");
  if (vel.shape(3) != 3) throw std::invalid_argument("Wind: velocity must have shape (nx,ny,nz,3)");
  const int nx = int(vel.shape(0)), ny = int(vel.shape(1)), nz = int(vel.shape(2));
  const size_t n = size_t(nx) * ny * nz;
  std::vector<float> u(vel.data(), vel.data() + 3 * n);
  std::vector<uint8_t> m;
  std::vector<float> kk;
  auto sameShape = [&](size_t a, size_t b, size_t c) {
    return int(a) == nx && int(b) == ny && int(c) == nz;
  };
  if (!mask.is_none()) {
    U3 ma;
    if (!nb::try_cast(mask, ma))
      throw std::invalid_argument("Wind: fluid_mask must be a uint8 array of shape (nx,ny,nz)");
    if (!sameShape(ma.shape(0), ma.shape(1), ma.shape(2)))
      throw std::invalid_argument("Wind: fluid_mask must have the shape (nx,ny,nz) of velocity");
    m.assign(ma.data(), ma.data() + n);
  }
  if (!k.is_none()) {
    F3 ka;
    if (!nb::try_cast(k, ka))
      throw std::invalid_argument("Wind: k must be a float32 array of shape (nx,ny,nz)");
    if (!sameShape(ka.shape(0), ka.shape(1), ka.shape(2)))
      throw std::invalid_argument("Wind: k must have the shape (nx,ny,nz) of velocity");
    kk.assign(ka.data(), ka.data() + n);
  }
  w.setGrid(std::move(u), std::move(m), std::move(kk), nx, ny, nz, v3(origin), spacing);
  return w;
}

nb::dict statsToDict(const snow::StageStats& s) {
  nb::dict d;
  d["emitted"] = s.emitted;
  d["eroded"] = s.eroded;
  d["deposited"] = s.deposited;
  d["left"] = s.left;
  d["discarded"] = s.discarded;
  d["in_flight"] = s.inFlight;
  d["sliding"] = s.sliding;
  d["level_set"] = s.levelSet;
  d["packages"] = s.packages;
  d["slide_packages"] = s.slidePackages;
  d["collisions"] = s.collisions;
  d["updates"] = s.updates;
  d["unstable_collisions"] = s.unstable;
  d["cancelled_collisions"] = s.cancelled;
  d["released"] = s.released;
  d["discarded_packages"] = s.discardedPackages;
  d["discarded_steps"] = s.discardedSteps;
  d["packed"] = s.packed;
  d["packed_packages"] = s.packedPackages;
  d["hops"] = s.hops;
  d["scour_landings"] = s.scourLandings;
  d["saltation_stops"] = s.saltationStops;
  d["avalanched"] = s.avalanched;
  d["avalanches"] = s.avalanches;
  d["max_slope_deg"] = s.maxSlopeDeg;
  d["theta_aor_deg"] = s.thetaAorDeg;
  d["voxels"] = s.voxels;
  d["seconds"] = s.seconds;
  d["update_seconds"] = s.updateSeconds;
  return d;
}

}  // namespace

void bindFlakes(nb::module_& m);   // bindings/flakes.cpp (snowflakes in a transient wind)
void bindErosion(nb::module_& m);  // bindings/erosion.cpp (Scene.erode, wind erosion)

NB_MODULE(snow_core, m) {
  m.doc() =
      "Snow engine on OpenVDB (Hinks 2006 ch. 3 with docs/design.md's corrections): dual level "
      "sets, snow and slide packages, stable deposition, local level-set growth.\n\n"
      "Example::\n\n"
      "    import snow_core as sc\n"
      "    scene = sc.Scene(voxel_size=0.02, half_width=3)\n"
      "    scene.add_object('ground', points, triangles, 0.8)\n"
      "    p = sc.StageParams(); p.volume = 0.5; p.source_origin = (0, 0, 3)\n"
      "    stats = scene.run_stage(sc.Wind(speed=0.0), p)\n";

  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const snow::FileError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    }
  });

  m.def("openvdb_version", &snow::openvdbVersion, "OpenVDB version snow_core was built with.");
  m.def("theta_aor_deg", &snow::thetaAorDeg, "temperature_c"_a,
        "Angle of repose [deg] (eq. 3.19, |T| in the second branch): the elevation angle of "
        "the surface normal below which snow does not rest.");
  m.def("flake_radius", &snow::flakeRadius, "temperature_c"_a,
        "Mean snowflake radius [m] (eq. 3.1).");
  m.def("flake_density", &snow::flakeDensity, "temperature_c"_a,
        "Snowflake density [kg/m^3] (eq. 3.2 with the eq. 3.1 radius; dry below -1 C).");
  m.def(
      "collision_function",
      [](double x, double h1, double x1, double c) {
        if (!(x1 > 0.0) || !(h1 >= 0.0) || !(c >= 0.0 && c <= 1.0))
          throw std::invalid_argument("collision_function: need x1 > 0, h1 >= 0, 0 <= c <= 1");
        return snow::collisionFunction(x, h1, x1, c);
      },
      "x"_a, "h1"_a, "x1"_a, "c_smooth"_a,
      "f_c(x) of eq. 3.20 with the C1 quadratic of docs/design.md, P(x) = h1(1 - C/2) - "
      "h1 x^2/(2 C x1^2) on [0, C x1], and the line h1(1 - x/x1) up to x1.");
  m.def(
      "collision_volume",
      [](double h1, double x1, double c) {
        if (!(x1 > 0.0) || !(h1 >= 0.0) || !(c >= 0.0 && c <= 1.0))
          throw std::invalid_argument("collision_volume: need x1 > 0, h1 >= 0, 0 <= c <= 1");
        return snow::collisionVolume(h1, x1, c);
      },
      "h1"_a, "x1"_a, "c_smooth"_a,
      "Volume of the f_c solid of revolution: pi h1 x1^2 (1/3 - C^3/12) (eq. 3.23 corrected).");

  nb::class_<snow::Wind>(m, "Wind",
                         "Wind seen by snow packages: trilinear inside a sampled grid (node "
                         "(i,j,k) at origin + spacing*(i,j,k)), the global log-law profile "
                         "u(z) = speed ln((z - ground_level + z0)/z0) / ln((zref + z0)/z0) "
                         "outside it, zero inside solids (fluid_mask 0). speed=0 and no "
                         "velocity grid is no wind.")
      .def(
          "__init__",
          [](snow::Wind* self, double speed, std::array<double, 3> direction, double roughness,
             double referenceHeight, nb::object velocity, std::array<double, 3> origin,
             double spacing, nb::object mask, nb::object k, double groundLevel) {
            new (self) snow::Wind(makeWind(speed, direction, roughness, referenceHeight, velocity,
                                           origin, spacing, mask, k, groundLevel));
          },
          "speed"_a = 5.0, "direction"_a = std::array<double, 3>{1.0, 0.0, 0.0},
          "roughness"_a = 0.01, "reference_height"_a = 10.0, "velocity"_a = nb::none(),
          "origin"_a = std::array<double, 3>{0.0, 0.0, 0.0}, "spacing"_a = 0.25,
          "fluid_mask"_a = nb::none(), "k"_a = nb::none(), "ground_level"_a = 0.0,
          "velocity: float32 (nx,ny,nz,3); fluid_mask: uint8 (nx,ny,nz), 1 = fluid; "
          "k: float32 (nx,ny,nz) turbulent kinetic energy for turbulent dispersion.")
      .def(
          "sample",
          [](const snow::Wind& w, const Array2d& pts) {
            const auto p = points3(pts, "points");
            std::vector<Vec3d> out(p.size());
            for (size_t i = 0; i < p.size(); ++i) out[i] = w.velocity(p[i]);
            return vec3ToNumpy(out);
          },
          "points"_a, "Wind velocity at points (N,3) -> (N,3).")
      .def_prop_ro("speed", &snow::Wind::speed)
      .def_prop_ro("has_grid", &snow::Wind::hasGrid)
      .def_prop_ro("calm", &snow::Wind::calm);

  nb::class_<snow::StageParams>(m, "StageParams",
                                "Parameters of one stage; every attribute has a default.")
      .def(nb::init<>())
      .def_rw("temperature", &snow::StageParams::temperature, "[C], <= 0")
      .def_rw("gravity", &snow::StageParams::gravity, "[m/s^2]")
      .def_rw("air_density", &snow::StageParams::airDensity, "[kg/m^3]")
      .def_rw("seed", &snow::StageParams::seed)
      .def_rw("stage", &snow::StageParams::stage)
      .def_rw("volume", &snow::StageParams::volume, "snow volume to emit this stage [m^3]")
      .def_rw("source_origin", &snow::StageParams::sourceOrigin,
              "spawn rectangle: origin + a*source_u + b*source_v, a, b uniform in [0, 1)")
      .def_rw("source_u", &snow::StageParams::sourceU)
      .def_rw("source_v", &snow::StageParams::sourceV)
      .def_rw("package_radius", &snow::StageParams::packageRadius, "[m]")
      .def_rw("min_slide_radius", &snow::StageParams::minSlideRadius, "[m]")
      .def_rw("slide_split", &snow::StageParams::slideSplit)
      .def_rw("update_every", &snow::StageParams::updateEvery,
              "valid collisions per level-set update")
      .def_rw("slide_acceleration", &snow::StageParams::slideAcceleration, "alpha of eq. 3.13")
      .def_rw("turbulent_dispersion", &snow::StageParams::turbulentDispersion)
      .def_rw("domain_min", &snow::StageParams::domainMin,
              "packages outside [domain_min, domain_max] have left; None = scene + source box")
      .def_rw("domain_max", &snow::StageParams::domainMax)
      .def_rw("threads", &snow::StageParams::threads, "0 = all cores")
      .def_rw("lift_radius_max", &snow::StageParams::liftRadiusMax,
              "lift circle radius R drawn in [0, this] (eq. 3.6); 0 disables lift")
      .def_rw("slide_deposit_fraction", &snow::StageParams::slideDepositFraction,
              "a slide package rests where this share of its volume can deposit")
      .def_rw("max_generations", &snow::StageParams::maxGenerations)
      .def_rw("avalanche_depth", &snow::StageParams::avalancheDepth,
              "angle-of-repose relaxation: repose cone depth in package radii (0 = off)")
      .def_rw("max_flight_steps", &snow::StageParams::maxFlightSteps)
      .def_rw("max_slide_steps", &snow::StageParams::maxSlideSteps)
      .def_rw("entrain_positions", &snow::StageParams::entrainPositions,
              "extra packages (Scene.erode re-entrainment), emitted after the source ones")
      .def_rw("entrain_volumes", &snow::StageParams::entrainVolumes, "their volumes [m^3]")
      .def_rw("scour_points", &snow::StageParams::scourPoints,
              "CFD wall face centres [m]; a package landing nearest a face settles with the "
              "share scour_law gives for its u*, else saltates on (stats 'hops')")
      .def_rw("scour_sizes", &snow::StageParams::scourSizes, "face sizes sqrt(area) [m]")
      .def_rw("scour_u_star", &snow::StageParams::scourUStar, "face friction velocity u* [m/s]")
      .def_rw("scour_threshold", &snow::StageParams::scourThreshold,
              "threshold friction velocity u*t [m/s]")
      .def_rw("scour_law", &snow::StageParams::scourLaw,
              "'threshold': nothing settles where u* > u*t; 'tominaga': a landing settles "
              "with probability 1 - u*^2/u*t^2 (Tominaga et al. 2011)")
      .def("validate", &snow::StageParams::validate, "voxel_size"_a = 0.0,
           "Raise ValueError if a parameter is out of range for this voxel size.");

  m.def(
      "simulate_package",
      [](const snow::Wind& w, const snow::StageParams& p, std::array<double, 3> pos,
         double duration, double voxelSize, double halfWidth, std::optional<double> uMax,
         std::optional<std::array<double, 3>> vel) {
        std::optional<Vec3d> v0;
        if (vel) v0 = v3(*vel);
        snow::Trajectory tr;
        {
          nb::gil_scoped_release r;
          tr = snow::simulatePackage(w, p, v3(pos), duration, voxelSize, halfWidth, uMax, v0);
        }
        nb::dict d;
        const size_t n = tr.t.size();
        d["t"] = toNumpy(std::move(tr.t), {n});
        d["x"] = vec3ToNumpy(tr.x);
        d["v"] = vec3ToNumpy(tr.v);
        d["u_max"] = tr.uMax;
        d["terminal_speed"] = tr.terminalSpeed;
        return d;
      },
      "wind"_a, "params"_a, "position"_a, "duration"_a, "voxel_size"_a = 0.02, "half_width"_a = 3.0,
      "u_max"_a = nb::none(), "velocity"_a = nb::none(),
      "Integrate one snow package (package 0 of params.seed/stage) for duration seconds with "
      "the run_stage motion model and time step, without collisions. Returns t (N,), x (N,3), "
      "v (N,3), u_max and terminal_speed = u_max sqrt(1 - rho_air/rho_snow).");

  nb::class_<snow::Scene>(m, "Scene",
                          "Objects with a solid and a snow level set; runs stages of snowfall.")
      .def(nb::init<double, double>(), "voxel_size"_a = 0.02, "half_width"_a = 3.0)
      .def_prop_ro("voxel_size", &snow::Scene::voxelSize)
      .def_prop_ro("half_width", &snow::Scene::halfWidth)
      .def(
          "add_object",
          [](snow::Scene& s, const std::string& name, const Array2d& points,
             nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu> tris,
             double smoothness) {
            const auto p = points3(points, "points");
            if (tris.shape(1) != 3) throw std::invalid_argument("triangles must have shape (M, 3)");
            std::vector<snow::Vec3s> pts(p.size());
            for (size_t i = 0; i < p.size(); ++i) pts[i] = snow::Vec3s(p[i]);
            std::vector<snow::Vec3I> t(tris.shape(0));
            const int32_t* d = tris.data();
            for (size_t i = 0; i < t.size(); ++i) {
              for (int a = 0; a < 3; ++a)
                if (d[3 * i + a] < 0) throw std::invalid_argument("triangles has negative indices");
              t[i] = snow::Vec3I(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
            }
            nb::gil_scoped_release r;
            s.addObject(name, pts, t, smoothness);
          },
          "name"_a, "points"_a, "triangles"_a, "smoothness"_a = 0.5,
          "Add a closed mesh (points (N,3) float, triangles (M,3) int32) as a solid level set "
          "(meshToLevelSet); its snow starts as a deep copy. smoothness is C_smooth in [0, 1].")
      .def_prop_ro("object_names", &snow::Scene::objectNames)
      .def(
          "save",
          [](const snow::Scene& s, const std::string& path) {
            nb::gil_scoped_release r;
            s.save(path);
          },
          "path"_a,
          "Write grids snow_<name> and solid_<name> (file metadata voxel_size, half_width) to "
          "a .vdb, atomically (temporary file, then rename).")
      .def(
          "load",
          [](snow::Scene& s, const std::string& path) {
            nb::gil_scoped_release r;
            s.load(path);
          },
          "path"_a,
          "Resume: replace every object's snow by snow_<name> from the file. OSError if "
          "unreadable; ValueError if a grid is missing or has another voxel size / half width.")
      .def(
          "run_stage",
          [](snow::Scene& s, const snow::Wind& w, const snow::StageParams& p, nb::object progress,
             bool trace) {
            snow::ProgressFn fn = [&](const snow::Progress& pr) -> bool {
              nb::gil_scoped_acquire g;
              if (PyErr_CheckSignals() != 0) return false;
              if (progress.is_none()) return true;
              try {
                nb::dict d;
                d["packages_done"] = pr.packagesDone;
                d["packages_total"] = pr.packagesTotal;
                d["packages"] = pr.packagesEmitted;
                d["slide_packages"] = pr.slidePackages;
                d["collisions"] = pr.collisions;
                d["updates"] = pr.updates;
                d["deposited"] = pr.deposited;
                d["seconds"] = pr.seconds;
                progress(d);
              } catch (nb::python_error& e) {
                e.restore();
                return false;
              }
              return true;
            };
            snow::StageStats st;
            bool interrupted = false;
            {
              nb::gil_scoped_release r;
              try {
                st = s.runStage(w, p, fn, trace);
              } catch (const snow::Interrupted&) {
                interrupted = true;
              }
            }
            if (interrupted) {
              if (PyErr_Occurred()) throw nb::python_error();
              throw std::runtime_error("run_stage interrupted");
            }
            return statsToDict(st);
          },
          "wind"_a, "params"_a, "progress"_a = nb::none(), "trace"_a = false,
          "Run one stage until every package settled; returns a dict of volumes [m^3] "
          "(emitted + eroded = deposited + left + discarded + in_flight + sliding) and counters. "
          "progress(dict) is called about every 0.5 s; Ctrl-C interrupts (the scene then holds "
          "the snow deposited so far).")
      .def(
          "mesh_snow",
          [](const snow::Scene& s, double adaptivity) {
            snow::MeshData md;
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
          [](const snow::Scene& s, double voxelSize, double adaptivity) {
            snow::MeshData md;
            {
              nb::gil_scoped_release r;
              md = s.meshSurface(voxelSize, adaptivity);
            }
            return meshToNumpy(std::move(md));
          },
          "voxel_size"_a, "adaptivity"_a = 0.0,
          "Union over objects of snow and solid, resampled to voxel_size (for snappyHexMesh).")
      .def("snow_volume", &snow::Scene::snowVolume, nb::call_guard<nb::gil_scoped_release>(),
           "Snow-only volume [m^3] (levelSetVolume of union snow minus union solid).")
      .def(
          "depth_raster",
          [](const snow::Scene& s, std::array<double, 2> o, double spacing, int nx, int ny) {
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
      .def("max_slope_deg", &snow::Scene::maxSlopeDeg, nb::call_guard<nb::gil_scoped_release>(),
           "99th area-weighted percentile of the snow slope [deg] over free-surface faces "
           "(>= 2 voxels from every solid, facing up).")
      .def("voxel_count", &snow::Scene::voxelCount, "Active voxels of all snow grids.")
      .def(
          "bounds",
          [](const snow::Scene& s) {
            Vec3d lo(0.0), hi(0.0);
            if (!s.bounds(lo, hi)) throw std::invalid_argument("the scene has no objects");
            return nb::make_tuple(nb::make_tuple(lo.x(), lo.y(), lo.z()),
                                  nb::make_tuple(hi.x(), hi.y(), hi.z()));
          },
          "((xmin,ymin,zmin),(xmax,ymax,zmax)) of the union of snow and solid active voxels.")
      .def(
          "sample_phi",
          [](const snow::Scene& s, const Array2d& pts) {
            auto v = s.samplePhi(points3(pts, "points"));
            const size_t n = v.size();
            return toNumpy(std::move(v), {n});
          },
          "points"_a, "Union snow level set (trilinear) at points (N,3).")
      .def(
          "sample_solid_phi",
          [](const snow::Scene& s, const Array2d& pts) {
            auto v = s.sampleSolidPhi(points3(pts, "points"));
            const size_t n = v.size();
            return toNumpy(std::move(v), {n});
          },
          "points"_a, "Union solid level set (trilinear) at points (N,3).")
      .def(
          "eikonal_failures",
          [](const snow::Scene& s, bool redistanced) {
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
      .def("check_level_sets", &snow::Scene::checkLevelSets,
           nb::call_guard<nb::gil_scoped_release>(),
           "'' if OpenVDB checkLevelSet passes for every grid, else the messages.")
      .def(
          "last_trace",
          [](const snow::Scene& s) {
            const snow::Trace& t = s.lastTrace();
            nb::dict d;
            d["deposits"] = vec3ToNumpy(t.deposits);
            d["deposit_volumes"] =
                toNumpy(std::vector<double>(t.depositVolumes), {t.depositVolumes.size()});
            d["slide_paths"] = vec3ToNumpy(t.slidePaths);
            d["slide_path_ids"] =
                toNumpy(std::vector<uint32_t>(t.slidePathIds), {t.slidePathIds.size()});
            d["left"] = vec3ToNumpy(t.left);
            d["discards"] = vec3ToNumpy(t.discards);
            d["discard_volumes"] =
                toNumpy(std::vector<double>(t.discardVolumes), {t.discardVolumes.size()});
            d["packs"] = vec3ToNumpy(t.packs);
            d["pack_volumes"] = toNumpy(std::vector<double>(t.packVolumes), {t.packVolumes.size()});
            d["avalanches"] = vec3ToNumpy(t.avalanches);
            d["avalanche_volumes"] =
                toNumpy(std::vector<double>(t.avalancheVolumes), {t.avalancheVolumes.size()});
            return d;
          },
          "Trace of the last run_stage(trace=True): deposits (N,3), deposit_volumes (N,), "
          "slide_paths (M,3) with slide_path_ids (M,), left (K,3), discards (J,3) with "
          "discard_volumes (J,), packs (P,3) with pack_volumes (P,), avalanches (Q,3) with "
          "avalanche_volumes (Q,).")
      .def(
          "last_update_log",
          [](const snow::Scene& s) {
            const auto& log = s.lastUpdateLog();
            const size_t n = log.size();
            std::vector<double> c(n), wv(n), rv(n), pk(n), ws(n), rs(n), g(n);
            for (size_t i = 0; i < n; ++i) {
              c[i] = double(log[i].collisions);
              wv[i] = double(log[i].writtenVoxels);
              rv[i] = double(log[i].renormalizedVoxels);
              pk[i] = double(log[i].packagesSoFar);
              ws[i] = log[i].writeSeconds;
              rs[i] = log[i].renormSeconds;
              g[i] = log[i].gained;
            }
            nb::dict d;
            d["collisions"] = toNumpy(std::move(c), {n});
            d["written_voxels"] = toNumpy(std::move(wv), {n});
            d["renormalized_voxels"] = toNumpy(std::move(rv), {n});
            d["packages_so_far"] = toNumpy(std::move(pk), {n});
            d["write_seconds"] = toNumpy(std::move(ws), {n});
            d["renorm_seconds"] = toNumpy(std::move(rs), {n});
            d["gained"] = toNumpy(std::move(g), {n});
            return d;
          },
          "Per level-set update of the last run_stage: collisions, voxels written and "
          "renormalised, packages emitted so far, seconds, volume gained.")
      .def(
          "apply_deposit",
          [](snow::Scene& s, const std::string& name, std::array<double, 3> base,
             std::array<double, 3> normal, double height,
             double radius) { return s.applyDeposit(name, v3(base), v3(normal), height, radius); },
          "name"_a, "base"_a, "normal"_a, "height"_a, "radius"_a,
          "Write one f_c deposit (base centre, axis normal, h1, x1) into an object's snow with "
          "the local update of run_stage; returns the measured volume gained [m^3].")
      .def("time_tracker_normalize", &snow::Scene::timeTrackerNormalize, "masked"_a = false,
           "mask_voxels"_a = 1000, nb::call_guard<nb::gil_scoped_release>(),
           "Seconds of one OpenVDB LevelSetTracker::normalize (optionally with a mask of "
           "mask_voxels voxels) on a copy of the first snow grid: the global renormalisation "
           "the local update avoids (benchmark reference).");
  bindFlakes(m);
  bindErosion(m);
}
