#pragma once
/// @file settles.h
/// @brief Where a flux-deposition stage settled its snow, batch by batch, and the Monte-Carlo
/// error of the deposit that follows from the batches' spread.
/// @details The flux deposition (flux_deposition.h) traces a stage's packages in K
/// interleaved batches: separate random streams and separately shifted spawn sequences, so
/// each batch is an independent sample of the same deposit carrying 1/K of the packages. In a
/// cell, batch k settles B_k, and the stage T = sum_k B_k + C, where C belongs to no batch
/// (snow the angle-of-repose relaxation moved). The standard error of T is sqrt(K) times the
/// batches' sample standard deviation.

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace snow {

using Vec3d = openvdb::math::Vec3d;

/// What settled where in the last stage (flux deposition).
struct Settles {
  std::vector<Vec3d> at;       ///< settling point
  std::vector<double> volume;  ///< volume [m^3]; negative where the repose relaxation took it
  std::vector<int32_t> batch;  ///< the package batch, -1 for snow common to all batches
  int batches = 0;             ///< K

  void add(const Vec3d& p, double v, int32_t b) {
    at.push_back(p);
    volume.push_back(v);
    batch.push_back(b);
  }
};

/// Median over the horizontal cells of side @a cell [m] that hold more than @a covered [m^3]
/// of the deposit's relative standard error; @a cells is set to the number of those cells.
/// 0 when no cell is covered.
double relativeError(const Settles& s, double cell, double covered, uint64_t& cells);

}  // namespace snow
