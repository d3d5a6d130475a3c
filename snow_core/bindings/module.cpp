// Python bindings of snow_core (nanobind). Arrays cross as numpy (numpy.h); bad input raises
// ValueError, unreadable or unwritable files OSError.
#include <nanobind/nanobind.h>

#include "bind.h"
#include "snow_core/scene.h"

NB_MODULE(snow_core, m) {
  namespace py = snow::py;
  m.doc() =
      "Snow engine on OpenVDB (Hinks 2006 ch. 3, with its equations' typos corrected and the "
      "volume conserved): dual level sets, snow and slide packages, stable deposition, local "
      "level-set growth.\n\n"
      "Example::\n\n"
      "    import snow_core as sc\n"
      "    scene = sc.Scene(voxel_size=0.02, half_width=3)\n"
      "    scene.add_object('ground', points, triangles, 0.8)\n"
      "    p = sc.StageParams(); p.volume = 0.5; p.source_origin = (0, 0, 3)\n"
      "    stats = scene.run_stage(sc.Wind(speed=0.0), p)\n"
      "    stats.deposited, stats.inFlight\n";

  nanobind::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const snow::FileError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    }
  });

  py::bindPhysics(m);
  py::bindWind(m);
  py::bindStage(m);
  nanobind::class_<snow::Scene> scene = py::bindScene(m);
  py::bindSceneStage(scene);
  py::bindErosion(scene);
  py::bindFlakes(m);
}
