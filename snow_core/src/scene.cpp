// Scene construction, resume files and small helpers. Measures live in scene_measure.cpp, so
// an edit recompiles one heavy TU.
#include "snow_core/scene.h"

#include <openvdb/io/File.h>
#include <openvdb/tools/LevelSetTracker.h>
#include <openvdb/tools/MeshToVolume.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "snow_core/level_set_update.h"
#include "snow_core/physics.h"

namespace snow {

namespace {
[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument(what); }
}  // namespace

Scene::Scene(double voxelSize, double halfWidth) : dx_(voxelSize), halfWidth_(halfWidth) {
  if (!std::isfinite(voxelSize) || voxelSize <= 0.0)
    bad("voxel_size must be > 0, got " + std::to_string(voxelSize));
  if (!std::isfinite(halfWidth) || halfWidth < 2.0 || halfWidth > 20.0)
    bad("half_width must be in [2, 20] voxels (beta = (half_width - 1) voxels must be > 0)");
  openvdb::initialize();
  xform_ = openvdb::math::Transform::createLinearTransform(dx_);
}

std::vector<std::string> Scene::objectNames() const {
  std::vector<std::string> out;
  for (const auto& o : objects_) out.push_back(o.name);
  return out;
}

size_t Scene::indexOf(const std::string& name) const {
  for (size_t i = 0; i < objects_.size(); ++i)
    if (objects_[i].name == name) return i;
  bad("no object named '" + name + "' in the scene");
}

void Scene::addObject(const std::string& name, const std::vector<Vec3s>& points,
                      const std::vector<Vec3I>& triangles, double smoothness) {
  if (name.empty()) bad("object name must not be empty");
  for (char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      bad("object name '" + name + "' may only hold letters, digits, '_', '-' and '.'");
  for (const auto& o : objects_)
    if (o.name == name) bad("an object named '" + name + "' already exists");
  if (!(smoothness >= 0.0 && smoothness <= 1.0))
    bad("smoothness of '" + name + "' must be in [0, 1], got " + std::to_string(smoothness));
  if (points.size() < 4 || triangles.size() < 4)
    bad("object '" + name + "' needs a closed mesh (>= 4 points and >= 4 triangles)");
  for (const auto& p : points)
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z()))
      bad("object '" + name + "' has non-finite point coordinates");
  for (const auto& t : triangles)
    for (int a = 0; a < 3; ++a)
      if (t[a] >= points.size())
        bad("object '" + name + "': triangle index " + std::to_string(t[a]) + " out of range (" +
            std::to_string(points.size()) + " points)");
  FloatGrid::Ptr solid =
      openvdb::tools::meshToLevelSet<FloatGrid>(*xform_, points, triangles, float(halfWidth_));
  if (!solid || solid->tree().activeVoxelCount() == 0)
    bad("object '" + name +
        "' gives an empty level set: is the mesh closed and larger than a "
        "voxel?");
  // A closed mesh has inside voxels: a band without any means the mesh is open.
  bool anyInside = false;
  for (auto it = solid->tree().cbeginValueAll(); it; ++it)
    if (*it < 0.0f) {
      anyInside = true;
      break;
    }
  if (!anyInside) bad("object '" + name + "' has no inside: the mesh must be closed");
  solid->setName("solid_" + name);
  solid->setGridClass(openvdb::GRID_LEVEL_SET);
  FloatGrid::Ptr snow = solid->deepCopy();
  snow->setName("snow_" + name);
  objects_.push_back({name, solid, snow, smoothness});
}

void Scene::save(const std::string& path) const {
  openvdb::GridPtrVec grids;
  for (const auto& o : objects_) {
    FloatGrid::Ptr s = o.snow->deepCopy(), d = o.solid->deepCopy();
    s->setName("snow_" + o.name);
    d->setName("solid_" + o.name);
    s->insertMeta("smoothness", openvdb::DoubleMetadata(o.smoothness));
    d->insertMeta("smoothness", openvdb::DoubleMetadata(o.smoothness));
    grids.push_back(s);
    grids.push_back(d);
  }
  openvdb::MetaMap meta;
  meta.insertMeta("voxel_size", openvdb::DoubleMetadata(dx_));
  meta.insertMeta("half_width", openvdb::DoubleMetadata(halfWidth_));
  meta.insertMeta("creator", openvdb::StringMetadata("snow_core"));
  const std::string tmp = path + ".tmp";
  try {
    openvdb::io::File file(tmp);
    file.write(grids, meta);
    file.close();
  } catch (const std::exception& e) {
    std::remove(tmp.c_str());
    throw FileError("cannot write '" + path + "': " + e.what());
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw FileError("cannot rename '" + tmp + "' to '" + path + "'");
  }
}

