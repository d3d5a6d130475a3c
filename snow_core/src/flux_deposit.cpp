#include "snow_core/flux_deposit.h"

#include <openvdb/tools/LevelSetTracker.h>
#include <openvdb/tools/Morphology.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace snow {

namespace {
constexpr double kPiFlux = 3.14159265358979323846;
using DoubleGrid = openvdb::DoubleGrid;

/// A target voxel and the kernel weight a source gives it.
struct Weighted {
  Coord ijk;
  double weight;
};

/// Sources are spread in chunks of this many: each chunk's weights are computed in parallel,
/// then added in source order, so the sums do not depend on the thread count.
constexpr size_t kChunk = 8192;

/// The most kernel entries (24 bytes each) a sub-step keeps from spreading to capping, so
/// that the capped sources are not weighed twice: 384 MiB.
constexpr size_t kKeptWeights = size_t(1) << 24;

Vec3d centre(const Coord& c, double dx) { return Vec3d(c.x(), c.y(), c.z()) * dx; }

}  // namespace

FluxAccumulator::FluxAccumulator(size_t objects, double voxelSize)
    : cells_(objects), dx_(voxelSize) {}

void FluxAccumulator::add(size_t object, const Vec3d& at, const Vec3d& normal, double volume) {
  if (!(volume > 0.0)) return;
  const Vec3d s = at / dx_;
  const Coord ijk(int(std::lround(s.x())), int(std::lround(s.y())), int(std::lround(s.z())));
  cells_[object].push_back(Source{ijk, at * volume, normal * volume, volume});
  total_ += volume;
}

void FluxAccumulator::clear() {
  for (auto& c : cells_) c.clear();
  total_ = 0.0;
}

std::vector<FluxAccumulator::Source> FluxAccumulator::sources(size_t object) const {
  std::vector<Source> in = cells_[object];
  std::stable_sort(in.begin(), in.end(),
                   [](const Source& a, const Source& b) { return a.ijk < b.ijk; });
  std::vector<Source> out;
  for (const Source& s : in) {
    if (out.empty() || out.back().ijk != s.ijk)
      out.push_back(Source{s.ijk, Vec3d(0.0), Vec3d(0.0), 0.0});
    out.back().at += s.at;
    out.back().normal += s.normal;
    out.back().volume += s.volume;
  }
  for (Source& s : out) {
    s.at /= s.volume;
    const double l = s.normal.length();
    s.normal = l > 0.0 ? s.normal / l : Vec3d(0.0, 0.0, 1.0);
  }
  return out;
}

namespace {

/// The kernel, the smeared delta and the reach of one growByFlux call.
struct Spreader {
  Spreader(const std::vector<FloatGrid*>& snow, const FluxSettings& s, double dx)
      : dx(dx),
        dx3(dx * dx * dx),
        w(snow[0]->background()),
        R(std::max(s.kernelRadius, 0.5 * dx)),
        eps(1.5 * dx),
        minNorm(s.minArea * kPiFlux * R * R / 3.0),
        reach(int(std::ceil(std::max(R, w + 2.0 * dx) / dx))),
        grids(snow.begin(), snow.end()),
        s(s) {}
  double kernel(double d2) const {
    const double q = d2 / (R * R);
    return q < 1.0 ? (1.0 - q) * (1.0 - q) : 0.0;
  }
  double delta(double phi) const {
    return std::fabs(phi) < eps ? 0.5 / eps * (1.0 + std::cos(kPiFlux * phi / eps)) : 0.0;
  }
  /// The voxels of object @a own that source @a src spreads over, with their kernel weights;
  /// returns sum_t W_t a_t (the interface area the weights cover), 0 when none is in reach.
  double weights(const FluxAccumulator::Source& src, const FloatGrid& own, UnionField& uni,
                 std::vector<Weighted>& list) const;

