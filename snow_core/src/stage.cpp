// One stage of snowfall (Hinks 2006 §3.3-§3.5, docs/design.md): emit packages, advect them in
// parallel against a frozen level set, resolve their collisions in a fixed order, update the
// snow level sets locally every updateEvery valid collisions, until every package settled.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>

#include "snow_core/deposit.h"
#include "snow_core/erosion.h"
#include "snow_core/level_set_update.h"
#include "snow_core/motion.h"
#include "snow_core/physics.h"
#include "snow_core/scene.h"
#include "snow_core/scour.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

/// A snow package (flying) or slide package (sliding).
struct Package {
  Flyer f;
  Rng rng;
  double volume = 0, radius = 0;
  uint32_t id = 0;
  int generation = 0;
  bool sliding = false;
  bool saltating = false;  // sliding, driven by the wind instead of gravity (scour.h)
  bool settled = false;    // saltation ended here: this spot's landing was tested
  bool saltated = false;   // has saltated since it was emitted
  bool stopped = false;    // its saltation was stopped (it settles like any package now)
  int steps = 0;
  Vec3d anchor{0.0};  // position kTrapSteps steps ago
};
constexpr int kTrapSteps = 400;
// The repose relaxation starts where the central-difference normal reads steeper than the angle
// of repose by more than its scatter on a resolved face (an exact cone reads +0.4..+1.8 deg,
// test_core_scene), and cuts down to the angle of repose itself.
constexpr double kAvalancheTriggerRad = 2.5 * kPi / 180.0;

enum class EventKind { kLeft, kDiscard, kDeposit, kSplit, kPack };

/// What a package's advance ended with; resolved sequentially in batch order.
struct Event {
  EventKind kind = EventKind::kDiscard;
  CollisionVerdict verdict = CollisionVerdict::kUnstable;
  Deposit deposit;  // kDeposit
  Vec3d impact{0.0}, normal{0.0, 0.0, 1.0};
  bool released = false;
  uint32_t hops = 0;        // landings in a scour zone that saltated on
  uint32_t landings = 0;    // landings tested against the scour zones
  uint32_t stops = 0;       // saltation stopped where it got nowhere
  std::vector<Vec3d> path;  // slide positions (trace only)
};

}  // namespace

/// The stage loop; friend of Scene.
class StageRunner {
 public:
  StageRunner(Scene& scene, const Wind& wind, const StageParams& p, const ProgressFn& progress,
              bool trace)
      : s_(scene), wind_(wind), p_(p), progress_(progress), trace_(trace) {}

  StageStats run();

 private:
  void emit(Package& pk, uint32_t id);
  void advance(Package& pk, UnionField& field, Event& ev) const;
  bool snap(UnionField& field, Vec3d& x) const;
  bool escape(UnionField& field, Vec3d& x) const;
  bool trapped(Package& pk, Event& ev) const;
  bool saltate(Package& pk, const Vec3d& at, Event& ev) const;
  bool saltationStep(Package& pk, const Vec3d& n) const;
  void resolve(Package& pk, Event& ev);
  void spawnSlides(double volume, const Vec3d& impact, const Vec3d& n, double x1, int generation,
                   bool stopped = false);
  void flush();
  void avalanche();
  void poolCrumb(double volume, const Vec3d& at, const Vec3d& n, double x1, int generation);
  void pack(double volume, const Vec3d& at);
  bool inDomain(const Vec3d& x) const {
    for (int a = 0; a < 3; ++a)
      if (!(x[a] >= lo_[a] && x[a] <= hi_[a])) return false;
    return true;
  }
  void report(bool force);
  void recordDiscard(const Vec3d& x, double volume) {
    if (!trace_) return;
    s_.trace_.discards.push_back(x);
    s_.trace_.discardVolumes.push_back(volume);
  }

  Scene& s_;
  const Wind& wind_;
  const StageParams& p_;
  const ProgressFn& progress_;
  bool trace_;

