// Python bindings of the snowflake system (snow_core/flakes.h).
#include "snow_core/flakes.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bind.h"
#include "numpy.h"
#include "snow_core/physics.h"
#include "snow_core/scene.h"

namespace snow::py {

using namespace nb::literals;

namespace {

template <typename F>
nb::ndarray<nb::numpy, double> perFlake3(const FlakeSystem& s, F get) {
  std::vector<Vec3d> out;
  out.reserve(s.size());
  for (const Flake& f : s.flakes()) out.push_back(get(f));
  return toNumpy(out);
}

template <typename F>
nb::ndarray<nb::numpy, double> perFlake(const FlakeSystem& s, F get) {
  const auto& fl = s.flakes();
  std::vector<double> out(fl.size());
  for (size_t i = 0; i < fl.size(); ++i) out[i] = get(fl[i]);
  return toNumpy(std::move(out), {fl.size()});
}

// A Scene's snow level sets reach the flake system through a Scene::save file: the flakes
// keep their own copy of the frozen snow, independent of the scene's lifetime.
FlakeSystem fromScene(const Scene& scene, const FlakeParams& p, size_t count, uint64_t seed) {
  static std::atomic<uint64_t> serial{0};
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() /
      ("snowdrift_flakes_" + std::to_string(::getpid()) + "_" + std::to_string(serial++) + ".vdb");
  scene.save(path.string());
  try {
    FlakeSystem s = FlakeSystem::fromFile(path.string(), p, count, seed);
    std::remove(path.string().c_str());
    return s;
  } catch (...) {
    std::remove(path.string().c_str());
    throw;
  }
}

void bindFlakeParams(nb::module_& m) {
  using P = FlakeParams;
  nb::class_<P>(m, "FlakeParams",
                "Parameters of a snowflake animation; every attribute has a default.")
      .def(nb::init<>())
      .def_rw("temperature", &P::temperature, "[C]")
      .def_rw("gravity", &P::gravity, "[m/s^2]")
      .def_rw("air_density", &P::airDensity, "rho_air [kg/m^3]")
      .def_rw("source_origin", &P::sourceOrigin,
              "spawn rectangle: origin + a*source_u + b*source_v, a, b uniform in [0, 1)")
      .def_rw("source_u", &P::sourceU)
      .def_rw("source_v", &P::sourceV)
      .def_rw("domain_min", &P::domainMin,
              "flakes outside [domain_min, domain_max] are respawned; None = the level sets' "
              "and the source's bounding box, 1 m above the source")
      .def_rw("domain_max", &P::domainMax)
      .def_rw("radius_spread", &P::radiusSpread,
              "flake radius = eq. 3.1 mean x (1 + s), s uniform in [-spread, spread]")
      .def_rw("lift_radius_max", &P::liftRadiusMax, "R of eq. 3.6 drawn in [0, this] [m]")
      .def_rw("turbulent_dispersion", &P::turbulentDispersion,
              "random walk from the wind's k (as run_stage's option)")
      .def_rw("prefill", &P::prefill,
              "start with the flakes spread over the column below the source rectangle")
      .def_rw("start_at_rest", &P::startAtRest,
              "new flakes start at rest (default: at terminal speed in the local wind)")
      .def_rw("templates", &P::templates, "template ids are drawn in [0, templates)")
      .def_rw("threads", &P::threads, "0 = all cores")
      .def_rw("max_steps_per_frame", &P::maxStepsPerFrame)
      .def("validate", &P::validate, "Raise ValueError if a parameter is out of range.");
}

/// The per-flake arrays and counters of a FlakeSystem, as read-only properties.
void bindFlakeState(nb::class_<FlakeSystem>& cls) {
  cls.def_prop_ro("count", &FlakeSystem::size)
      .def_prop_ro(
          "positions",
          [](const FlakeSystem& s) { return perFlake3(s, [](const Flake& f) { return f.f.x; }); },
          nb::rv_policy::move, "(N,3) float64 [m]")
      .def_prop_ro(
          "velocities",
          [](const FlakeSystem& s) { return perFlake3(s, [](const Flake& f) { return f.f.u; }); },
          nb::rv_policy::move, "(N,3) flake velocity u_snowflake (without the lift velocity) [m/s]")
      .def_prop_ro(
          "axes",
          [](const FlakeSystem& s) { return perFlake3(s, [](const Flake& f) { return f.axis; }); },
          nb::rv_policy::move, "(N,3) unit rotation axes")
      .def_prop_ro(
          "angles",
          [](const FlakeSystem& s) {
            return perFlake(s, [](const Flake& f) { return f.f.angle; });
          },
          nb::rv_policy::move, "(N,) rotation angle theta of eq. 3.10 [rad]")
      .def_prop_ro(
          "orientations",
          [](const FlakeSystem& s) {
            std::vector<double> out(4 * s.size());
            for (size_t i = 0; i < s.size(); ++i) {
              const auto q = s.orientation(i);
              for (int a = 0; a < 4; ++a) out[4 * i + a] = q[a];
            }
            return toNumpy(std::move(out), {s.size(), 4});
          },
          nb::rv_policy::move, "(N,4) unit quaternions (w, x, y, z): angle about axis")
      .def_prop_ro(
          "radii",
          [](const FlakeSystem& s) { return perFlake(s, [](const Flake& f) { return f.radius; }); },
          nb::rv_policy::move, "(N,) flake radius [m] (eq. 3.1 with spread)")
      .def_prop_ro(
          "scales",
          [](const FlakeSystem& s) {
            const double r = s.meanRadius();
            return perFlake(s, [r](const Flake& f) { return f.radius / r; });
          },
          nb::rv_policy::move,
          "(N,) radius / mean_radius: the scale of a template mesh of the mean radius")
      .def_prop_ro(
          "densities",
          [](const FlakeSystem& s) {
            return perFlake(s, [](const Flake& f) { return f.density; });
          },
          nb::rv_policy::move, "(N,) flake density [kg/m^3] (eq. 3.2 with the flake's radius)")
      .def_prop_ro(
          "u_max",
          [](const FlakeSystem& s) { return perFlake(s, [](const Flake& f) { return f.f.uMax; }); },
          nb::rv_policy::move, "(N,) terminal-velocity parameter u_max of eq. 3.5 [m/s]")
      .def_prop_ro(
          "terminal_speeds",
          [](const FlakeSystem& s) {
            MotionModel m = s.model();
            return perFlake(s, [&m](const Flake& f) {
              m.snowDensity = f.density;
              return m.terminalSpeed(f.f.uMax);
            });
          },
          nb::rv_policy::move, "(N,) still-air terminal speed u_max sqrt(1 - rho_air/rho) [m/s]")
      .def_prop_ro(
          "template_ids",
          [](const FlakeSystem& s) {
            const auto& fl = s.flakes();
            std::vector<int32_t> out(fl.size());
            for (size_t i = 0; i < fl.size(); ++i) out[i] = int32_t(fl[i].templateId);
            return toNumpy(std::move(out), {fl.size()});
          },
          nb::rv_policy::move, "(N,) int32 template mesh index")
      .def_prop_ro("mean_radius", &FlakeSystem::meanRadius, "eq. 3.1 radius [m]")
      .def_prop_ro("voxel_size", &FlakeSystem::voxelSize)
      .def_prop_ro("beta", &FlakeSystem::beta, "(half_width - 1) voxel sizes [m]")
      .def_prop_ro(
          "max_step", [](const FlakeSystem& s) { return s.model().maxDistance; },
          "d_max = 0.9 * 2 * beta of eq. 3.18 [m]")
      .def_prop_ro("domain_min",
                   [](const FlakeSystem& s) {
                     const Vec3d v = s.domainMin();
                     return std::array<double, 3>{v.x(), v.y(), v.z()};
                   })
      .def_prop_ro("domain_max",
                   [](const FlakeSystem& s) {
                     const Vec3d v = s.domainMax();
                     return std::array<double, 3>{v.x(), v.y(), v.z()};
                   })
      .def_prop_ro(
          "frame", [](const FlakeSystem& s) { return s.counters().frames; },
          "frames stepped so far")
      .def_prop_ro(
          "time", [](const FlakeSystem& s) { return s.counters().time; }, "simulated time [s]")
      .def_prop_ro(
          "respawned", [](const FlakeSystem& s) { return s.counters().respawned; },
          "flakes spawned anew on the source since construction")
      .def_prop_ro(
          "counters",
          [](const FlakeSystem& s) {
            const auto& c = s.counters();
            nb::dict d;
            d["frames"] = c.frames;
            d["hits"] = c.hits;
            d["left"] = c.left;
            d["respawned"] = c.respawned;
            d["stalled"] = c.stalled;
            d["steps"] = c.steps;
            d["time"] = c.time;
            return d;
          },
          "frames, hits (reached the snow), left (the domain), respawned, stalled, steps "
          "(movement-model steps), time [s]");
}

}  // namespace

void bindFlakes(nb::module_& m) {
  m.def("is_dry_snow", &isDrySnow, "temperature_c"_a,
        "True below -1 C: dry snow (C_dry of eq. 3.2, u_max in [0.5, 1.5], 10 triangles per "
        "flake-mesh layer); wet from -1 C up.");

  bindFlakeParams(m);
  nb::class_<FlakeSystem> cls(
      m, "FlakeSystem",
      "A constant number of falling snowflakes over a frozen snow scene (Hinks 2006 §3.4.1, "
      "§4.4), moved by the same movement model as run_stage's snow packages. A flake that "
      "reaches the union snow level set or leaves the domain is replaced by a new one on the "
      "source rectangle; no flake position is ever inside the snow.\n\n"
      "Example::\n\n"
      "    p = sc.FlakeParams(); p.temperature = -3; p.source_origin = (-5, -5, 6)\n"
      "    p.source_u = (10, 0, 0); p.source_v = (0, 10, 0)\n"
      "    flakes = sc.FlakeSystem(scene, p, count=10000, seed=1)   # or a snow.vdb path\n"
      "    for frame in range(300):\n"
      "        flakes.step_frame(wind, 1 / 30)\n"
      "        flakes.positions, flakes.orientations, flakes.scales, flakes.template_ids\n");
  cls.def(
         "__init__",
         [](FlakeSystem* self, nb::object source, const FlakeParams& p, size_t count,
            uint64_t seed) {
           if (nb::isinstance<Scene>(source)) {
             const Scene& scene = nb::cast<const Scene&>(source);
             nb::gil_scoped_release r;
             new (self) FlakeSystem(fromScene(scene, p, count, seed));
             return;
           }
           const std::string path =
               nb::cast<std::string>(nb::module_::import_("os").attr("fspath")(source));
           nb::gil_scoped_release r;
           new (self) FlakeSystem(FlakeSystem::fromFile(path, p, count, seed));
         },
         "source"_a, "params"_a, "count"_a, "seed"_a = 1,
         "source: a Scene (its snow level sets are copied) or the path of a Scene.save file "
         "(a stage's snow.vdb: every snow_<object> grid is used). Flakes start on the source "
         "rectangle, or spread below it with params.prefill.")
      .def(
          "step_frame",
          [](FlakeSystem& s, const Wind& wind, double dt) {
            nb::gil_scoped_release r;
            s.stepFrame(wind, dt);
          },
          "wind"_a, "dt_frame"_a,
          "Advance every flake by dt_frame seconds in wind (held for the frame; pass a new "
          "Wind each frame for a transient field). TBB-parallel, independent of thread count.")
      .def(
          "sample_phi",
          [](const FlakeSystem& s, const Points& pts) {
            auto v = s.samplePhi(points3(pts, "points"));
            const size_t n = v.size();
            return toNumpy(std::move(v), {n});
          },
          "points"_a, "Union snow level set the flakes collide with (trilinear) at points (N,3).");
  bindFlakeState(cls);
}

}  // namespace snow::py
