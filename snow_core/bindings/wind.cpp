// Python bindings of the wind seen by snow packages (snow_core/wind.h).
#include "snow_core/wind.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

#include "bind.h"
#include "numpy.h"

namespace snow::py {

using namespace nb::literals;

namespace {

Vec3d v3(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

/// The values of @a array, a C-contiguous array of @a T (@a type) with the shape (nx, ny, nz)
/// of the velocity grid; @a name names it in the error.
template <typename T>
std::vector<T> gridValues(nb::object array, const std::string& name, const char* type, int nx,
                          int ny, int nz) {
  nb::ndarray<const T, nb::ndim<3>, nb::c_contig, nb::device::cpu> a;
  if (!nb::try_cast(array, a))
    throw std::invalid_argument("Wind: " + name + " must be a " + type +
                                " array of shape (nx,ny,nz)");
  if (int(a.shape(0)) != nx || int(a.shape(1)) != ny || int(a.shape(2)) != nz)
    throw std::invalid_argument("Wind: " + name + " must have the shape (nx,ny,nz) of velocity");
  return std::vector<T>(a.data(), a.data() + size_t(nx) * ny * nz);
}

Wind makeWind(double speed, std::array<double, 3> direction, double roughness,
              double referenceHeight, nb::object velocity, std::array<double, 3> origin,
              double spacing, nb::object mask, nb::object k, double groundLevel) {
  Wind w(speed, v3(direction), roughness, referenceHeight, groundLevel);
  if (velocity.is_none()) {
    if (!mask.is_none() || !k.is_none())
      throw std::invalid_argument("Wind: fluid_mask and k need a velocity grid");
    return w;
  }
  nb::ndarray<const float, nb::ndim<4>, nb::c_contig, nb::device::cpu> vel;
  if (!nb::try_cast(velocity, vel))
    throw std::invalid_argument("Wind: velocity must be a float32 array of shape (nx,ny,nz,3)");
  if (vel.shape(3) != 3) throw std::invalid_argument("Wind: velocity must have shape (nx,ny,nz,3)");
  const int nx = int(vel.shape(0)), ny = int(vel.shape(1)), nz = int(vel.shape(2));
  std::vector<float> u(vel.data(), vel.data() + 3 * size_t(nx) * ny * nz);
  std::vector<uint8_t> m;
  std::vector<float> kk;
  if (!mask.is_none()) m = gridValues<uint8_t>(mask, "fluid_mask", "uint8", nx, ny, nz);
  if (!k.is_none()) kk = gridValues<float>(k, "k", "float32", nx, ny, nz);
  w.setGrid(std::move(u), std::move(m), std::move(kk), nx, ny, nz, v3(origin), spacing);
  return w;
}

}  // namespace

void bindWind(nb::module_& m) {
  nb::class_<Wind>(m, "Wind",
                   "Wind seen by snow packages: trilinear inside a sampled grid (node "
                   "(i,j,k) at origin + spacing*(i,j,k)), the global log-law profile "
                   "u(z) = speed ln((z - ground_level + z0)/z0) / ln((zref + z0)/z0) "
                   "outside it, zero inside solids (fluid_mask 0). speed=0 and no "
                   "velocity grid is no wind.")
      .def(
          "__init__",
          [](Wind* self, double speed, std::array<double, 3> direction, double roughness,
             double referenceHeight, nb::object velocity, std::array<double, 3> origin,
             double spacing, nb::object mask, nb::object k, double groundLevel) {
            new (self) Wind(makeWind(speed, direction, roughness, referenceHeight, velocity, origin,
                                     spacing, mask, k, groundLevel));
          },
          "speed"_a = 5.0, "direction"_a = std::array<double, 3>{1.0, 0.0, 0.0},
          "roughness"_a = 0.01, "reference_height"_a = 10.0, "velocity"_a = nb::none(),
          "origin"_a = std::array<double, 3>{0.0, 0.0, 0.0}, "spacing"_a = 0.25,
          "fluid_mask"_a = nb::none(), "k"_a = nb::none(), "ground_level"_a = 0.0,
          "velocity: float32 (nx,ny,nz,3); fluid_mask: uint8 (nx,ny,nz), 1 = fluid; "
          "k: float32 (nx,ny,nz) turbulent kinetic energy for turbulent dispersion.")
      .def(
          "sample",
          [](const Wind& w, const Points& pts) {
            const auto p = points3(pts, "points");
            std::vector<Vec3d> out(p.size());
            for (size_t i = 0; i < p.size(); ++i) out[i] = w.velocity(p[i]);
            return toNumpy(out);
          },
          "points"_a, "Wind velocity at points (N,3) -> (N,3).")
      .def_prop_ro("speed", &Wind::speed)
      .def_prop_ro("has_grid", &Wind::hasGrid)
      .def_prop_ro("calm", &Wind::calm);
}

}  // namespace snow::py