  MotionModel model_;
  CollisionSettings flying_, slidingSet_;
  double beta_ = 0, w_ = 0, vPkg_ = 0, vMin_ = 0, smallPool_ = 0, debt_ = 0;
  Vec3d lo_, hi_, down_, smallAt_{0.0}, smallN_{0, 0, 1};
  double spawnOffset_[2] = {0.0, 0.0};
  uint64_t nEmit_ = 0, emitted_ = 0, done_ = 0;
  uint64_t nEntrain_ = 0;  // erosion packages, emitted after the nEmit_ source packages
  std::vector<Package> pk_;
  std::deque<uint32_t> queue_;
  std::vector<Deposit> buffer_;
  std::unique_ptr<LocalLevelSetUpdater> updater_;
  ScourZones scour_;
  std::vector<const FloatGrid*> csnows_, solids_;
  StageStats st_;
  Clock::time_point t0_, lastReport_;
  tbb::task_arena* arena_ = nullptr;
};

void StageRunner::emit(Package& pk, uint32_t id) {
  pk.id = id;
  pk.rng = Rng(p_.seed, p_.stage, id);
  drawFlyerProperties(model_, pk.rng, pk.f);
  // Spawn points follow the R2 low-discrepancy sequence (Roberts 2018) shifted by a random
  // offset per (seed, stage): uniform on the rectangle, and every part of it gets its share of
  // the packages to about one package (independent draws scatter by sqrt(N): 2 % on `flat`).
  const double k = double(emitted_ + 1), g = 1.32471795724474602596;
  const double a = std::fmod(spawnOffset_[0] + k / g, 1.0);
  const double b = std::fmod(spawnOffset_[1] + k / (g * g), 1.0);
  pk.f.x = vec(p_.sourceOrigin) + vec(p_.sourceU) * a + vec(p_.sourceV) * b;
  const bool entrained = emitted_ >= nEmit_;
  if (entrained) pk.f.x = vec(p_.entrainPositions[emitted_ - nEmit_]);
  pk.anchor = pk.f.x;
  // Enter at equilibrium with the local wind: falling at terminal speed.
  pk.f.u = wind_.velocity(pk.f.x) + down_ * model_.terminalSpeed(pk.f.uMax);
  pk.volume = st_.emitted > 0 ? p_.volume / double(nEmit_) : 0.0;
  if (entrained) pk.volume = p_.entrainVolumes[emitted_ - nEmit_];
  pk.radius = p_.packageRadius;
}

bool StageRunner::snap(UnionField& field, Vec3d& x) const {
  // eq. 3.14 with its phi: x <- x - c phi grad/|grad|, c = 1.1 inside, 0.9 outside.
  for (int it = 0; it < 2; ++it) {
    const double phi = field.phi(x);
    const Vec3d g = field.grad(x);
    const double gl = g.length();
    if (gl < 0.2) return false;
    x -= g * ((phi < 0.0 ? 1.1 : 0.9) * phi / gl);
  }
  return true;
}

bool StageRunner::escape(UnionField& field, Vec3d& x) const {
  // Inside a feature thinner than the gradient stencil (a one-voxel plate) the gradient
  // vanishes and snap() cannot find the interface: climb phi over the 26 neighbours instead.
  const double dx = s_.dx_;
  for (int it = 0; it < 16; ++it) {
    const double here = field.phi(x);
    if (here > 0.0) return true;
    Vec3d best = x;
    double bestPhi = here;
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j)
        for (int k = -1; k <= 1; ++k) {
          if (i == 0 && j == 0 && k == 0) continue;
          const Vec3d y = x + Vec3d(i, j, k) * (0.5 * dx);
          const double v = field.phi(y);
          if (v > bestPhi) bestPhi = v, best = y;
        }
    if (best == x) return false;
    x = best;
  }
  return field.phi(x) > 0.0;
}

