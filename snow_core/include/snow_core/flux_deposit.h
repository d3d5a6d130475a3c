#pragma once
/// @file flux_deposit.h
/// @brief Deposition by accumulated flux: the snow volume that packages settle during a
/// sub-step is gathered per surface voxel, spread over the surface by a compact tangential
/// kernel, and the snow level sets grow by the resulting layer thickness in a few passes.
/// @details The level sets are written once per sub-step however many packages settle, so the
/// deposit's noise is set by the number of packages, not by the cost of level-set updates.
///
/// Spreading: a source voxel c holding volume V_c, with the mean interface normal n_c of what
/// settled there, gives every voxel t of its object's band whose own normal agrees with n_c
/// (n_t . n_c > 1/2) and can hold snow (FluxSettings::minUp: the angle of repose) the thickness
///
///     h_t = V_c W(d_t) / sum_s a_s W(d_s),   W(d) = (1 - (d/R)^2)^2 for d < R,
///
/// where d is the distance from c across n_c (along the surface), R the kernel radius and
/// a_s = delta(phi_s) |grad phi_s| dx^3 the interface area voxel s carries (a cosine delta
/// 1.5 voxels wide, on the union of all snow grids). Hence sum_s a_s h_s = V_c: the layer
/// holds the volume by construction. Band voxels off the interface get the thickness of the
/// interface point below them, so phi - h is the offset surface.
///
/// Crowding: a voxel whose summed h would pass FluxSettings::thicknessCap H has every source
/// c reaching it scaled by s_c = min(1, H / max_t h_t) over c's footprint, which bounds every
/// voxel by H; the rest (1 - s_c) V_c goes back to the caller, which grows it in a later
/// sub-step from the raised surface (flux_deposition.h).
///
/// Growth: phi <- phi - h in passes, each writing at most FluxSettings::maxPass of what a voxel
/// still has to grow (so the thin parts of a layer are done in the first pass and later passes
/// touch only the thicker ones), every pass followed by a masked re-distancing
/// (LevelSetTracker::normalize over the written voxels and their neighbours) and the bound
/// phi_snow <= phi_solid (snow is snow union solid). A layer thinner than a tenth of a voxel
/// everywhere (the volume corrections) is written without re-distancing: phi - h is then a
/// distance to within |grad h|^2 / 2. The gain is measured on the union
/// with the same one-voxel Heaviside as the per-package deposits (LocalLevelSetUpdater).

#include <openvdb/openvdb.h>

#include <vector>

#include "snow_core/field.h"

namespace snow {

/// Settled volume of one sub-step, per object and surface voxel.
class FluxAccumulator {
 public:
  FluxAccumulator(size_t objects, double voxelSize);

  /// Book @a volume [m^3] settled at @a at (on the interface of object @a object) where the
  /// interface has unit normal @a normal.
  void add(size_t object, const Vec3d& at, const Vec3d& normal, double volume);
  double total() const { return total_; }
  bool empty() const { return total_ <= 0.0; }
  void clear();

  /// One source voxel: the volume settled nearest to it, its centroid and mean normal.
  struct Source {
    Coord ijk;
    Vec3d at{0.0}, normal{0.0};
    double volume = 0;
  };
  /// The sources of @a object in a fixed (coordinate) order.
  std::vector<Source> sources(size_t object) const;
  size_t objects() const { return cells_.size(); }
  double voxelSize() const { return dx_; }