void Scene::load(const std::string& path) {
  openvdb::GridPtrVecPtr grids;
  try {
    openvdb::io::File file(path);
    file.open();
    grids = file.getGrids();
    file.close();
  } catch (const std::exception& e) {
    throw FileError("cannot read '" + path + "': " + e.what());
  }
  std::vector<FloatGrid::Ptr> snows;
  for (const auto& o : objects_) {
    FloatGrid::Ptr found;
    for (const auto& g : *grids)
      if (g->getName() == "snow_" + o.name) {
        found = openvdb::gridPtrCast<FloatGrid>(g);
        if (!found) bad("'" + path + "': grid snow_" + o.name + " is not a float grid");
      }
    if (!found)
      bad("'" + path + "' has no grid snow_" + o.name + " (object '" + o.name +
          "' of this scene); it holds " + std::to_string(grids->size()) + " grids");
    const double vs = found->voxelSize()[0];
    if (std::fabs(vs - dx_) > 1e-6 * dx_)
      bad("'" + path + "': snow_" + o.name + " has voxel size " + std::to_string(vs) +
          " but the scene uses " + std::to_string(dx_));
    if (!found->transform().isLinear() || found->transform() != *xform_)
      bad("'" + path + "': snow_" + o.name + " has a different transform than the scene");
    const double bg = found->background();
    if (std::fabs(bg - halfWidth_ * dx_) > 1e-4 * dx_)
      bad("'" + path + "': snow_" + o.name + " has half width " + std::to_string(bg / dx_) +
          " voxels but the scene uses " + std::to_string(halfWidth_));
    snows.push_back(found);
  }
  for (size_t i = 0; i < objects_.size(); ++i) {
    snows[i]->setTransform(xform_);
    snows[i]->setGridClass(openvdb::GRID_LEVEL_SET);
    objects_[i].snow = snows[i];
  }
}

double Scene::applyDeposit(const std::string& name, const Vec3d& base, const Vec3d& normal,
                           double height, double radius) {
  const size_t i = indexOf(name);
  if (!(normal.length() > 0.0) || !std::isfinite(normal.length())) bad("normal must be non-zero");
  if (!(height >= 0.0) || !(radius > 0.0) || !std::isfinite(height) || !std::isfinite(radius))
    bad("height must be >= 0 and radius > 0");
  std::vector<FloatGrid*> grids;
  for (auto& o : objects_) grids.push_back(o.snow.get());
  LocalLevelSetUpdater up(grids, dx_, halfWidth_);
  Deposit d;
  d.base = base;
  d.impact = base;
  d.normal = normal.unitSafe();
  d.height = height;
  d.radius = radius;
  d.smoothness = objects_[i].smoothness;
  d.volume = collisionVolume(height, radius, d.smoothness) * 10.0;  // no cap
  d.object = int(i);
  const double g = up.apply(d);
  return g + up.renormalize();
}

double Scene::timeTrackerNormalize(bool masked, uint64_t maskVoxels) const {
  if (objects_.empty()) bad("the scene has no objects");
  FloatGrid::Ptr copy = objects_[0].snow->deepCopy();
  openvdb::tools::LevelSetTracker<FloatGrid> tracker(*copy);
  tracker.setNormCount(1);
  const auto t0 = std::chrono::steady_clock::now();
  if (masked) {
    openvdb::MaskGrid mask(false);
    uint64_t n = 0;
    for (auto it = copy->tree().cbeginValueOn(); it && n < maskVoxels; ++it, ++n)
      mask.tree().setValueOn(it.getCoord());
    tracker.normalize(&mask.tree());
  } else {
    tracker.normalize();
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace snow