bool StageRunner::trapped(Package& pk, Event& ev) const {
  // Held in a pocket or pit narrower than any stable shape it could leave there: it gets
  // nowhere, so it packs where it is (a free package moves metres in kTrapSteps steps).
  if (pk.steps % kTrapSteps != 0) return false;
  const double dx = s_.dx_;
  // A saltating package moves a voxel a step: one that got less than a quarter of that far
  // circles (round a spot where the surface winds spiral) or shuttles.
  const bool saltating = pk.saltated && !pk.stopped;
  const double held = saltating ? 0.25 * kTrapSteps * dx : 2.0 * dx;
  if (pk.steps > 0 && (pk.f.x - pk.anchor).length() < held) {
    if (saltating) {
      // Saltation that gets nowhere (against a wall it cannot climb, where the surface
      // winds meet): the flux converges, so the snow settles here like any package.
      pk.stopped = true;
      pk.saltating = false;
      pk.anchor = pk.f.x;
      ++ev.stops;
      return false;
    }
    ev.kind = EventKind::kPack;
    ev.impact = pk.f.x;
    return true;
  }
  pk.anchor = pk.f.x;
  return false;
}

bool StageRunner::saltate(Package& pk, const Vec3d& at, Event& ev) const {
  // Where the wind shears the bed (scour.h) only a share of the landing snow settles; the
  // rest saltates on along the surface (saltationStep).
  if (scour_.empty() || pk.stopped) return false;
  const ScourZones::Landing l = scour_.landing(at);
  ++ev.landings;
  if (l.stick >= 1.0 || (l.stick > 0.0 && pk.rng.uniform() < l.stick)) return false;
  pk.f.x = at;
  pk.f.u = Vec3d(0.0);  // this landing was tested: the next is a hop further
  pk.sliding = pk.saltating = pk.saltated = true;
  ++ev.hops;
  return true;
}

bool StageRunner::saltationStep(Package& pk, const Vec3d& n) const {
  // A saltating package moves along the surface with the wind at the saltation speed
  // 2.8 u*t and lands once per hop length (Pomeroy & Gray 1990: lift-off sqrt(1.6) u*, so a
  // hop of 2 sqrt(1.6) u*/g s covers 7.1 u*t u*/g m); each landing settles with the share
  // scour.h gives. Returns false once it settled (it then rests as a slide package would).
  Flyer& f = pk.f;
  const double dx = s_.dx_;
  const ScourZones::Landing l = scour_.landing(f.x);
  const double gravity = model_.gravity.length();
  if (f.u.length() > 0.0) {
    const double hop = std::max(7.1 * p_.scourThreshold * l.uStar / gravity, 1e-4);
    const double landings = dx / hop;  // one step covers one voxel
    const double settle = l.stick >= 1.0 ? 1.0 : 1.0 - std::pow(1.0 - l.stick, landings);
    if (settle >= 1.0 || (settle > 0.0 && pk.rng.uniform() < settle)) {
      pk.saltating = false;
      pk.settled = true;
      f.u = Vec3d(0.0);
      return false;
    }
  }
  Vec3d t = wind_.velocity(f.x);
  t -= n * t.dot(n);
  if (t.length() < 1e-6) t = wind_.direction() - n * wind_.direction().dot(n);
  const double speed = 2.8 * p_.scourThreshold;
  if (t.length() < 1e-6) {  // a wall facing the wind: blown off upward
    pk.saltating = pk.sliding = false;
    f.u = -down_ * saltationLiftOff(l.uStar);
    return true;
  }
  f.u = t.unitSafe() * speed;
  f.x += t.unitSafe() * dx;
  f.t += dx / speed;
  return true;
}

