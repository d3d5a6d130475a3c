// Checks of a stage's parameters. See stage_params.h.
#include "snow_core/stage_params.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "snow_core/field.h"
#include "snow_core/physics.h"

namespace snow {

namespace {
bool finite3(const std::array<double, 3>& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}
Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }
[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument(what); }
}  // namespace

void StageParams::validate(double voxelSize) const {
  if (!std::isfinite(temperature) || temperature > 0.0 || temperature < -80.0)
    bad("temperature must be in [-80, 0] C (the model has no melting), got " +
        std::to_string(temperature));
  if (!finite3(gravity) || vec(gravity).length() == 0.0)
    bad("gravity must be a finite non-zero vector");
  if (!std::isfinite(airDensity) || airDensity < 0.0 || airDensity >= flakeDensity(temperature))
    bad("air_density must be in [0, " + std::to_string(flakeDensity(temperature)) +
        ") kg/m^3 (below the flake density at this temperature)");
  if (!std::isfinite(volume) || volume < 0.0) bad("volume must be finite and >= 0");
  if (!finite3(sourceOrigin) || !finite3(sourceU) || !finite3(sourceV))
    bad("source_origin, source_u and source_v must be finite 3-vectors");
  if (volume > 0.0 && vec(sourceU).cross(vec(sourceV)).length() == 0.0)
    bad("source_u and source_v must span a rectangle (non-parallel, non-zero)");
  const double minR = 0.5 * std::sqrt(3.0) * voxelSize;
  if (!std::isfinite(packageRadius) || packageRadius < minR)
    bad("package_radius must be >= " + std::to_string(minR) +
        " m (half a voxel diagonal, so a grid point lies within it)");
  if (!std::isfinite(minSlideRadius) || minSlideRadius < minR)
    bad("min_slide_radius must be >= " + std::to_string(minR) + " m (half a voxel diagonal)");
  if (slideSplit < 1 || slideSplit > 64) bad("slide_split must be in [1, 64]");
  if (updateEvery < 1) bad("update_every must be >= 1");
  if (!std::isfinite(slideAcceleration) || slideAcceleration <= 0.0 || slideAcceleration > 1.0)
    bad("slide_acceleration must be in (0, 1]");
  if (domainMin.has_value() != domainMax.has_value())
    bad("domain_min and domain_max must be given together");
  if (domainMin) {
    if (!finite3(*domainMin) || !finite3(*domainMax)) bad("domain bounds must be finite");
    for (int a = 0; a < 3; ++a)
      if (!((*domainMin)[a] < (*domainMax)[a]))
        bad("domain_min must be < domain_max on every axis");
  }
  if (threads < 0) bad("threads must be >= 0 (0 = all cores)");
  if (!std::isfinite(liftRadiusMax) || liftRadiusMax < 0.0) bad("lift_radius_max must be >= 0");
  if (!(slideDepositFraction >= 0.0 && slideDepositFraction <= 1.0))
    bad("slide_deposit_fraction must be in [0, 1]");
  if (maxGenerations < 1) bad("max_generations must be >= 1");
  if (!(avalancheDepth >= 0.0 && avalancheDepth <= 10.0))
    bad("avalanche_depth must be in [0, 10] package radii");
  if (maxFlightSteps < 1 || maxSlideSteps < 1) bad("max_flight_steps/max_slide_steps must be >= 1");
  if (deposition != "package" && deposition != "flux")
    bad("deposition must be 'package' or 'flux', got '" + deposition + "'");
  if (subSteps < 1 || subSteps > 64) bad("sub_steps must be in [1, 64]");
  if (batches < 2 || batches > 64) bad("batches must be in [2, 64]");
  if (!(kernelRadius > 0.0 && kernelRadius <= 3.0)) bad("kernel_radius must be in (0, 3] voxels");
  if (!(targetError >= 0.0 && targetError < 1.0)) bad("target_error must be in [0, 1)");
  if (maxPackages < 1 || maxPackages > 50000000) bad("max_packages must be in [1, 5e7]");
  if (packageCount > 50000000) bad("package_count must be <= 5e7");
  if (!(errorCell > 0.0) || !std::isfinite(errorCell)) bad("error_cell must be > 0 m");
}

}  // namespace snow