  double dx, dx3, w, R, eps;
  double minNorm;  ///< FluxSettings::minArea of the flat-ground integral of W, pi R^2 / 3
  int reach;
  std::vector<const FloatGrid*> grids;
  const FluxSettings& s;
};

double Spreader::weights(const FluxAccumulator::Source& src, const FloatGrid& own, UnionField& uni,
                         std::vector<Weighted>& list) const {
  FloatGrid::ConstAccessor oa = own.getConstAccessor();
  // The union of the snow grids is the own grid's value, lowered by the others': its voxel
  // and its six neighbours are read once for both the own normal and the union's area.
  const size_t self = size_t(std::find(grids.begin(), grids.end(), &own) - grids.begin());
  const Coord step[6] = {Coord(1, 0, 0),  Coord(-1, 0, 0), Coord(0, 1, 0),
                         Coord(0, -1, 0), Coord(0, 0, 1),  Coord(0, 0, -1)};
  auto lower = [&](float v, const Coord& t) {
    for (size_t g = 0; g < grids.size(); ++g)
      if (g != self) v = std::min(v, uni.voxel(g, t));
    return v;
  };
  const Vec3d at = src.at, nc = src.normal;
  const double below = -w - 0.5 * dx, above = w + 2.0 * dx;  // the reach across n_c
  // The voxels that pass both tests below lie in a cylinder about n_c (radius R, from below to
  // above along it); its bounding box, a voxel wider each side, bounds the loops, which visit
  // what they keep in the same order as over the whole cube.
  Coord lo, hi;
  for (int i = 0; i < 3; ++i) {
    const double side = R * std::sqrt(std::max(0.0, 1.0 - nc[i] * nc[i]));
    const double o0 = std::min(below * nc[i], above * nc[i]) - side;
    const double o1 = std::max(below * nc[i], above * nc[i]) + side;
    lo[i] = std::max(src.ijk[i] - reach, int(std::floor((at[i] + o0) / dx)) - 1);
    hi[i] = std::min(src.ijk[i] + reach, int(std::ceil((at[i] + o1) / dx)) + 1);
  }
  double norm = 0.0;
  for (int x = lo.x(); x <= hi.x(); ++x)
    for (int y = lo.y(); y <= hi.y(); ++y)
      for (int z = lo.z(); z <= hi.z(); ++z) {
        const Coord t(x, y, z);
        const Vec3d off = centre(t, dx) - at;
        const double zn = off.dot(nc);
        if (zn < below || zn > above) continue;
        const double wk = kernel(std::max(0.0, off.lengthSqr() - zn * zn));
        if (wk <= 0.0) continue;
        const float v = oa.getValue(t);
        if (v <= -float(w)) continue;  // deep inside: stays inside
        // Inside another object's snow (the ground's snow at a wall's foot reaching into the
        // house): where the union's measure reads the voxel as full snow whatever this object's
        // snow is there (rampHeaviside), a layer would hold none of the volume and the
        // corrections would grow the whole pattern instead. Neither layer nor area there. A
        // voxel centred on the other object's face is measured, and takes its layer: left out,
        // the own snow would dip along the face, and its normal there lean into it.
        const float others = lower(std::numeric_limits<float>::max(), t);
        if (rampHeaviside(others, dx) >= 1.0) continue;
        if (!oa.isValueOn(t)) {
          // Outside the band: extended where the surface will move out to it.
          if (zn > 0.0) list.push_back({t, wk});
          continue;
        }
        // A voxel whose gradient is too weak to give it a normal (the axis of a pit or a crack
        // narrower than a voxel) has no face of its own to refuse the layer, so it grows with
        // its neighbours. Left out, it would stay on the interface while they grow round it,
        // and the pit would deepen by a layer every sub-step.
        float n6[6];
        for (int k = 0; k < 6; ++k) n6[k] = oa.getValue(t + step[k]);
        const Vec3d g = Vec3d(n6[0] - n6[1], n6[2] - n6[3], n6[4] - n6[5]) * (0.5 / dx);
        const double gl = g.length();
        if (gl > 0.5) {
          if (g.dot(nc) <= 0.5 * gl) continue;       // another face
          if (g.dot(s.up) < s.minUp * gl) continue;  // steeper than snow rests on
        }
        list.push_back({t, wk});
        // The area is the union's interface where this object's snow is the union's surface:
        // only there does its layer change the union's volume. The other object's face beside
        // it (a wall above the ground's snow) takes none of this layer's volume.
        const float u = std::min(v, others);  // the union's value
        if (std::fabs(u) < eps && v <= others) {
          for (int k = 0; k < 6; ++k) n6[k] = lower(n6[k], t + step[k]);
          const Vec3d gu = Vec3d(n6[0] - n6[1], n6[2] - n6[3], n6[4] - n6[5]) * (0.5 * (1.0 / dx));
          norm += wk * delta(u) * gu.length() * dx3;
        }
      }
  return norm;
}

/// The kernel weights of sources [c0, c1), computed in parallel; returns their norms.
std::vector<double> chunkWeights(const Spreader& sp, const FloatGrid& own,
                                 const std::vector<FluxAccumulator::Source>& src, size_t c0,
                                 size_t c1, std::vector<std::vector<Weighted>>& lists) {
  lists.assign(c1 - c0, {});
  std::vector<double> norms(c1 - c0, 0.0);
  tbb::parallel_for(tbb::blocked_range<size_t>(c0, c1, 16),
                    [&](const tbb::blocked_range<size_t>& r) {
                      UnionField uni(sp.grids, sp.dx);
                      for (size_t i = r.begin(); i < r.end(); ++i)
                        norms[i - c0] = sp.weights(src[i], own, uni, lists[i - c0]);
                    });
  return norms;
}

/// Each source's share of its volume that keeps every voxel within @a cap [m], for sources
/// [c0, c1) with their kernel lists: with H_c the thickest voxel of source c's footprint in
/// the uncapped layer @a first, s_c = min(1, cap / H_c), so that at any voxel t,
/// sum_c s_c h_ct <= cap sum_c h_ct / h_t = cap. Strays (norm under the floor) keep 1.
void chunkShares(const Spreader& sp, const DoubleGrid& first, double cap,
                 const std::vector<double>& chunk, size_t c0, size_t c1,
                 const std::vector<std::vector<Weighted>>& lists, std::vector<double>& share) {
  tbb::parallel_for(tbb::blocked_range<size_t>(c0, c1, 64),
                    [&](const tbb::blocked_range<size_t>& r) {
                      DoubleGrid::ConstAccessor h = first.getConstAccessor();
                      for (size_t i = r.begin(); i < r.end(); ++i) {
                        if (!(chunk[i - c0] >= sp.minNorm)) continue;  // a stray
                        double top = 0.0;
                        for (const Weighted& t : lists[i - c0])
                          top = std::max(top, h.getValue(t.ijk));
                        if (top > cap) share[i] = cap / top;
                      }
                    });
}

/// Thickness [m] per voxel of object @a o from its sources, summed in source order. @a norms
/// gets each source's interface norm, 0 for a stray (too little interface of its object in
/// reach: h = V W / norm is unbounded as norm goes to 0, so it is packed instead); the volume
/// laid is added to @a spread. The kernel lists are computed chunk by chunk; they go to @a kept
/// (one per source) for capObject while they fit in kKeptWeights entries, and are dropped
/// otherwise (then @a kept is empty): a sub-step's lists of many sources would not fit in
/// memory.
DoubleGrid::Ptr layObject(const Spreader& sp, const FloatGrid& own,
                          const std::vector<FluxAccumulator::Source>& src,
                          std::vector<double>& norms, double& spread,
                          std::vector<std::vector<Weighted>>& kept) {
  DoubleGrid::Ptr thick = DoubleGrid::create(0.0);
  DoubleGrid::Accessor hacc = thick->getAccessor();
  const size_t n = src.size();
  norms.assign(n, 0.0);
  kept.assign(n, {});
  size_t entries = 0;
  bool keep = true;
  std::vector<std::vector<Weighted>> lists;
  for (size_t c0 = 0; c0 < n; c0 += kChunk) {
    const size_t c1 = std::min(n, c0 + kChunk);
    const std::vector<double> chunk = chunkWeights(sp, own, src, c0, c1, lists);
    for (size_t i = c0; i < c1; ++i) {
      const double norm = chunk[i - c0];
      if (!(norm >= sp.minNorm)) continue;
      norms[i] = norm;
      const double k = src[i].volume / norm;
      for (const Weighted& t : lists[i - c0])
        hacc.setValueOn(t.ijk, hacc.getValue(t.ijk) + k * t.weight);
      spread += src[i].volume;
      entries += lists[i - c0].size();
      keep = keep && entries <= kKeptWeights;
      if (keep) kept[i] = std::move(lists[i - c0]);
    }
    if (!keep) kept.clear();
  }
  return thick;
}

/// Scale the sources of @a thick (layObject's, with their @a norms) back to their shares
/// within @a cap (chunkShares), which go to @a share: only the sources within the kernel's
/// reach of a voxel over the cap change, so only they are weighed, again unless their lists
/// are in @a kept (layObject's, taken from it), and what they take back is subtracted from
/// @a thick and @a spread in source order.
void capObject(const Spreader& sp, const FloatGrid& own,
               const std::vector<FluxAccumulator::Source>& src, const std::vector<double>& norms,
               std::vector<std::vector<Weighted>>& kept, double cap, DoubleGrid& thick,
               std::vector<double>& share, double& spread) {
  // With the lists kept, every laid source is weighed (its list says whether it reaches a
  // voxel over the cap); without, only those within the kernel's reach of one.
  openvdb::MaskGrid over(false);
  if (kept.empty()) {
    openvdb::MaskGrid::Accessor m = over.getAccessor();
    for (auto it = thick.cbeginValueOn(); it; ++it)
      if (*it > cap) m.setValueOn(it.getCoord());
    openvdb::tools::dilateActiveValues(over.tree(), sp.reach, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                       openvdb::tools::IGNORE_TILES);
  }
  std::vector<FluxAccumulator::Source> near;
  std::vector<size_t> index;
  {
    openvdb::MaskGrid::ConstAccessor m = over.getConstAccessor();
    for (size_t i = 0; i < src.size(); ++i)
      if (norms[i] > 0.0 && (!kept.empty() || m.isValueOn(src[i].ijk))) {
        near.push_back(src[i]);
        index.push_back(i);
      }
  }
  share.assign(src.size(), 1.0);
  std::vector<double> nearShare(near.size(), 1.0);
  DoubleGrid cut(0.0);
  DoubleGrid::Accessor cacc = cut.getAccessor();
  std::vector<std::vector<Weighted>> lists;
  for (size_t c0 = 0; c0 < near.size(); c0 += kChunk) {
    const size_t c1 = std::min(near.size(), c0 + kChunk);
    std::vector<double> chunk;
    if (kept.empty()) {
      chunk = chunkWeights(sp, own, near, c0, c1, lists);
    } else {
      lists.resize(c1 - c0);
      for (size_t i = c0; i < c1; ++i) {
        chunk.push_back(norms[index[i]]);
        lists[i - c0] = std::move(kept[index[i]]);
      }
    }
    chunkShares(sp, thick, cap, chunk, c0, c1, lists, nearShare);
    for (size_t i = c0; i < c1; ++i) {
      if (nearShare[i] == 1.0) continue;
      const double back = near[i].volume * (1.0 - nearShare[i]);
      const double k = back / chunk[i - c0];
      for (const Weighted& t : lists[i - c0])
        cacc.setValueOn(t.ijk, cacc.getValue(t.ijk) + k * t.weight);
      spread -= back;
    }
  }
  DoubleGrid::Accessor hacc = thick.getAccessor();
  for (auto it = cut.cbeginValueOn(); it; ++it)
    hacc.setValue(it.getCoord(), hacc.getValue(it.getCoord()) - *it);
  for (size_t i = 0; i < near.size(); ++i) share[index[i]] = nearShare[i];
}

/// The layer of object @a o from its sources: spread, and where a voxel would grow by more
/// than FluxSettings::thicknessCap, every source reaching it is scaled back (capObject) and
/// the rest of its volume is left to the caller, where it settled raised by the layer there.
DoubleGrid::Ptr spreadObject(const Spreader& sp, size_t object, const FloatGrid& own,
                             const std::vector<FluxAccumulator::Source>& src, FluxLayer& out) {
  std::vector<double> norms, share;
  std::vector<std::vector<Weighted>> kept;
  double spread = out.spread;  // summed on in source order, as for one object
  DoubleGrid::Ptr thick = layObject(sp, own, src, norms, spread, kept);
  const double cap = sp.s.thicknessCap;
  double top = 0.0;
  if (cap > 0.0)
    for (auto it = thick->cbeginValueOn(); it; ++it) top = std::max(top, *it);
  if (top > cap) capObject(sp, own, src, norms, kept, cap, *thick, share, spread);
  out.spread = spread;
  DoubleGrid::ConstAccessor grown = thick->getConstAccessor();
  for (size_t i = 0; i < src.size(); ++i) {
    if (norms[i] == 0.0) {
      out.strays.push_back({object, src[i].at, src[i].normal, src[i].volume});
      continue;
    }
    const double rest = share.empty() ? 0.0 : src[i].volume * (1.0 - share[i]);
    if (!(rest > 0.0)) continue;
    // On the surface this layer makes: a later growth's kernel reaches it from there.
    out.over.push_back(
        {object, src[i].at + src[i].normal * grown.getValue(src[i].ijk), src[i].normal, rest});
  }
  return thick;
}

/// Below this thickness (voxels) a layer is written without re-distancing: phi - h stays a
/// distance to within |grad h|^2 / 2, and h varies by less than itself over the kernel.
constexpr double kThinLayer = 0.1;

/// Bound the active voxels of @a snow that @a mask marks by @a solid (snow is snow union solid),
/// leaf by leaf in parallel: a voxel's bound reads and writes only itself, and the mask's
/// leaves are the snow tree's (both 8^3), so no two threads share one. A masked voxel with no
/// snow leaf (in a tile) goes to @a serial, which may change the topology.
template <typename Serial>
void boundLeaves(FloatGrid& snow, const FloatGrid& solid, const openvdb::MaskGrid& mask, float fw,
                 Serial& serial) {
  using MaskLeaf = openvdb::MaskGrid::TreeType::LeafNodeType;
  std::vector<const MaskLeaf*> leaves;
  mask.tree().getNodes(leaves);
  std::vector<char> leafless(leaves.size(), 0);
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, leaves.size(), 8), [&](const tbb::blocked_range<size_t>& r) {
        FloatGrid::ConstAccessor sa = solid.getConstAccessor();
        for (size_t l = r.begin(); l < r.end(); ++l) {
          FloatGrid::TreeType::LeafNodeType* leaf = snow.tree().probeLeaf(leaves[l]->origin());
          if (!leaf) {
            leafless[l] = 1;
            continue;
          }
          for (auto it = leaves[l]->cbeginValueOn(); it; ++it) {
            const openvdb::Index n = it.pos();
            if (!leaf->isValueOn(n)) continue;
            const float v = std::min(leaf->getValue(n), sa.getValue(it.getCoord()));
            if (v <= -fw)
              leaf->setValueOff(n, -fw);
            else if (v >= fw)
              leaf->setValueOff(n, fw);
            else
              leaf->setValueOn(n, v);
          }
        }
      });
  for (size_t l = 0; l < leaves.size(); ++l)
    if (leafless[l])
      for (auto it = leaves[l]->cbeginValueOn(); it; ++it) serial(it.getCoord());
}