void StageRunner::advance(Package& pk, UnionField& field, Event& ev) const {
  Flyer& f = pk.f;
  const double dx = s_.dx_;
  auto smooth = [&](size_t obj) { return s_.objects_[obj].smoothness; };
  for (;;) {
    if (!pk.sliding) {
      if (++pk.steps > p_.maxFlightSteps) {
        ev.kind = EventKind::kDiscard;
        return;
      }
      if (!inDomain(f.x)) {
        ev.kind = EventKind::kLeft;
        ev.impact = f.x;
        return;
      }
      if (trapped(pk, ev)) return;
      if (field.phi(f.x) < 0.0) {
        // The snow grew around a package in flight: lift it out against gravity, then snap.
        int n = 0;
        while (field.phi(f.x) < -(w_ - dx) && n++ < 100000) f.x -= down_ * dx;
        if (!snap(field, f.x) && !escape(field, f.x)) {
          // Shut in a gap the grid has closed (no way up the distance field): pack it there.
          ev.kind = EventKind::kPack;
          ev.impact = f.x;
          return;
        }
      }
      Vec3d uw = wind_.velocity(f.x);
      const double dt = flightTimeStep(model_, f, uw);
      if (p_.turbulentDispersion) uw = turbulentWind(wind_, uw, f, pk.rng, dt);
      const Vec3d prev = f.x;
      flightStep(model_, f, uw, dt);
      const double phi = field.phi(f.x);
      if (phi >= beta_) continue;
      if (!(phi < 0.0) && !(field.grad(f.x).dot(f.x - prev) < 0.0)) continue;
      Vec3d xc = f.x;
      if (!snap(field, xc)) continue;
      const Vec3d g = field.grad(xc);
      if (g.length() < 0.2) continue;
      const Vec3d n = g.unitSafe();
      if (saltate(pk, xc, ev)) continue;
      const size_t obj = field.nearest(xc);
      CollisionTest ct = testCollision(field, xc, n, pk.volume, pk.radius, smooth(obj), flying_);
      ev.impact = xc;
      ev.normal = n;
      ev.verdict = ct.verdict;
      if (ct.verdict == CollisionVerdict::kValid) {
        ev.kind = EventKind::kDeposit;
        ev.deposit = ct.deposit;
        ev.deposit.object = int(obj);
      } else {
        ev.kind = EventKind::kSplit;
      }
      return;
    }
    // Sliding (eq. 3.11-3.16): stick, test, accelerate along the tangent plane.
    if (++pk.steps > p_.maxSlideSteps) {
      ev.kind = EventKind::kDiscard;
      return;
    }
    if (!inDomain(f.x)) {
      ev.kind = EventKind::kLeft;
      ev.impact = f.x;
      return;
    }
    const bool stuck = field.phi(f.x) < beta_ && snap(field, f.x);
    const Vec3d g = field.grad(f.x);
    if (!stuck || g.length() < 0.2) {  // dropped away from the surface: fly again
      if (pk.saltating) f.u -= down_ * saltationLiftOff(scour_.landing(f.x).uStar);
      pk.sliding = pk.saltating = pk.settled = false;
      ev.released = true;
      continue;
    }
    const Vec3d n = g.unitSafe();
    if (trace_) ev.path.push_back(f.x);
    if (trapped(pk, ev)) return;
    if (n.dot(down_) > 0.0) {  // the surface faces down: release (docs/design.md)
      pk.sliding = pk.saltating = pk.settled = false;
      ev.released = true;
      continue;
    }
    if (pk.saltating && saltationStep(pk, n)) continue;
    const size_t obj = field.nearest(f.x);
    CollisionTest ct = testCollision(field, f.x, n, pk.volume, pk.radius, smooth(obj), slidingSet_);
    // A slide package coming to rest where the wind shears the bed saltates on too.
    if (ct.verdict == CollisionVerdict::kValid && !pk.settled && saltate(pk, f.x, ev)) continue;
    const Vec3d gv = model_.gravity;
    const Vec3d a = (gv - n * gv.dot(n)) * p_.slideAcceleration;  // eq. 3.11-3.13
    // Saltation that ended where the snow cannot rest: on a windward slope (downhill is upwind)
    // it climbs on; elsewhere it slides down by gravity to a rest, as on a dune's lee face,
    // without a new landing test (its landing settled already; sliding back down a windward
    // face and testing again would loop).
    if (pk.settled && !pk.stopped && ct.verdict != CollisionVerdict::kValid &&
        a.dot(wind_.velocity(f.x)) < 0.0) {
      pk.settled = false;
      pk.saltating = true;
      continue;
    }
    if (ct.verdict == CollisionVerdict::kValid) {
      pk.settled = false;
      ev.kind = EventKind::kDeposit;
      ev.verdict = ct.verdict;
      ev.deposit = ct.deposit;
      ev.deposit.object = int(obj);
      ev.impact = f.x;
      ev.normal = n;
      return;
    }
    f.u -= n * f.u.dot(n);  // stay on the tangent plane
    const double us = f.u.length(), al = a.length();
    // At most one voxel per step (eq. 3.15 solved for the distance dx), at most 0.1 s.
    const double den = us + std::sqrt(us * us + 2.0 * al * dx);
    const double dt = den > 20.0 * dx ? 2.0 * dx / den : 0.1;
    f.x += f.u * dt + a * (0.5 * dt * dt);  // eq. 3.15
    f.u += a * dt;                          // eq. 3.16
    f.t += dt;
  }
}