 private:
  // Raw settles (at and normal weighted by volume), merged per voxel on read.
  std::vector<std::vector<Source>> cells_;
  double dx_, total_ = 0.0;
};

struct FluxSettings {
  double kernelRadius = 0.0;  ///< R [m]: support radius of the tangential biweight kernel
  double maxPass = 0.0;       ///< the thickest layer [m] one pass adds before re-distancing
  /// The most [m] one sub-step's layer lays on a voxel (0: no bound). Where settles crowd
  /// (the foot of a wall, the crease below a sphere), the sources reaching an over-thick voxel
  /// are scaled back and the rest of their volume is left for a later growth, so a drift
  /// builds up layer by layer rather than as a column the repose relaxation then has to cut
  /// down again, and no layer reaches past the band the growth can write.
  double thicknessCap = 0.0;
  /// The repose rule: a voxel holds snow only where its normal n has n . up >= minUp
  /// (sin theta_AOR: no steeper than the angle of repose); snow is spread over those only.
  Vec3d up{0.0, 0.0, 1.0};
  double minUp = -1.0;
  /// A source needs this share of its kernel's flat-ground interface area (pi R^2 / 3)
  /// among the voxels it may spread over, else it is a stray.
  double minArea = 0.1;
};

/// Volume a layer did not lay down from one source (a stray, or over
/// FluxSettings::thicknessCap): its object, where it goes from (world units), its mean normal.
struct FluxRest {
  size_t object = 0;
  Vec3d at{0.0}, normal{0.0};
  double volume = 0;
};

/// The layer of one sub-step (spreadFlux): a thickness per voxel of each object.
struct FluxLayer {
  std::vector<openvdb::DoubleGrid::Ptr> thickness;  ///< per object [m]; null: nothing on it
  double spread = 0;        ///< volume the kernel laid on the surface (sum a h) [m^3]
  double maxThickness = 0;  ///< the thickest voxel [m]
  /// Sources that found too little interface of their object in reach (volume not laid
  /// down), where they settled: the caller packs them.
  std::vector<FluxRest> strays;
  /// The volume over FluxSettings::thicknessCap, per source, where it settled raised by this
  /// layer's thickness there: for the caller to grow later or pile.
  std::vector<FluxRest> over;
  /// The voxels growth changes (those with a thickness and their neighbours), unique, in
  /// the tree's order.
  std::vector<Coord> region;
};

/// @brief Spread the settled volume of @a acc over the surface of @a snow (one snow grid per
/// object) with the kernel and repose rule of @a s. Reads the grids only. A source whose
/// kernel finds less than FluxSettings::minArea of its kernel's flat-ground interface area
/// among the voxels that may take it is a stray: normalising by a sliver of area would lay
/// an unbounded thickness there. No voxel gets more than FluxSettings::thicknessCap: the
/// sources reaching one that would are scaled back, the rest goes to FluxLayer::over.
/// Runs in the caller's TBB arena; the result does not depend
/// on the thread count.
FluxLayer spreadFlux(const std::vector<FloatGrid*>& snow, const FluxAccumulator& acc,
                     const FluxSettings& s);

/// The union snow volume [m^3] over @a layer's region, with the one-voxel Heaviside of the
/// per-package deposits (LocalLevelSetUpdater). Runs in the caller's TBB arena; the sum does
/// not depend on the thread count.
double regionVolume(const std::vector<FloatGrid*>& snow, const FluxLayer& layer);

/// What growLayer did.
struct FluxGrowth {
  double volume = 0;  ///< regionVolume after the growth [m^3]
  double gain = 0;    ///< its gain over the volume before [m^3]
  int passes = 0;     ///< ceil(scale * maxThickness / maxPass)
};

/// @brief Grow @a snow (modified in place) by @a scale times @a layer: phi <- phi - scale h in
/// passes of at most @a maxPass [m] a voxel, every pass re-distanced over what it wrote (unless
/// the whole layer is thinner than a tenth of a voxel) and bounded by the solids @a solids (one
/// per snow grid). A negative @a scale takes snow back on the same pattern (the caller's volume
/// corrections). The pattern is the one spreadFlux made before any growth: re-spreading after
/// the surface moved would normalise by the area the sources' kernels still see of it.
/// @a before is the layer's regionVolume before this growth (a previous growth's
/// FluxGrowth::volume, as nothing else writes the grids between corrections).
FluxGrowth growLayer(const std::vector<FloatGrid*>& snow,
                     const std::vector<const FloatGrid*>& solids, const FluxLayer& layer,
                     double maxPass, double before, double scale = 1.0);

}  // namespace snow