/// phi <- phi - scale h in passes: each writes at most @a maxPass [m] of what every voxel still
/// has to grow (a voxel thinner than that is done in the first pass, and later passes touch
/// only the thicker ones), re-distances what it wrote and its neighbours, and bounds the result
/// by the solid (snow is snow union solid); the band keeps its half width. Returns the passes
/// of the object that needed most.
int growPasses(const std::vector<FloatGrid*>& snow, const std::vector<const FloatGrid*>& solids,
               const std::vector<DoubleGrid::Ptr>& thick, double scale, double maxPass,
               bool redistance) {
  const float fw = float(snow[0]->background());
  int passes = 0;
  for (size_t o = 0; o < snow.size(); ++o) {
    if (!thick[o]) continue;
    std::vector<Coord> at;
    std::vector<double> left;  // thickness still to grow [m], signed as scale
    at.reserve(thick[o]->activeVoxelCount());
    left.reserve(at.capacity());
    for (auto it = thick[o]->cbeginValueOn(); it; ++it) {
      if (*it * scale == 0.0) continue;
      at.push_back(it.getCoord());
      left.push_back(*it * scale);
    }
    FloatGrid::Accessor a = snow[o]->getAccessor();
    FloatGrid::ConstAccessor sa = solids[o]->getConstAccessor();
    auto bound = [&](const Coord& c) {
      if (!a.isValueOn(c)) return;
      const float v = std::min(a.getValue(c), sa.getValue(c));
      if (v <= -fw)
        a.setValueOff(c, -fw);
      else if (v >= fw)
        a.setValueOff(c, fw);
      else
        a.setValueOn(c, v);
    };
    int pass = 0;
    for (bool more = !at.empty(); more; ++pass) {
      more = false;
      openvdb::MaskGrid mask(false);
      openvdb::MaskGrid::Accessor m = mask.getAccessor();
      for (size_t i = 0; i < at.size(); ++i) {
        if (left[i] == 0.0) continue;
        const double step = std::clamp(left[i], -maxPass, maxPass);
        left[i] -= step;  // exactly 0 once |left| <= maxPass
        more = more || left[i] != 0.0;
        const Coord& c = at[i];
        // Written voxels stay active until the re-distancing and bound() have seen them: an
        // interior tile value here would be frozen, however far its neighbours are out (a
        // column of snow a voxel wide, which neither the tracker nor the relaxation reads).
        const float nv = float(double(a.getValue(c)) - step);
        if (nv < fw) a.setValueOn(c, std::max(nv, -fw));
        m.setValueOn(c);
      }
      if (redistance) {
        // Re-distance what the pass wrote and its 26 neighbours; phi - h is already close to
        // a distance there, so the first-order upwind gradient and one Euler step an iteration
        // do (with WENO5 and RK2 the updates took about a third longer).
        openvdb::tools::dilateActiveValues(mask.tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                           openvdb::tools::IGNORE_TILES);
        openvdb::tools::LevelSetTracker<FloatGrid> tracker(*snow[o]);
        tracker.setSpatialScheme(openvdb::math::FIRST_BIAS);
        tracker.setTemporalScheme(openvdb::math::TVD_RK1);
        tracker.setNormCount(2);
        tracker.normalize(&mask.tree());
      }
      boundLeaves(*snow[o], *solids[o], mask, fw, bound);
    }
    passes = std::max(passes, pass);
  }
  return passes;
}

}  // namespace