void StageRunner::spawnSlides(double volume, const Vec3d& impact, const Vec3d& n, double x1,
                              int generation, bool stopped) {
  if (volume <= 0.0) return;
  if (generation > p_.maxGenerations) {
    pack(volume, impact);
    return;
  }
  // Split into slideSplit packages no smaller than minSlideRadius; a rest smaller than one
  // minimum package still travels as one, carrying less volume (no volume is dropped).
  const int count = int(std::clamp(std::floor(volume / vMin_), 1.0, double(p_.slideSplit)));
  const double v = volume / count;
  const double r = std::max(p_.minSlideRadius, std::cbrt(3.0 * v / (4.0 * kPi)));
  Vec3d e1, e2;
  planeBasis(n, e1, e2);
  for (int c = 0; c < count; ++c) {
    const uint32_t id = uint32_t(pk_.size());
    pk_.emplace_back();
    Package& pk = pk_.back();
    pk.id = id;
    pk.rng = Rng(p_.seed, p_.stage, id);
    drawFlyerProperties(model_, pk.rng, pk.f);
    const double ang = pk.rng.uniform(0.0, 2.0 * kPi);
    // On the collision plane at distance x1 from the impact (§3.5.2), half a voxel out.
    pk.f.x = impact + (e1 * std::cos(ang) + e2 * std::sin(ang)) * x1 + n * (0.5 * s_.dx_);
    pk.anchor = pk.f.x;
    pk.f.u = Vec3d(0.0);
    pk.volume = v;
    pk.radius = r;
    pk.generation = generation;
    pk.sliding = true;
    pk.saltated = pk.stopped = stopped;  // the rest of a stopped saltation stays put
    queue_.push_back(id);
    ++st_.slidePackages;
  }
}

void StageRunner::pack(double volume, const Vec3d& at) {
  // Squeezed into a gap the grid cannot resolve (where a sphere rests on the ground), the rest
  // settles where it stopped as the f_c shape flat ground would hold (axis up, flanks at
  // 90 deg - theta_AOR), grown until the level set gains its volume.
  UnionField field(csnows_, s_.dx_);
  Deposit d;
  d.impact = d.base = at;
  d.normal = -down_;
  d.radius = p_.packageRadius;
  d.height = p_.packageRadius * std::tan(0.5 * kPi - flying_.thetaAorRad);
  d.object = int(field.nearest(at));
  d.smoothness = s_.objects_[size_t(d.object)].smoothness;
  d.volume = volume;
  const double gain = updater_->pack(d);
  const double dr = updater_->renormalize();
  st_.deposited += gain + dr;
  st_.packed += gain + dr;
  ++st_.packedPackages;
  if (trace_) {
    s_.trace_.packs.push_back(at);
    s_.trace_.packVolumes.push_back(gain + dr);
  }
  double rest = volume - gain - dr - debt_;
  debt_ = rest < 0.0 ? -rest : 0.0;
  if (rest > 0.0) smallPool_ += rest;  // re-emitted with the crumbs; never dropped
}

