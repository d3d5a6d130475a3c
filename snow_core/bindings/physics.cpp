// Python bindings of the closed-form snow physics (snow_core/physics.h).
#include "snow_core/physics.h"

#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>

#include <stdexcept>

#include "bind.h"
#include "snow_core/version.h"

namespace snow::py {

using namespace nb::literals;

void bindPhysics(nb::module_& m) {
  m.def("openvdb_version", &openvdbVersion, "OpenVDB version snow_core was built with.");
  m.def("theta_aor_deg", &thetaAorDeg, "temperature_c"_a,
        "Angle of repose [deg] (eq. 3.19, |T| in the second branch): the elevation angle of "
        "the surface normal below which snow does not rest.");
  m.def("flake_radius", &flakeRadius, "temperature_c"_a, "Mean snowflake radius [m] (eq. 3.1).");
  m.def("flake_density", &flakeDensity, "temperature_c"_a,
        "Snowflake density [kg/m^3] (eq. 3.2 with the eq. 3.1 radius; dry below -1 C).");
  m.def(
      "collision_function",
      [](double x, double h1, double x1, double c) {
        if (!(x1 > 0.0) || !(h1 >= 0.0) || !(c >= 0.0 && c <= 1.0))
          throw std::invalid_argument("collision_function: need x1 > 0, h1 >= 0, 0 <= c <= 1");
        return collisionFunction(x, h1, x1, c);
      },
      "x"_a, "h1"_a, "x1"_a, "c_smooth"_a,
      "f_c(x) of eq. 3.20: the C1 quadratic P(x) = h1(1 - C/2) - h1 x^2/(2 C x1^2) on "
      "[0, C x1] (eq. 3.21 is garbled in the thesis; this one meets the line at x0 = C x1) and "
      "the line h1(1 - x/x1) up to x1.");
  m.def(
      "collision_volume",
      [](double h1, double x1, double c) {
        if (!(x1 > 0.0) || !(h1 >= 0.0) || !(c >= 0.0 && c <= 1.0))
          throw std::invalid_argument("collision_volume: need x1 > 0, h1 >= 0, 0 <= c <= 1");
        return collisionVolume(h1, x1, c);
      },
      "h1"_a, "x1"_a, "c_smooth"_a,
      "Volume of the f_c solid of revolution: pi h1 x1^2 (1/3 - C^3/12) (eq. 3.23 corrected).");
}

}  // namespace snow::py
