#pragma once
/// @file level_set_update.h
/// @brief Local growth of the snow level sets by buffered deposits (Hinks 2006 §3.5.3 done
/// locally, as the thesis' §5 proposes: its global propagation costs band points times
/// collisions): each deposit writes min(phi, psi) only in its own voxels, with psi the exact
/// signed distance of its f_c solid, and only the changed voxels are renormalised.
/// @details Cost follows the snow added, never the size of the scene:
///  - the §3.5.3 propagation converges to the union of the surface with the f_c shapes;
///    writing that union directly is equivalent. Outside the union, min of exact distances is
///    the exact distance, so the collision side of the band needs no renormalisation;
///  - inside, min under-estimates |phi| near new creases and keeps stale small values where
///    the old surface got buried: the interior voxels of each deposit's box that do not
///    touch the interface are recomputed with a few Gauss-Seidel sweeps of the first-order
///    Godunov eikonal update, seeded by their neighbours (a local fast sweep);
///  - the gain of each deposit is measured on the grid (a linear-ramp Heaviside of one voxel,
///    exact for a plane) on the union over all objects, so overlaps never count twice.
/// Requires: all grids share one uniform transform with the band half width given.

#include <openvdb/openvdb.h>

#include <vector>

#include "snow_core/deposit.h"

namespace snow {

class LocalLevelSetUpdater {
 public:
  /// @a snow: the snow (snow union solid) grids of all objects, modified in place.
  LocalLevelSetUpdater(const std::vector<FloatGrid*>& snow, double voxelSize, double halfWidth);

  /// Write deposit @a d into grid d.object and return the measured gain of the union volume
  /// [m^3]. If the gain exceeds d.volume (grid discretisation), the deposit is undone and
  /// rewritten with a smaller height (secant), so the level set never gains more than the
  /// package carried; d.height holds the height finally written.
  double apply(Deposit& d);

  /// Pack d.volume into grid d.object with d's shape scaled (radius and height together) so
  /// the measured union gain, after the renormalisation of the shape's interior, is within
  /// [0.9, 1] of it. For rests squeezed into gaps narrower than the grid resolves, where no
  /// stable f_c shape at the package's size gains anything. Returns the gain [m^3]; d holds
  /// the shape finally written.
  double pack(Deposit& d);

  /// Renormalise the interior voxels changed since the last call; returns the change of the
  /// measured union volume (usually 0: the interface voxels are not touched).
  double renormalize();
  /// The voxels, of all objects, that the last renormalize() looked at: what the last update
  /// or pack wrote or buried.
  const std::vector<Coord>& lastRegion() const { return lastRegion_; }

  /// Take @a volume [m^3] off the union of the snow level sets: every grid's phi is raised by
  /// one amount over @a voxels, at most a voxel and never above its solid in @a solids (one per
  /// grid, the same order), so the surface there retreats evenly and stays a distance. How the
  /// grid gives back volume it gained beyond what came in (the interior renormalisation at
  /// buried creases), where it gained it. Returns the measured loss [m^3], which is @a volume
  /// unless a voxel's retreat of the region holds less.
  double shave(const std::vector<const FloatGrid*>& solids, std::vector<Coord> voxels,
               double volume);

  /// Snow taken off by relax(): @a volume [m^3] lost around @a at, @a normal the new surface's.
  struct Removal {
    Vec3d at{0.0}, normal{0.0};
    double volume = 0;
  };

  /// @brief Angle-of-repose relaxation (an avalanche step) around the voxels written since the
  /// last call: the snow may hold no slope steeper than @a alphaRad (90 deg - theta_AOR) from
  /// the horizontal, so every point must carry the repose cone beneath it, apex at the point,
  /// axis along @a down, flanks at alphaRad, @a height deep. The level set becomes its erosion by
  /// that cone, phi' = max(phi, max over the cone of phi), never below the solids @a solids (one
  /// per snow grid, the same order): slopes within the bound are left as they are; steeper faces
  /// lower than @a height are cut to the repose slope from their foot, taller ones shaved by a
  /// layer. Evaluated only above the over-steep interface voxels (steeper than alphaRad +
  /// @a triggerRad, up-facing or not) of the written region, in the up-pointing cone where the
  /// erosion can act. The voxels it cuts count as written for the next call, so calling it
  /// again until it removes nothing brings every face it touched to the repose slope.
  /// @details phi' stays 1-Lipschitz and never over-estimates the distance to the eroded
  /// surface outside nor the depth inside (the same bound the deposits' min keeps), so no
  /// renormalisation follows. Returns the lost volume (measured as the deposits' gain is),
  /// grouped in cells of @a cell [m], for the caller to re-emit as slide packages.
  std::vector<Removal> relax(const std::vector<const FloatGrid*>& solids, const Vec3d& down,
                             double alphaRad, double triggerRad, double height, double cell);
  /// The grids were written by someone else (flux growth): forget cached tree nodes, and let
  /// relax() look at @a voxels (unique) as if this updater had written them.
  void written(const std::vector<Coord>& voxels);
  /// Remember the voxels written for relax() (off by default).
  void trackForRelax(bool on) { trackRecent_ = on; }

