// Measures of a scene: snow-only grid, meshes, volume, depth raster, slope, samples, checks.
#include <openvdb/tools/Composite.h>
#include <openvdb/tools/Diagnostics.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "snow_core/field.h"
#include "snow_core/scene.h"

namespace snow {

namespace {
/// A facet this many voxels from every solid is free surface (Scene::maxSlopeDeg).
const double kFreeVoxels = std::sqrt(6.0);

/// Voxels failing OpenVDB's Eikonal test (|grad phi|^2 in [0.5, 1.5] at the zero crossing).
uint64_t eikonalFailureCount(const FloatGrid& grid, std::string* message = nullptr) {
  openvdb::tools::Diagnose<FloatGrid> diag(grid);
  openvdb::tools::CheckEikonal<FloatGrid> eik(grid, 0.5f, 1.5f);
  const std::string e = diag.check(eik, false, true, false, false);
  if (message) *message = e;
  return diag.failureCount();
}

MeshData toTriangles(const FloatGrid& grid, double adaptivity) {
  MeshData out;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(grid, out.points, out.triangles, quads, 0.0, adaptivity);
  out.triangles.reserve(out.triangles.size() + 2 * quads.size());
  for (const auto& q : quads) {
    out.triangles.emplace_back(q[0], q[1], q[2]);
    out.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return out;
}
}  // namespace

FloatGrid::Ptr Scene::unionOf(bool snow) const {
  if (objects_.empty()) return nullptr;
  FloatGrid::Ptr u = (snow ? objects_[0].snow : objects_[0].solid)->deepCopy();
  for (size_t i = 1; i < objects_.size(); ++i) {
    FloatGrid::Ptr b = (snow ? objects_[i].snow : objects_[i].solid)->deepCopy();
    openvdb::tools::csgUnion(*u, *b);
  }
  return u;
}

FloatGrid::Ptr Scene::snowOnlyGrid() const {
  FloatGrid::Ptr s = unionOf(true);
  if (!s) return nullptr;
  FloatGrid::Ptr solid = unionOf(false);
  openvdb::tools::csgDifference(*s, *solid);
  return s;
}

MeshData Scene::meshSnow(double adaptivity) const {
  if (!(adaptivity >= 0.0 && adaptivity <= 1.0))
    throw std::invalid_argument("adaptivity must be in [0, 1]");
  FloatGrid::Ptr g = snowOnlyGrid();
  if (!g) return {};
  return toTriangles(*g, adaptivity);
}

MeshData Scene::meshSurface(double voxelSize, double adaptivity) const {
  if (!(adaptivity >= 0.0 && adaptivity <= 1.0))
    throw std::invalid_argument("adaptivity must be in [0, 1]");
  if (!(voxelSize > 0.0) || !std::isfinite(voxelSize))
    throw std::invalid_argument("voxel_size must be > 0");
  FloatGrid::Ptr u = unionOf(true);
  if (!u) return {};
  if (std::fabs(voxelSize - dx_) > 1e-9 * dx_) {
    // Resample at the CFD scale: mesh the union once, rebuild a level set on the new voxel.
    MeshData fine = toTriangles(*u, 0.0);
    auto xf = openvdb::math::Transform::createLinearTransform(voxelSize);
    u = openvdb::tools::meshToLevelSet<FloatGrid>(*xf, fine.points, fine.triangles, 3.0f);
  }
  return toTriangles(*u, adaptivity);
}

double Scene::snowVolume() const {
  // Snow (snow union solid) contains its solid, so snow-only = vol(U snow) - vol(U solid),
  // summed voxel by voxel with the one-voxel ramp Heaviside H(phi) = clamp(1/2 - phi/dx, 0, 1)
  // the deposits' gains are measured with: exact for a plane at any offset, and local.
  // OpenVDB's levelSetVolume integrates x . n over the whole surface instead, so a small error
  // in the area of a face far from the origin (a ground slab's sides) is a large one in volume.
  FloatGrid::Ptr s = unionOf(true), d = unionOf(false);
  if (!s) return 0.0;
  const double dx = dx_;
  auto h = [dx](float phi) { return rampHeaviside(double(phi), dx); };
  FloatGrid::ConstAccessor da = d->getConstAccessor();
  double v = 0.0;
  // Every voxel and tile of the snow: where the snow is outside, so is the solid it holds.
  for (auto it = s->cbeginValueAll(); it; ++it) {
    const double hs = h(*it);
    if (hs == 0.0) continue;
    if (it.isVoxelValue()) {
      v += hs - h(da.getValue(it.getCoord()));
      continue;
    }
    const openvdb::CoordBBox box = it.getBoundingBox();
    if (da.getValue(box.min()) <= -d->background() && da.getValueDepth(box.min()) >= 0 &&
        int(da.getValueDepth(box.min())) <= int(it.getDepth()))
      continue;  // the solid holds the whole tile too (a tile at least as large)
    for (auto c = box.begin(); c; ++c) v += hs - h(da.getValue(*c));
  }
  return v * dx * dx * dx;
}

std::vector<double> Scene::depthRaster(double ox, double oy, double spacing, int nx, int ny) const {
  if (!(spacing > 0.0) || !std::isfinite(spacing) || !std::isfinite(ox) || !std::isfinite(oy))
    throw std::invalid_argument("depth_raster: spacing must be > 0 and the origin finite");
  if (nx < 1 || ny < 1 || double(nx) * ny > 1e8)
    throw std::invalid_argument("depth_raster: nx, ny must be >= 1 (and nx*ny <= 1e8)");
  std::vector<double> out(size_t(nx) * ny, 0.0);
  // Snow-only depth = the column's length inside the union of snows minus its length inside
  // the union of solids (snow contains its solid). Each field is a smooth distance, so its
  // piecewise-linear length is exact for planes; the snow-only field's own samples would
  // miss a layer thinner than a voxel, whose minimum lies between voxel centres.
  FloatGrid::Ptr snow = unionOf(true), solid = unionOf(false);
  if (!snow || snow->tree().activeVoxelCount() == 0) return out;
  const openvdb::CoordBBox bb = snow->evalActiveVoxelBoundingBox();
  const int k0 = bb.min().z() - 1, k1 = bb.max().z() + 1;
  const double inv = 1.0 / dx_;
  tbb::parallel_for(tbb::blocked_range<int>(0, nx), [&](const tbb::blocked_range<int>& r) {
    FloatGrid::ConstAccessor sa = snow->getConstAccessor(), da = solid->getConstAccessor();
    for (int i = r.begin(); i < r.end(); ++i)
      for (int j = 0; j < ny; ++j) {
        const double x = (ox + i * spacing) * inv, y = (oy + j * spacing) * inv;
        const int ci = int(std::floor(x)), cj = int(std::floor(y));
        const double fx = x - ci, fy = y - cj;
        auto inside = [&](FloatGrid::ConstAccessor& acc) {
          auto sample = [&](int k) {
            const double a = acc.getValue(Coord(ci, cj, k));
            const double b = acc.getValue(Coord(ci + 1, cj, k));
            const double c = acc.getValue(Coord(ci, cj + 1, k));
            const double d = acc.getValue(Coord(ci + 1, cj + 1, k));
            return (a + fx * (b - a)) * (1 - fy) + (c + fx * (d - c)) * fy;
          };
          // Piecewise-linear inside length along the column: exact for linear phi in z.
          double length = 0.0, prev = sample(k0);
          for (int k = k0 + 1; k <= k1; ++k) {
            const double cur = sample(k);
            if (prev < 0.0 && cur < 0.0)
              length += dx_;
            else if (prev < 0.0 || cur < 0.0)
              length += dx_ * std::max(-prev, -cur) / (std::fabs(prev) + std::fabs(cur));
            prev = cur;
          }
          return length;
        };
        out[size_t(i) * ny + j] = std::max(0.0, inside(sa) - inside(da));
      }
  });
  return out;
}

double Scene::maxSlopeDeg() const {
  FloatGrid::Ptr g = snowOnlyGrid();
  if (!g) return 0.0;
  MeshData m = toTriangles(*g, 0.0);
  if (m.triangles.empty()) return 0.0;
  std::vector<const FloatGrid*> solids, snows;
  for (const auto& o : objects_) {
    solids.push_back(o.solid.get());
    snows.push_back(o.snow.get());
  }
  struct Face {
    double slope, area;
  };
  std::vector<Face> faces(m.triangles.size(), Face{-1.0, 0.0});
  tbb::parallel_for(tbb::blocked_range<size_t>(0, m.triangles.size()),
                    [&](const tbb::blocked_range<size_t>& r) {
                      UnionField solid(solids, dx_), snow(snows, dx_);
                      for (size_t f = r.begin(); f < r.end(); ++f) {
                        const auto& t = m.triangles[f];
                        const Vec3d a(m.points[t[0]]), b(m.points[t[1]]), c(m.points[t[2]]);
                        const Vec3d cen = (a + b + c) / 3.0;
                        // Free surface only: the gradient below (samples a voxel either
                        // side, each interpolated from its cell's corners) reaches sqrt(6)
                        // voxels out, so nearer a solid it reads the solid's face too.
                        if (solid.phi(cen) < kFreeVoxels * dx_) continue;
                        const Vec3d facet = (b - a).cross(c - a);
                        const double area = 0.5 * facet.length();
                        if (area <= 0.0) continue;
                        // The slope is that of the level set's normal at the facet, the
                        // normal the collision test judges stability with: the facets of the
                        // dual-contoured mesh scatter by +-10 deg on steep faces (an exact
                        // 74.6 deg cone reads 84 deg), the central-difference gradient does
                        // not. On sub-voxel features |grad| < 1 but its direction holds.
                        // It is read on the snows (snow union solid), as the collision test
                        // and the repose relaxation read it, not on the snow-only grid: that
                        // one is max(snow, -solid), whose samples up to 1 + sqrt(3) voxels
                        // from a solid take the solid's face, and tilt a free face beside a
                        // wall towards the wall's normal (a 70 deg face read 78 deg).
                        Vec3d n = snow.grad(cen);
                        if (n.length() < 1e-3) {  // flat extremum: fall back to the facet
                          n = facet.unitSafe();
                          if (n.dot(snow.grad(cen)) < 0.0) n = -n;
                        }
                        n.normalize();
                        if (n.z() <= 0.0) continue;  // faces up only
                        faces[f] = Face{std::acos(std::min(1.0, n.z())) * 180.0 / M_PI, area};
                      }
                    });
  faces.erase(std::remove_if(faces.begin(), faces.end(), [](const Face& f) { return f.slope < 0; }),
              faces.end());
  if (faces.empty()) return 0.0;
  std::sort(faces.begin(), faces.end(),
            [](const Face& x, const Face& y) { return x.slope < y.slope; });
  double total = 0.0;
  for (const auto& f : faces) total += f.area;
  double acc = 0.0;
  for (const auto& f : faces) {
    acc += f.area;
    if (acc >= 0.99 * total) return f.slope;
  }
  return faces.back().slope;
}

uint64_t Scene::voxelCount() const {
  uint64_t n = 0;
  for (const auto& o : objects_) n += o.snow->tree().activeVoxelCount();
  return n;
}

bool Scene::bounds(Vec3d& lo, Vec3d& hi) const {
  bool any = false;
  for (const auto& o : objects_) {
    for (const FloatGrid* g : {o.snow.get(), o.solid.get()}) {
      const openvdb::CoordBBox bb = g->evalActiveVoxelBoundingBox();
      if (bb.empty()) continue;
      const Vec3d a = g->indexToWorld(bb.min()), b = g->indexToWorld(bb.max());
      if (!any) {
        lo = a;
        hi = b;
        any = true;
      } else {
        lo = openvdb::math::minComponent(lo, a);
        hi = openvdb::math::maxComponent(hi, b);
      }
    }
  }
  return any;
}

std::vector<double> Scene::samplePhi(const std::vector<Vec3d>& p, const std::string& object) const {
  if (objects_.empty()) throw std::invalid_argument("the scene has no objects");
  std::vector<const FloatGrid*> grids;
  if (object.empty())
    for (const auto& o : objects_) grids.push_back(o.snow.get());
  else
    grids.push_back(objects_[indexOf(object)].snow.get());
  std::vector<double> out(p.size());
  UnionField f(grids, dx_);
  for (size_t i = 0; i < p.size(); ++i) out[i] = f.phi(p[i]);
  return out;
}

std::vector<double> Scene::sampleSolidPhi(const std::vector<Vec3d>& p) const {
  if (objects_.empty()) throw std::invalid_argument("the scene has no objects");
  std::vector<const FloatGrid*> grids;
  for (const auto& o : objects_) grids.push_back(o.solid.get());
  std::vector<double> out(p.size());
  UnionField f(grids, dx_);
  for (size_t i = 0; i < p.size(); ++i) out[i] = f.phi(p[i]);
  return out;
}

std::string Scene::checkLevelSets() const {
  // checkLevelSet's nine tests, with the background test at this scene's half width.
  std::string out;
  for (const auto& o : objects_)
    for (const FloatGrid* g : {o.snow.get(), o.solid.get()}) {
      openvdb::tools::CheckLevelSet<FloatGrid> c(*g);
      std::string msg = c.checkValueType();
      if (msg.empty()) msg = c.checkClassType();
      if (msg.empty()) msg = c.checkTransform();
      if (msg.empty()) msg = c.checkBackground(halfWidth_ * (1.0 - 1e-5));
      if (msg.empty()) msg = c.checkTiles();
      if (msg.empty()) msg = c.checkFinite();
      if (msg.empty()) msg = c.checkRange();
      if (msg.empty()) msg = c.checkInactiveValues();
      if (!msg.empty()) {
        out += g->getName() + ": " + msg;
        continue;
      }
      // Eikonal test: sharp solid edges (meshToLevelSet of a box) always fail a few voxels,
      // so report it only when more than 1% of the active voxels fail.
      std::string e;
      if (double(eikonalFailureCount(*g, &e)) > 0.01 * double(g->activeVoxelCount()))
        out += g->getName() + ": " + e;
    }
  return out;
}

std::vector<std::pair<std::string, uint64_t>> Scene::eikonalFailures(bool redistanced) const {
  std::vector<std::pair<std::string, uint64_t>> out;
  for (const auto& o : objects_) {
    FloatGrid::ConstPtr g = o.snow;
    if (redistanced) {
      const MeshData m = toTriangles(*g, 0.0);
      g = openvdb::tools::meshToLevelSet<FloatGrid>(g->transform(), m.points, m.triangles,
                                                    float(halfWidth_));
    }
    out.emplace_back(o.name, eikonalFailureCount(*g));
  }
  return out;
}

}  // namespace snow
