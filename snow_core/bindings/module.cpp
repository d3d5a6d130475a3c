#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>

#include "snow_core/version.h"

namespace nb = nanobind;

NB_MODULE(snow_core, m) {
  m.doc() = "Snow engine on OpenVDB: dual level sets, snow packages, stable deposition.";
  m.def("openvdb_version", &snow::openvdbVersion, "OpenVDB version snow_core was built with.");
}
