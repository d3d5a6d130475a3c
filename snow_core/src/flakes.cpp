// Falling snowflakes (Hinks 2006 §3.4.1, §4.4): the motion.h model over a frozen snow scene.
#include "snow_core/flakes.h"

#include <openvdb/io/File.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>

#include "snow_core/physics.h"
#include "snow_core/scene.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr int kSpawnAttempts = 1000;

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument(what); }

Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

bool finite3(const std::array<double, 3>& a) {
  return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]);
}
}  // namespace

void FlakeParams::validate() const {
  if (!std::isfinite(temperature)) bad("temperature must be finite");
  if (!finite3(gravity) || !(vec(gravity).length() > 0.0))
    bad("gravity must be a finite non-zero vector");
  for (const auto* a : {&sourceOrigin, &sourceU, &sourceV})
    if (!finite3(*a)) bad("source_origin, source_u and source_v must be finite");
  if (!(vec(sourceU).cross(vec(sourceV)).length() > 0.0))
    bad("source_u and source_v must span a rectangle (non-zero, not parallel)");
  if (!(radiusSpread >= 0.0 && radiusSpread <= 0.9))
    bad("radius_spread must be in [0, 0.9], got " + std::to_string(radiusSpread));
  const double rhoMin = flakeDensity(temperature) / (1.0 + radiusSpread);
  if (!(airDensity >= 0.0) || !(airDensity < rhoMin))
    bad("air_density must be in [0, " + std::to_string(rhoMin) +
        ") kg/m^3 (the density of the largest flake at this temperature and radius_spread)");
  if (!(liftRadiusMax >= 0.0) || !std::isfinite(liftRadiusMax)) bad("lift_radius_max must be >= 0");
  if (templates < 1) bad("templates must be >= 1");
  if (threads < 0) bad("threads must be >= 0 (0 = all cores)");
  if (maxStepsPerFrame < 1) bad("max_steps_per_frame must be >= 1");
  if (domainMin.has_value() != domainMax.has_value())
    bad("give both domain_min and domain_max, or neither");
  if (domainMin) {
    if (!finite3(*domainMin) || !finite3(*domainMax)) bad("domain bounds must be finite");
    for (int a = 0; a < 3; ++a)
      if (!((*domainMin)[a] < (*domainMax)[a])) bad("domain_min must be below domain_max");
  }
}

FlakeSystem::FlakeSystem(std::vector<openvdb::FloatGrid::Ptr> snow, const FlakeParams& params,
                         size_t count, uint64_t seed)
    : grids_(std::move(snow)), params_(params), seed_(seed) {
  params_.validate();
  if (grids_.empty()) bad("FlakeSystem needs at least one snow level set");
  if (count == 0) bad("count must be >= 1");
  if (count > (size_t(1) << 32)) bad("count must be < 2^32");
  const openvdb::math::Transform& xf = grids_[0]->transform();
  dx_ = grids_[0]->voxelSize()[0];
  const double bg = grids_[0]->background();
  for (const auto& g : grids_) {
    if (!g) bad("a snow grid is null");
    const auto vs = g->voxelSize();
    if (!g->transform().isLinear() || g->transform() != xf ||
        std::fabs(vs[1] - vs[0]) > 1e-9 * vs[0] || std::fabs(vs[2] - vs[0]) > 1e-9 * vs[0])
      bad("every snow grid must share one uniform linear transform");
    if (g->indexToWorld(openvdb::Coord(0)).length() > 1e-9 * dx_)
      bad("snow grids must have voxel centres at integer multiples of the voxel size");
    if (std::fabs(g->background() - bg) > 1e-6 * bg) bad("snow grids must share one half width");
  }
  const double halfWidth = bg / dx_;
  if (!(halfWidth >= 2.0 - 1e-6)) bad("the snow level sets need a half width of >= 2 voxels");
  beta_ = (halfWidth - 1.0) * dx_;
  model_ = MotionModel::make(params_.temperature, vec(params_.gravity), params_.airDensity, beta_,
                             params_.liftRadiusMax);
  meanRadius_ = flakeRadius(params_.temperature);
  humidity_ = flakeDensity(params_.temperature) * meanRadius_;  // C of eq. 3.2
  down_ = model_.gravity.unitSafe();
  origin_ = vec(params_.sourceOrigin);
  u_ = vec(params_.sourceU);
  v_ = vec(params_.sourceV);

  if (params_.domainMin) {
    lo_ = vec(*params_.domainMin);
    hi_ = vec(*params_.domainMax);
  } else {
    bool any = false;
    for (const auto& g : grids_) {
      const openvdb::CoordBBox bb = g->evalActiveVoxelBoundingBox();
      if (bb.empty()) continue;
      const Vec3d a = g->indexToWorld(bb.min()), b = g->indexToWorld(bb.max());
      lo_ = any ? openvdb::math::minComponent(lo_, a) : a;
      hi_ = any ? openvdb::math::maxComponent(hi_, b) : b;
      any = true;
    }
    for (const Vec3d& c : {origin_, origin_ + u_, origin_ + v_, origin_ + u_ + v_}) {
      lo_ = any ? openvdb::math::minComponent(lo_, c) : c;
      hi_ = any ? openvdb::math::maxComponent(hi_, c) : c;
      any = true;
    }
    hi_ -= down_ * 1.0;  // 1 m of head room above the source (against gravity)
    lo_ = openvdb::math::minComponent(lo_, hi_);
    hi_ = openvdb::math::maxComponent(lo_, hi_);
  }

  // The source must have free points inside the domain.
  {
    UnionField f = field();
    Rng rng(seed_, kInitStream, uint64_t(1) << 40);
    int free = 0;
    for (int i = 0; i < 256 && free == 0; ++i) {
      const Vec3d x = origin_ + u_ * rng.uniform() + v_ * rng.uniform();
      if (inDomain(x) && f.phi(x) > 0.0) ++free;
    }
    if (free == 0)
      bad("the source rectangle lies inside the snow or outside the domain: no flake can be "
          "spawned there; move snowfall.source above the scene");
  }

  flakes_.resize(count);
  const Wind calm(0.0, Vec3d(1.0, 0.0, 0.0), 0.01, 10.0);
  tbb::task_arena arena(params_.threads > 0 ? params_.threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 512),
                      [&](const tbb::blocked_range<size_t>& r) {
                        UnionField f = field();
                        for (size_t i = r.begin(); i != r.end(); ++i) {
                          Rng rng(seed_, kInitStream, i);
                          if (!spawn(flakes_[i], rng, f, calm, params_.prefill))
                            spawn(flakes_[i], rng, f, calm, false);
                        }
                      });
  });
  for (const Flake& fl : flakes_)
    if (!(fl.phi > 0.0)) bad("could not place every flake outside the snow; check the source");
}