void StageRunner::resolve(Package& pk, Event& ev) {
  if (ev.released) ++st_.released;
  st_.hops += ev.hops;
  st_.scourLandings += ev.landings;
  st_.saltationStops += ev.stops;
  if (trace_)
    for (const Vec3d& x : ev.path) {
      s_.trace_.slidePaths.push_back(x);
      s_.trace_.slidePathIds.push_back(pk.id);
    }
  switch (ev.kind) {
    case EventKind::kLeft:
      st_.left += pk.volume;
      ++done_;
      if (trace_) s_.trace_.left.push_back(ev.impact);
      break;
    case EventKind::kDiscard:
      recordDiscard(pk.f.x, pk.volume);
      st_.discarded += pk.volume;
      ++st_.discardedPackages;
      ++st_.discardedSteps;
      ++done_;
      break;
    case EventKind::kPack:
      ++done_;
      pack(pk.volume, ev.impact);
      break;
    case EventKind::kDeposit:
      ev.deposit.package = pk.id;
      ev.deposit.generation = pk.generation;
      buffer_.push_back(ev.deposit);
      ++st_.collisions;
      ++done_;
      break;
    case EventKind::kSplit:
      if (ev.verdict == CollisionVerdict::kCancelled)
        ++st_.cancelled;
      else
        ++st_.unstable;
      ++done_;
      spawnSlides(pk.volume, ev.impact, ev.normal, pk.radius, pk.generation + 1, pk.stopped);
      break;
  }
}

void StageRunner::flush() {
  if (buffer_.empty()) return;
  UpdateRecord rec;
  const auto t0 = Clock::now();
  const size_t written0 = updater_->writtenVoxels();
  std::vector<double> rest(buffer_.size());
  double gained = 0.0;
  for (size_t i = 0; i < buffer_.size(); ++i) {
    const double g = updater_->apply(buffer_[i]);
    gained += g;
    rest[i] = buffer_[i].volume - g;
    if (trace_) {
      s_.trace_.deposits.push_back(buffer_[i].impact);
      s_.trace_.depositVolumes.push_back(g);
    }
  }
  rec.writeSeconds = since(t0);
  const auto t1 = Clock::now();
  const double dr = updater_->renormalize();
  rec.renormSeconds = since(t1);
  gained += dr;
  st_.deposited += gained;
  // Exact bookkeeping: what the level set did not gain goes back out as slide packages.
  // Over-gains (discretisation) and the renormalisation change are taken off the rests.
  double pos = 0.0, neg = 0.0;
  for (double r : rest) (r > 0.0 ? pos : neg) += r;
  double avail = pos + neg - dr - debt_;
  double scale = 0.0;
  if (avail >= 0.0) {
    scale = pos > 0.0 ? avail / pos : 0.0;
    debt_ = 0.0;
  } else {
    debt_ = -avail;
  }
  for (size_t i = 0; i < buffer_.size(); ++i) {
    if (rest[i] <= 0.0) continue;
    const double v = rest[i] * scale;
    const Deposit& d = buffer_[i];
    if (v < 0.05 * vMin_) {  // discretisation crumbs: pool them
      poolCrumb(v, d.impact, d.normal, d.radius, d.generation + 1);
      continue;
    }
    spawnSlides(v, d.impact, d.normal, d.radius, d.generation + 1, pk_[d.package].stopped);
  }
  if (p_.avalancheDepth > 0.0) avalanche();
  rec.collisions = buffer_.size();
  rec.writtenVoxels = updater_->writtenVoxels() - written0;
  rec.renormalizedVoxels = updater_->renormalizedVoxels();
  rec.packagesSoFar = st_.packages;
  rec.gained = gained;
  s_.updateLog_.push_back(rec);
  st_.updateSeconds += rec.writeSeconds + rec.renormSeconds;
  ++st_.updates;
  buffer_.clear();
}

