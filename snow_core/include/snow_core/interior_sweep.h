#pragma once
/// @file interior_sweep.h
/// @brief Deepening of a level set's interior voxels to the first-order distance from their
/// neighbours (a local fast sweep of the Godunov eikonal update).
/// @details Writing snow by a union (min with a deposit's distance) keeps the interface right,
/// but inside it under-estimates the depth where the old surface got buried: a voxel that was
/// at the interface keeps a value near zero (a ghost interface), which reads as interface to
/// the gradient and the repose cone. The sweep recomputes the interior voxels from their
/// neighbours, the interface voxels held fixed.
/// Requires: a narrow-band level set of half width @a w [m] (interior values at least -w).

#include <openvdb/openvdb.h>

#include <vector>

namespace snow {

/// What sweepInterior() found.
struct InteriorSweep {
  /// A voxel the sweep deepened: its value before and after.
  struct Deepened {
    openvdb::Coord ijk;
    float before, after;
  };
  std::vector<Deepened> deepened;
  size_t swept = 0;  ///< the interior voxels swept, deepened or not
};

/// Sweep the interior voxels among @a voxels (sorted and made unique in place) of @a grid,
/// voxel size @a dx: those inside (-w < phi < 0) whose six neighbours are all inside. Their
/// new value is the first-order distance from their neighbours, never shallower than before
/// (snow is only added, so the depth only grows; the first-order update also under-estimates
/// the depth near curved solids). Returns the voxels whose value changes; writes nothing.
InteriorSweep sweepInterior(const openvdb::FloatGrid& grid, std::vector<openvdb::Coord>& voxels,
                            double dx, double w);

}  // namespace snow