  /// Voxels written since construction / renormalised in the last renormalize() call.
  size_t writtenVoxels() const { return written_; }
  size_t renormalizedVoxels() const { return renormalized_; }

 private:
  struct Rec {
    Coord ijk;
    float old;
    bool on;
  };
  /// A voxel of relax() and the eroded value it gets.
  struct Change {
    Coord ijk;
    float value;
  };
  double write(const Deposit& d, std::vector<Rec>& recs, std::vector<Coord>& touched);
  /// write() followed by sweep() of the voxels it wrote or buried: the gain of a packed rest.
  /// The old surface's voxels it buries read as part of a voxel until renormalised, so read
  /// before the sweep the gain is low and the rest is packed too large.
  double writeRenormalized(const Deposit& d, std::vector<Rec>& recs, std::vector<Coord>& touched);
  /// Renormalise the interior voxels among @a changed (sorted and made unique in place) of
  /// grid @a object; returns the change of the measured union volume [m^3]. With @a recs, each
  /// voxel it changes is recorded there, so undo() takes it back.
  double sweep(size_t object, std::vector<Coord>& changed, std::vector<Rec>* recs);
  /// relax(): the recent interface voxels whose normal is further than acos(@a cosT) from @a up.
  std::vector<Coord> steepVoxels(const Vec3d& up, double cosT) const;
  /// relax(): a cone's points as trilinear reads of voxels at fixed offsets from a voxel.
  struct ConeStencil {
    ConeStencil(const std::vector<Vec3d>& cone, double dx);
    struct Point {
      int corner[8];  ///< indices into offsets, in trilinear()'s corner order (field.h)
      double fx, fy, fz;
    };
    std::vector<Coord> offsets;  ///< the distinct voxels the cone reads, from its apex voxel
    std::vector<Point> points;
  };
  /// relax(): max of phi over @a cone at each of @a voxels, where it exceeds phi; a voxel
  /// whose snow is its solid in every grid of @a solids is left out (it cannot be cut).
  std::vector<Change> coneErosion(const std::vector<Coord>& voxels, const ConeStencil& cone,
                                  const std::vector<const FloatGrid*>& solids) const;
  /// relax(): write @a changes, never below @a solids, and group the loss in cells of @a cell.
  /// A cut that leaves air narrower than the grid resolves is taken back (unresolvedGap()).
  std::vector<Removal> writeErosion(const std::vector<Change>& changes,
                                    const std::vector<const FloatGrid*>& solids, const Vec3d& up,
                                    double cell);
  /// relax(): whether voxel @a c of the union is air between snow on both sides along an axis,
  /// with the air of the linear interpolants narrower than kUnresolvedGap voxels. Such a gap
  /// (a pinhole the deposits left) is not a slope's foot: cut open, it would undermine every
  /// cone above it, and the cuts, reading it, copy it upwards as a shaft a needle wide.
  bool unresolvedGap(const Coord& c);
  static constexpr double kUnresolvedGap = 0.5;
  void keep(size_t object, const std::vector<Rec>& recs, const std::vector<Coord>& touched);
  void undo(size_t object, const std::vector<Rec>& recs);
  float others(size_t object, const Coord& ijk);
  double heaviside(double phi) const;

  std::vector<FloatGrid*> grids_;
  std::vector<FloatGrid::Accessor> acc_;
  double dx_, w_;
  std::vector<std::vector<Coord>> changed_;
  std::vector<Coord> lastRegion_;
  std::vector<Coord> recent_;  // written (or cut by relax()) since the last relax(), all objects
  bool recentUnique_ = true;   // recent_ holds no voxel twice: relax() need not sort it
  bool trackRecent_ = false;
  size_t written_ = 0, renormalized_ = 0;
};

}  // namespace snow
