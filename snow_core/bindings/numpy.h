#pragma once
// The one numpy converter of the bindings: C++ vectors go out as numpy arrays that own their
// data, (N, 3) point arrays come in checked, with errors naming the argument.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <initializer_list>
#include <string>
#include <vector>

#include "snow_core/field.h"

namespace snow::py {

namespace nb = nanobind;

/// A C-contiguous float64 array of two dimensions, as points (N, 3) come in.
using Points = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

/// @a v as a numpy array of @a shape that owns the data (no copy).
template <typename T>
nb::ndarray<nb::numpy, T> toNumpy(std::vector<T>&& v, std::initializer_list<size_t> shape) {
  auto* heap = new std::vector<T>(std::move(v));
  nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  return nb::ndarray<nb::numpy, T>(heap->data(), shape.size(), shape.begin(), owner);
}

/// A one-dimensional copy of @a v.
template <typename T>
nb::ndarray<nb::numpy, T> toNumpy(const std::vector<T>& v) {
  return toNumpy(std::vector<T>(v), {v.size()});
}

/// Points as a float64 array (N, 3).
nb::ndarray<nb::numpy, double> toNumpy(const std::vector<Vec3d>& v);

/// Points from a float64 array (N, 3).
/// @throw std::invalid_argument naming @a what for another shape or non-finite values.
std::vector<Vec3d> points3(const Points& a, const std::string& what);

}  // namespace snow::py
