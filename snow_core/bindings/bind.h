#pragma once
// The parts of the snow_core module, bound in this order by module.cpp.
#include <nanobind/nanobind.h>

#include "snow_core/scene.h"

namespace snow::py {

namespace nb = nanobind;

void bindPhysics(nb::module_& m);  // physics.cpp: closed-form functions
void bindWind(nb::module_& m);     // wind.cpp: Wind
void bindStage(nb::module_& m);    // stage.cpp: StageParams, StageStats, simulate_package
nb::class_<Scene> bindScene(nb::module_& m);    // scene.cpp: Scene, its grids and measures
void bindSceneStage(nb::class_<Scene>& scene);  // stage.cpp: run_stage, last_trace, ...
void bindErosion(nb::class_<Scene>& scene);     // erosion.cpp: Scene.erode
void bindFlakes(nb::module_& m);                // flakes.cpp: FlakeParams, FlakeSystem

}  // namespace snow::py