FlakeSystem FlakeSystem::fromFile(const std::string& path, const FlakeParams& params, size_t count,
                                  uint64_t seed) {
  openvdb::initialize();
  openvdb::GridPtrVecPtr grids;
  try {
    openvdb::io::File file(path);
    file.open();
    grids = file.getGrids();
    file.close();
  } catch (const std::exception& e) {
    throw FileError("cannot read '" + path + "': " + e.what());
  }
  std::vector<openvdb::FloatGrid::Ptr> snow;
  for (const auto& g : *grids) {
    if (g->getName().rfind("snow_", 0) != 0) continue;
    auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
    if (!f) bad("'" + path + "': grid " + g->getName() + " is not a float grid");
    snow.push_back(f);
  }
  if (snow.empty()) bad("'" + path + "' holds no snow_<object> grid; is it a stage's snow.vdb?");
  return FlakeSystem(std::move(snow), params, count, seed);
}

UnionField FlakeSystem::field() const {
  std::vector<const openvdb::FloatGrid*> g;
  for (const auto& p : grids_) g.push_back(p.get());
  return UnionField(g, dx_);
}

bool FlakeSystem::inDomain(const Vec3d& x) const {
  for (int a = 0; a < 3; ++a)
    if (!(x[a] >= lo_[a] && x[a] <= hi_[a])) return false;
  return true;
}

MotionModel FlakeSystem::modelOf(const Flake& fl) const {
  MotionModel m = model_;
  m.snowDensity = fl.density;
  return m;
}

bool FlakeSystem::spawn(Flake& fl, Rng& rng, UnionField& field, const Wind& wind, bool fill) const {
  Flake n;
  n.radius = meanRadius_ * rng.uniform(1.0 - params_.radiusSpread, 1.0 + params_.radiusSpread);
  n.density = humidity_ / n.radius;  // eq. 3.2 with this flake's radius
  const MotionModel m = modelOf(n);
  drawFlyerProperties(m, rng, n.f);
  Vec3d axis(rng.normal(), rng.normal(), rng.normal());
  n.axis = axis.length() > 1e-12 ? axis / axis.length() : Vec3d(0.0, 0.0, 1.0);
  n.templateId = uint32_t(rng.next() % uint64_t(params_.templates));
  n.f.angle = rng.uniform(0.0, 2.0 * kPi);
  for (int attempt = 0; attempt < kSpawnAttempts; ++attempt) {
    Vec3d x = origin_ + u_ * rng.uniform() + v_ * rng.uniform();
    if (fill) {
      // Farthest distance along gravity that stays in the domain.
      double tMax = 0.0;
      bool first = true;
      for (int a = 0; a < 3; ++a) {
        if (std::fabs(down_[a]) < 1e-12) continue;
        const double t = (down_[a] < 0.0 ? x[a] - lo_[a] : hi_[a] - x[a]) / std::fabs(down_[a]);
        tMax = first ? t : std::min(tMax, t);
        first = false;
      }
      // ... and that the fall from the source reaches before the first surface (sphere
      // tracing: |phi| is a lower bound of the distance, inside the band and outside it).
      double t = 0.0;
      while (t < tMax) {
        const double phi = field.phi(x + down_ * t);
        if (!(phi > 0.0)) break;
        t += std::max(phi, 0.5 * dx_);
      }
      x += down_ * (std::min(t, std::max(tMax, 0.0)) * rng.uniform());
    }
    if (!inDomain(x)) continue;
    const double phi = field.phi(x);
    if (!(phi > 0.0)) continue;
    n.f.x = x;
    n.phi = phi;
    // Enter at equilibrium with the local wind: falling at terminal speed (as packages do).
    n.f.u = params_.startAtRest ? Vec3d(0.0) : wind.velocity(x) + down_ * m.terminalSpeed(n.f.uMax);
    fl = n;
    return true;
  }
  return false;
}