void StageRunner::avalanche() {
  // Where the update left the snow steeper than the angle of repose, the snow above the repose
  // slope comes down (thesis §3.4.2's slide packages carry it): the level set loses it, the
  // packages take exactly that volume, so the bookkeeping stays closed.
  const double alpha = 0.5 * kPi - flying_.thetaAorRad, x1 = p_.packageRadius;
  std::vector<LocalLevelSetUpdater::Removal> removals;
  arena_->execute([&] {
    removals = updater_->relax(solids_, down_, alpha, kAvalancheTriggerRad, p_.avalancheDepth * x1,
                               2.0 * x1);
  });
  for (const auto& r : removals) {
    st_.deposited -= r.volume;
    st_.avalanched += r.volume;
    ++st_.avalanches;
    if (trace_) {
      s_.trace_.avalanches.push_back(r.at);
      s_.trace_.avalancheVolumes.push_back(r.volume);
    }
    // Less than a minimum slide package: pooled with the rests' crumbs, which go out as one
    // package once they make a quarter of one (a package per crumb would carry a shape the grid
    // cannot hold, re-emitted generation after generation until it is packed).
    if (r.volume < vMin_)
      poolCrumb(r.volume, r.at, r.normal, x1, 1);
    else
      spawnSlides(r.volume, r.at, r.normal, x1, 1);
  }
}

void StageRunner::poolCrumb(double volume, const Vec3d& at, const Vec3d& n, double x1,
                            int generation) {
  // Crumbs go out as one slide package once they make a quarter of a minimum one.
  smallPool_ += volume;
  smallAt_ = at;
  smallN_ = n;
  if (smallPool_ >= 0.25 * vMin_) {
    spawnSlides(smallPool_, smallAt_, smallN_, x1, generation);
    smallPool_ = 0.0;
  }
}

void StageRunner::report(bool force) {
  if (!progress_) return;
  if (!force && since(lastReport_) < 0.5) return;
  lastReport_ = Clock::now();
  Progress pr;
  pr.packagesDone = done_;
  pr.packagesTotal = nEmit_ + nEntrain_;
  pr.packagesEmitted = emitted_;
  pr.slidePackages = st_.slidePackages;
  pr.collisions = st_.collisions;
  pr.updates = st_.updates;
  pr.deposited = st_.deposited;
  pr.seconds = since(t0_);
  if (!progress_(pr)) throw Interrupted("run_stage interrupted");
}

