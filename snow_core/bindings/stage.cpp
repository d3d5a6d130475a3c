// Python bindings of one stage of snowfall (snow_core/stage.h): its parameters, its stats as a
// class with read-only attributes named as in C++ (and in stats.json), Scene.run_stage and
// what a stage records.
#include "snow_core/stage.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "bind.h"
#include "numpy.h"
#include "snow_core/flight.h"

namespace snow::py {

using namespace nb::literals;

namespace {

Vec3d v3(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

/// Binds each StageStats member as a read-only attribute and keeps the list, from which
/// __repr__ and as_dict() are made: one name per stat.
class StatsBinder {
 public:
  using Getter = std::function<nb::object(const StageStats&)>;
  explicit StatsBinder(nb::class_<StageStats>& cls) : cls_(cls) {}

  template <typename T>
  void operator()(const char* name, T StageStats::*member, const char* doc) {
    cls_.def_ro(name, member, doc);
    fields().emplace_back(name, [member](const StageStats& s) { return nb::cast(s.*member); });
  }

  static nb::dict asDict(const StageStats& s) {
    nb::dict d;
    for (const auto& [name, get] : fields()) d[name] = get(s);
    return d;
  }
  static std::string repr(const StageStats& s) {
    std::string out = "StageStats(";
    for (const auto& [name, get] : fields()) {
      if (out.back() != '(') out += ", ";
      out += std::string(name) + "=" + nb::repr(get(s)).c_str();
    }
    return out + ")";
  }

 private:
  static std::vector<std::pair<const char*, Getter>>& fields() {
    static std::vector<std::pair<const char*, Getter>> f;
    return f;
  }
  nb::class_<StageStats>& cls_;
};

void bindStats(nb::module_& m) {
  nb::class_<StageStats> cls(
      m, "StageStats",
      "Volumes [m^3] and counters of one stage (Scene.run_stage), read-only. emitted + eroded = "
      "deposited + left + discarded + inFlight + sliding to rounding. The names are those of "
      "stats.json.");
  using S = StageStats;
  StatsBinder stat(cls);
  stat("emitted", &S::emitted, "snow volume the source emitted [m^3]");
  stat("eroded", &S::eroded, "volume of the entrained packages (StageParams.entrain_volumes)");
  stat("deposited", &S::deposited, "volume the snow level sets gained, net of avalanched");
  stat("left", &S::left, "volume of the packages that left the domain");
  stat("discarded", &S::discarded,
       "volume discarded at the step limits (max_flight_steps, max_slide_steps) or as crumbs "
       "below 1e-3 of a minimum slide package");
  stat("inFlight", &S::inFlight, "volume in flight at the end (0: a stage ends when all settled)");
  stat("sliding", &S::sliding, "volume of slide packages at the end (0 likewise)");
  stat("levelSet", &S::levelSet, "measured change of the snow-only volume (snow_volume)");
  stat("packages", &S::packages, "packages emitted (source and entrained)");
  stat("slidePackages", &S::slidePackages, "slide packages the rests went out as");
  stat("collisions", &S::collisions, "valid collisions (deposits)");
  stat("updates", &S::updates, "level-set updates");
  stat("unstable", &S::unstable,
       "collisions that cannot hold the package (unstable, no grid point in reach, too small a "
       "deposit): it goes on as slide packages");
  stat("cancelled", &S::cancelled,
       "collisions cancelled by the eps shift (eq. 3.24 above f_c(0)): slide packages too");
  stat("released", &S::released, "slide packages released into flight off the surface");
  stat("discardedPackages", &S::discardedPackages, "packages discarded");
  stat("discardedSteps", &S::discardedSteps, "discards at the flight or slide step limits");
  stat("packed", &S::packed,
       "part of deposited: rests still unplaced after max_generations re-emissions and packages "
       "held in place or shut in closed snow, settled where they stopped");
  stat("packedPackages", &S::packedPackages, "packages packed");
  stat("hops", &S::hops, "landings in a scour zone that saltated on instead of settling");
  stat("scourLandings", &S::scourLandings, "landings tested against the scour zones");
  stat("saltationStops", &S::saltationStops,
       "saltating packages held in place 400 steps, which then settle like any package");
  stat("avalanched", &S::avalanched,
       "snow the angle-of-repose relaxation took off and re-emitted as slide packages");
  stat("avalanches", &S::avalanches, "removals of the relaxation");
  stat(
      "maxSlopeDeg", &S::maxSlopeDeg,
      "99th area-weighted percentile of the free snow surface's slope [deg] (Scene.max_slope_deg)");
  stat("thetaAORDeg", &S::thetaAORDeg, "angle of repose at the stage's temperature [deg]");
  stat("subSteps", &S::subSteps, "flux deposition: level-set growths of the stage");
  stat("growthPasses", &S::growthPasses, "flux deposition: their re-distanced passes");
  stat("errorCells", &S::errorCells,
       "flux deposition: snow-covered cells of side error_cell the relative error is taken over");
  stat("relativeError", &S::relativeError,
       "flux deposition: median over those cells of the deposit's relative standard error");
  stat("packagesNeeded", &S::packagesNeeded,
       "flux deposition: packages target_error needed where max_packages capped it (else 0)");
  stat("stray", &S::stray,
       "flux deposition: volume with no surface of its object in the kernel's reach, packed "
       "instead (part of packed)");
  stat("deferred", &S::deferred,
       "flux deposition: volume over a share's growth's thickness cap (the band's half "
       "width) where settles crowd, summed over the growths it waited for before it was grown");
  stat("piled", &S::piled,
       "flux deposition: what crowded past the cap in the rounds after the shares, piled as "
       "f_c shapes where it settled (part of packed)");
  stat("voxels", &S::voxels, "active voxels of all snow grids");
  stat("seconds", &S::seconds, "wall time of the stage [s]");
  stat("updateSeconds", &S::updateSeconds, "of which in level-set updates [s]");
  cls.def("__repr__", &StatsBinder::repr);
  cls.def("as_dict", &StatsBinder::asDict, "The stats as a dict {name: value}, for JSON.");
}

nb::dict traceToDict(const Trace& t) {
  nb::dict d;
  d["deposits"] = toNumpy(t.deposits);
  d["deposit_volumes"] = toNumpy(t.depositVolumes);
  d["slide_paths"] = toNumpy(t.slidePaths);
  d["slide_path_ids"] = toNumpy(t.slidePathIds);
  d["left"] = toNumpy(t.left);
  d["discards"] = toNumpy(t.discards);
  d["discard_volumes"] = toNumpy(t.discardVolumes);
  d["packs"] = toNumpy(t.packs);
  d["pack_volumes"] = toNumpy(t.packVolumes);
  d["avalanches"] = toNumpy(t.avalanches);
  d["avalanche_volumes"] = toNumpy(t.avalancheVolumes);
  return d;
}

nb::dict updateLogToDict(const std::vector<UpdateRecord>& log) {
  auto column = [&log](auto get) {
    std::vector<double> c(log.size());
    for (size_t i = 0; i < log.size(); ++i) c[i] = double(get(log[i]));
    return toNumpy(std::move(c), {log.size()});
  };
  nb::dict d;
  d["collisions"] = column([](const UpdateRecord& r) { return r.collisions; });
  d["written_voxels"] = column([](const UpdateRecord& r) { return r.writtenVoxels; });
  d["renormalized_voxels"] = column([](const UpdateRecord& r) { return r.renormalizedVoxels; });
  d["packages_so_far"] = column([](const UpdateRecord& r) { return r.packagesSoFar; });
  d["write_seconds"] = column([](const UpdateRecord& r) { return r.writeSeconds; });
  d["renorm_seconds"] = column([](const UpdateRecord& r) { return r.renormSeconds; });
  d["gained"] = column([](const UpdateRecord& r) { return r.gained; });
  return d;
}

/// Scene.run_stage: the stage runs without the GIL; the progress callback takes it back, and
/// a pending signal (Ctrl-C) or an exception in the callback stops the stage.
StageStats runStageInPython(Scene& s, const Wind& w, const StageParams& p, nb::object progress,
                            bool trace) {
  ProgressFn fn = [&](const Progress& pr) -> bool {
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
  StageStats st;
  bool interrupted = false;
  {
    nb::gil_scoped_release r;
    try {
      st = runStage(s, w, p, fn, trace);
    } catch (const Interrupted&) {
      interrupted = true;
    }
  }
  if (interrupted) {
    if (PyErr_Occurred()) throw nb::python_error();
    throw std::runtime_error("run_stage interrupted");
  }
  return st;
}

}  // namespace

void bindStage(nb::module_& m) {
  nb::class_<StageParams>(m, "StageParams",
                          "Parameters of one stage; every attribute has a default.")
      .def(nb::init<>())
      .def_rw("temperature", &StageParams::temperature, "[C], <= 0")
      .def_rw("gravity", &StageParams::gravity, "[m/s^2]")
      .def_rw("air_density", &StageParams::airDensity, "[kg/m^3]")
      .def_rw("seed", &StageParams::seed)
      .def_rw("stage", &StageParams::stage)
      .def_rw("volume", &StageParams::volume, "snow volume to emit this stage [m^3]")
      .def_rw("source_origin", &StageParams::sourceOrigin,
              "spawn rectangle: origin + a*source_u + b*source_v, a, b uniform in [0, 1)")
      .def_rw("source_u", &StageParams::sourceU)
      .def_rw("source_v", &StageParams::sourceV)
      .def_rw("package_radius", &StageParams::packageRadius, "[m]")
      .def_rw("min_slide_radius", &StageParams::minSlideRadius, "[m]")
      .def_rw("slide_split", &StageParams::slideSplit)
      .def_rw("update_every", &StageParams::updateEvery, "valid collisions per level-set update")
      .def_rw("slide_acceleration", &StageParams::slideAcceleration, "alpha of eq. 3.13")
      .def_rw("turbulent_dispersion", &StageParams::turbulentDispersion)
      .def_rw("domain_min", &StageParams::domainMin,
              "packages outside [domain_min, domain_max] have left; None = scene + source box")
      .def_rw("domain_max", &StageParams::domainMax)
      .def_rw("threads", &StageParams::threads, "0 = all cores")
      .def_rw("lift_radius_max", &StageParams::liftRadiusMax,
              "lift circle radius R drawn in [0, this] (eq. 3.6); 0 disables lift")
      .def_rw("slide_deposit_fraction", &StageParams::slideDepositFraction,
              "a slide package rests where this share of its volume can deposit")
      .def_rw("max_generations", &StageParams::maxGenerations)
      .def_rw("avalanche_depth", &StageParams::avalancheDepth,
              "angle-of-repose relaxation: repose cone depth in package radii (0 = off)")
      .def_rw("max_flight_steps", &StageParams::maxFlightSteps)
      .def_rw("max_slide_steps", &StageParams::maxSlideSteps)
      .def_rw("entrain_positions", &StageParams::entrainPositions,
              "extra packages (Scene.erode re-entrainment), emitted after the source ones")
      .def_rw("entrain_volumes", &StageParams::entrainVolumes, "their volumes [m^3]")
      .def_rw("scour_points", &StageParams::scourPoints,
              "CFD wall face centres [m]; a package landing nearest a face settles with the "
              "share scour_law gives for its u*, else saltates on (StageStats.hops)")
      .def_rw("scour_sizes", &StageParams::scourSizes, "face sizes sqrt(area) [m]")
      .def_rw("scour_u_star", &StageParams::scourUStar, "face friction velocity u* [m/s]")
      .def_rw("scour_threshold", &StageParams::scourThreshold,
              "threshold friction velocity u*t [m/s]")
      .def_rw("scour_law", &StageParams::scourLaw,
              "'threshold': nothing settles where u* > u*t; 'tominaga': a landing settles "
              "with probability 1 - u*^2/u*t^2 (Tominaga et al. 2011)")
      .def_rw("deposition", &StageParams::deposition,
              "'package': every valid collision writes its f_c shape (thesis); 'flux': what "
              "settles in a sub-step grows the level set as one smoothed layer")
      .def_rw("sub_steps", &StageParams::subSteps, "flux: level-set growths a stage, at least")
      .def_rw("batches", &StageParams::batches,
              "flux: independent package batches of the error estimate")
      .def_rw("kernel_radius", &StageParams::kernelRadius,
              "flux: support radius of the spreading kernel [voxels], in (0, 3]")
      .def_rw("package_count", &StageParams::packageCount,
              "flux: packages a stage; 0 = volume / package volume")
      .def_rw("target_error", &StageParams::targetError,
              "flux: relative standard error at error_cell to reach (0 = package_count as is)")
      .def_rw("max_packages", &StageParams::maxPackages, "flux: cap for target_error")
      .def_rw("error_cell", &StageParams::errorCell, "[m] cell of the error estimate")
      .def("validate", &StageParams::validate, "voxel_size"_a = 0.0,
           "Raise ValueError if a parameter is out of range for this voxel size.");

  bindStats(m);

  m.def(
      "simulate_package",
      [](const Wind& w, const StageParams& p, std::array<double, 3> pos, double duration,
         double voxelSize, double halfWidth, std::optional<double> uMax,
         std::optional<std::array<double, 3>> vel) {
        std::optional<Vec3d> v0;
        if (vel) v0 = v3(*vel);
        Trajectory tr;
        {
          nb::gil_scoped_release r;
          tr = simulatePackage(w, p, v3(pos), duration, voxelSize, halfWidth, uMax, v0);
        }
        nb::dict d;
        const size_t n = tr.t.size();
        d["t"] = toNumpy(std::move(tr.t), {n});
        d["x"] = toNumpy(tr.x);
        d["v"] = toNumpy(tr.v);
        d["u_max"] = tr.uMax;
        d["terminal_speed"] = tr.terminalSpeed;
        return d;
      },
      "wind"_a, "params"_a, "position"_a, "duration"_a, "voxel_size"_a = 0.02, "half_width"_a = 3.0,
      "u_max"_a = nb::none(), "velocity"_a = nb::none(),
      "Integrate one snow package (package 0 of params.seed/stage) for duration seconds with "
      "the run_stage motion model and time step, without collisions. Returns t (N,), x (N,3), "
      "v (N,3), u_max and terminal_speed = u_max sqrt(1 - rho_air/rho_snow).");
}

void bindSceneStage(nb::class_<Scene>& scene) {
  scene
      .def("run_stage", &runStageInPython, "wind"_a, "params"_a, "progress"_a = nb::none(),
           "trace"_a = false,
           "Run one stage until every package settled; returns its StageStats (volumes [m^3], "
           "emitted + eroded = deposited + left + discarded + inFlight + sliding, and counters). "
           "progress(dict) is called about every 0.5 s; Ctrl-C interrupts (the scene then holds "
           "the snow deposited so far).")
      .def(
          "last_trace", [](const Scene& s) { return traceToDict(s.lastTrace()); },
          "Trace of the last run_stage(trace=True): deposits (N,3), deposit_volumes (N,), "
          "slide_paths (M,3) with slide_path_ids (M,), left (K,3), discards (J,3) with "
          "discard_volumes (J,), packs (P,3) with pack_volumes (P,), avalanches (Q,3) with "
          "avalanche_volumes (Q,).")
      .def(
          "last_update_log", [](const Scene& s) { return updateLogToDict(s.lastUpdateLog()); },
          "Per level-set update of the last run_stage: collisions, voxels written and "
          "renormalised, packages emitted so far, seconds, volume gained.")
      .def(
          "last_settles",
          [](const Scene& s) {
            const Settles& t = s.lastSettles();
            nb::dict d;
            d["points"] = toNumpy(t.at);
            d["volumes"] = toNumpy(t.volume);
            d["batches"] = toNumpy(t.batch);
            d["batch_count"] = t.batches;
            return d;
          },
          "Where snow settled in the last flux-deposition stage: points (N,3), volumes (N,) "
          "[m^3] (negative where the repose relaxation took snow off), batches (N,) (-1: "
          "common to all batches) and batch_count.");
}

}  // namespace snow::py