void FlakeSystem::advance(Flake& fl, UnionField& field, const Wind& wind, double dt, Rng& rng,
                          FlakeCounters& local) const {
  double left = dt;
  int steps = 0;
  while (left > 1e-12 * dt) {
    if (++steps > params_.maxStepsPerFrame) {
      ++local.stalled;
      if (spawn(fl, rng, field, wind, false)) ++local.respawned;
      return;
    }
    const MotionModel m = modelOf(fl);
    Vec3d uw = wind.velocity(fl.f.x);
    const double h = std::min(left, flightTimeStep(m, fl.f, uw));
    if (params_.turbulentDispersion) uw = turbulentWind(wind, uw, fl.f, rng, h);
    Flyer next = fl.f;
    flightStep(m, next, uw, h);
    ++local.steps;
    left -= h;
    bool removed = false;
    if (!inDomain(next.x)) {
      ++local.left;
      removed = true;
    } else {
      const double phi = field.phi(next.x);
      bool hit = !(phi > 0.0);
      const double len = (next.x - fl.f.x).length();
      if (!hit && std::min(phi, fl.phi) <= 0.5 * len + dx_) {
        // Near the surface: look along the segment so a thin solid is not crossed unseen.
        const int n = std::max(2, int(std::ceil(len / (0.5 * dx_))));
        for (int k = 1; k < n && !hit; ++k)
          hit = !(field.phi(fl.f.x + (next.x - fl.f.x) * (double(k) / n)) > 0.0);
      }
      if (hit) {
        ++local.hits;
        removed = true;
      } else {
        fl.f = next;
        fl.phi = phi;
      }
    }
    if (removed) {
      const Flake keep = fl;
      if (spawn(fl, rng, field, wind, false)) {
        ++local.respawned;
      } else {
        // No free point on the source this time: keep the flake where it was (outside).
        fl = keep;
        fl.f.u = Vec3d(0.0);
        ++local.stalled;
        return;
      }
    }
  }
  fl.f.angle = std::fmod(fl.f.angle, 2.0 * kPi);
}

void FlakeSystem::stepFrame(const Wind& wind, double dt) {
  if (!(dt > 0.0 && dt <= 60.0)) bad("dt_frame must be in (0, 60] s, got " + std::to_string(dt));
  const uint64_t frame = counters_.frames;
  std::mutex mutex;
  FlakeCounters total;
  tbb::task_arena arena(params_.threads > 0 ? params_.threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, flakes_.size(), 256),
                      [&](const tbb::blocked_range<size_t>& r) {
                        UnionField f = field();
                        FlakeCounters local;
                        for (size_t i = r.begin(); i != r.end(); ++i) {
                          Rng rng(seed_, kFrameStream + frame, i);
                          advance(flakes_[i], f, wind, dt, rng, local);
                        }
                        std::lock_guard<std::mutex> lock(mutex);
                        total.hits += local.hits;
                        total.left += local.left;
                        total.respawned += local.respawned;
                        total.stalled += local.stalled;
                        total.steps += local.steps;
                      });
  });
  counters_.hits += total.hits;
  counters_.left += total.left;
  counters_.respawned += total.respawned;
  counters_.stalled += total.stalled;
  counters_.steps += total.steps;
  counters_.frames += 1;
  counters_.time += dt;
}

std::vector<double> FlakeSystem::samplePhi(const std::vector<Vec3d>& p) const {
  UnionField f = field();
  std::vector<double> out(p.size());
  for (size_t i = 0; i < p.size(); ++i) out[i] = f.phi(p[i]);
  return out;
}

std::array<double, 4> FlakeSystem::orientation(size_t i) const {
  const Flake& fl = flakes_.at(i);
  const double h = 0.5 * fl.f.angle;
  const double s = std::sin(h);
  return {std::cos(h), fl.axis.x() * s, fl.axis.y() * s, fl.axis.z() * s};
}

}  // namespace snow