StageStats StageRunner::run() {
  t0_ = lastReport_ = Clock::now();
  const double dx = s_.dx_;
  p_.validate(dx);
  if (s_.objects_.empty()) throw std::invalid_argument("run_stage: the scene has no objects");
  w_ = s_.halfWidth_ * dx;
  beta_ = (s_.halfWidth_ - 1.0) * dx;
  model_ =
      MotionModel::make(p_.temperature, vec(p_.gravity), p_.airDensity, beta_, p_.liftRadiusMax);
  down_ = model_.gravity.unitSafe();
  const double aor = thetaAorDeg(p_.temperature);
  st_.thetaAorDeg = aor;
  flying_.thetaAorRad = slidingSet_.thetaAorRad = aor * kPi / 180.0;
  flying_.gravity = slidingSet_.gravity = model_.gravity;
  slidingSet_.minFraction = p_.slideDepositFraction;
  vPkg_ = 4.0 / 3.0 * kPi * std::pow(p_.packageRadius, 3);
  vMin_ = 4.0 / 3.0 * kPi * std::pow(p_.minSlideRadius, 3);
  nEmit_ = p_.volume > 0.0 ? uint64_t(std::ceil(p_.volume / vPkg_ - 1e-9)) : 0;
  Rng offsets(p_.seed, p_.stage, ~uint64_t(0));  // a stream no package id reaches
  spawnOffset_[0] = offsets.uniform();
  spawnOffset_[1] = offsets.uniform();
  if (nEmit_ > 50000000) throw std::invalid_argument("run_stage: more than 5e7 packages");
  st_.emitted = nEmit_ > 0 ? p_.volume : 0.0;
  st_.eroded = validateEntrainment(p_);
  nEntrain_ = p_.entrainPositions.size();
  scour_ = ScourZones(p_.scourPoints, p_.scourSizes, p_.scourUStar, p_.scourThreshold,
                      scourLaw(p_.scourLaw));
  if (p_.domainMin) {
    lo_ = vec(*p_.domainMin);
    hi_ = vec(*p_.domainMax);
  } else {
    Vec3d a, b;
    s_.bounds(a, b);
    const Vec3d o = vec(p_.sourceOrigin), u = vec(p_.sourceU), v = vec(p_.sourceV);
    for (const Vec3d& c : {o, o + u, o + v, o + u + v}) {
      a = openvdb::math::minComponent(a, c);
      b = openvdb::math::maxComponent(b, c);
    }
    const Vec3d pad(0.5 + 2.0 * p_.liftRadiusMax + 2.0 * w_);
    lo_ = a - pad;
    hi_ = b + pad;
  }
  s_.trace_.clear();
  s_.updateLog_.clear();
  const double before = s_.snowVolume();
  std::vector<FloatGrid*> snows;
  std::vector<const FloatGrid*>& csnows = csnows_;
  for (auto& o : s_.objects_) {
    snows.push_back(o.snow.get());
    csnows.push_back(o.snow.get());
    solids_.push_back(o.solid.get());
  }
  updater_ = std::make_unique<LocalLevelSetUpdater>(snows, dx, s_.halfWidth_);
  updater_->trackForRelax(p_.avalancheDepth > 0.0);
  pk_.reserve(size_t(std::min<uint64_t>(nEmit_ * 2 + 16, 1 << 24)));

  const int threads = p_.threads > 0 ? p_.threads : tbb::task_arena::automatic;
  tbb::task_arena arena(threads);
  arena_ = &arena;
  const size_t batchSize = size_t(p_.updateEvery);
  std::vector<uint32_t> batch;
  std::vector<Event> events;
  while (true) {
    batch.clear();
    while (batch.size() < batchSize && !queue_.empty()) {
      batch.push_back(queue_.front());
      queue_.pop_front();
    }
    while (batch.size() < batchSize && emitted_ < nEmit_ + nEntrain_) {
      const uint32_t id = uint32_t(pk_.size());
      pk_.emplace_back();
      emit(pk_.back(), id);
      ++emitted_;
      ++st_.packages;
      batch.push_back(id);
    }
    if (batch.empty()) {
      flush();
      if (!queue_.empty()) continue;
      if (smallPool_ > 0.0) {
        if (smallPool_ >= 1e-3 * vMin_)
          spawnSlides(smallPool_, smallAt_, smallN_, p_.minSlideRadius, 1);
        else
          st_.discarded += smallPool_;
        smallPool_ = 0.0;
        if (!queue_.empty()) continue;
      }
      break;
    }
    events.assign(batch.size(), Event());
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(0, batch.size(), 4),
                        [&](const tbb::blocked_range<size_t>& r) {
                          UnionField field(csnows, dx);
                          for (size_t i = r.begin(); i < r.end(); ++i)
                            advance(pk_[batch[i]], field, events[i]);
                        });
    });
    for (size_t i = 0; i < batch.size(); ++i) resolve(pk_[batch[i]], events[i]);
    if (buffer_.size() >= batchSize) flush();
    report(false);
  }
  // A remaining over-gain debt is volume the grid created: book it against discarded.
  st_.discarded -= debt_;
  st_.inFlight = st_.sliding = 0.0;
  st_.levelSet = s_.snowVolume() - before;
  st_.maxSlopeDeg = s_.maxSlopeDeg();
  st_.voxels = s_.voxelCount();
  st_.seconds = since(t0_);
  report(true);
  return st_;
}

StageStats Scene::runStage(const Wind& wind, const StageParams& params, const ProgressFn& progress,
                           bool trace) {
  StageRunner runner(*this, wind, params, progress, trace);
  return runner.run();
}

}  // namespace snow