FluxLayer spreadFlux(const std::vector<FloatGrid*>& snow, const FluxAccumulator& acc,
                     const FluxSettings& s) {
  FluxLayer out;
  out.thickness.resize(snow.size());
  if (snow.empty() || acc.empty()) return out;
  const Spreader sp(snow, s, acc.voxelSize());
  for (size_t o = 0; o < snow.size(); ++o) {
    const std::vector<FluxAccumulator::Source> src = acc.sources(o);
    if (!src.empty()) out.thickness[o] = spreadObject(sp, o, *snow[o], src, out);
  }
  // The region: the voxels with a thickness and their 26 neighbours, in the tree's order.
  openvdb::MaskGrid region(false);
  for (const DoubleGrid::Ptr& t : out.thickness) {
    if (!t) continue;
    for (auto it = t->cbeginValueOn(); it; ++it)
      out.maxThickness = std::max(out.maxThickness, std::fabs(*it));
    region.tree().topologyUnion(t->tree());
  }
  openvdb::tools::dilateActiveValues(region.tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                     openvdb::tools::IGNORE_TILES);
  out.region.reserve(size_t(region.activeVoxelCount()));
  for (auto it = region.cbeginValueOn(); it; ++it) out.region.push_back(it.getCoord());
  return out;
}

double regionVolume(const std::vector<FloatGrid*>& snow, const FluxLayer& layer) {
  if (snow.empty() || layer.region.empty()) return 0.0;
  // Chunks of the region summed in parallel, then in order: the same sum on any thread count.
  constexpr size_t kVolumeChunk = size_t(1) << 15;
  const double dx = snow[0]->voxelSize()[0];
  const std::vector<const FloatGrid*> grids(snow.begin(), snow.end());
  const size_t n = layer.region.size(), chunks = (n + kVolumeChunk - 1) / kVolumeChunk;
  std::vector<double> part(chunks, 0.0);
  tbb::parallel_for(size_t(0), chunks, [&](size_t k) {
    UnionField uni(grids, dx);
    double v = 0.0;
    for (size_t i = k * kVolumeChunk; i < std::min(n, (k + 1) * kVolumeChunk); ++i)
      v += rampHeaviside(uni.voxel(layer.region[i]), dx);
    part[k] = v;
  });
  double v = 0.0;
  for (double x : part) v += x;
  return v * dx * dx * dx;
}

FluxGrowth growLayer(const std::vector<FloatGrid*>& snow,
                     const std::vector<const FloatGrid*>& solids, const FluxLayer& layer,
                     double maxPass, double before, double scale) {
  FluxGrowth out;
  out.volume = before;
  if (snow.empty() || layer.region.empty() || scale == 0.0) return out;
  const double dx = snow[0]->voxelSize()[0];
  // Bounded: the thickest voxel is finite (spreadFlux's area floor), so are the passes.
  const double thickest = std::fabs(scale) * layer.maxThickness;
  out.passes = growPasses(snow, solids, layer.thickness, scale, std::max(maxPass, 1e-3 * dx),
                          thickest > kThinLayer * dx);
  out.volume = regionVolume(snow, layer);
  out.gain = out.volume - before;
  return out;
}

}  // namespace snow
