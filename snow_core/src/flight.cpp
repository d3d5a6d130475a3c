// Flight and slides of a stage's packages against the frozen snow level sets. See flight.h.
#include "snow_core/flight.h"

#include <cmath>
#include <stdexcept>

#include "snow_core/physics.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;
Vec3d vec(const std::array<double, 3>& a) { return Vec3d(a[0], a[1], a[2]); }

/// Object @a obj's own unit normal at @a x, read where no other object hides its snow; the
/// collision's normal @a n where that gradient is too weak to give one (as for a collision).
Vec3d objectNormal(UnionField& field, size_t obj, const Vec3d& x, const Vec3d& n) {
  if (field.size() < 2) return n;
  const Vec3d g = field.visibleGrad(obj, x);
  return g.length() >= 0.2 ? g.unitSafe() : n;
}
}  // namespace

PackageMover::PackageMover(const StageParams& p, const Wind& wind,
                           const std::vector<double>& smoothness, double voxelSize,
                           double halfWidth, bool trace)
    : p_(p),
      wind_(wind),
      smoothness_(smoothness),
      dx_(voxelSize),
      w_(halfWidth * voxelSize),
      beta_((halfWidth - 1.0) * voxelSize),
      trace_(trace) {
  model_ = MotionModel::make(p.temperature, vec(p.gravity), p.airDensity, beta_, p.liftRadiusMax);
  down_ = model_.gravity.unitSafe();
  flying_.thetaAorRad = sliding_.thetaAorRad = thetaAorDeg(p.temperature) * kPi / 180.0;
  flying_.gravity = sliding_.gravity = model_.gravity;
  sliding_.minFraction = p.slideDepositFraction;
  flying_.layer = sliding_.layer = p.flux();
}

bool PackageMover::snap(UnionField& field, Vec3d& x) const {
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

bool PackageMover::crossing(UnionField& field, const Vec3d& from, Vec3d& x) const {
  // Eq. 3.18 bounds a step by 0.9 * 2 beta because a step starts at phi >= beta (nearer, it
  // collides) and so ends where the band still gives a normal. A step from nearer (a package
  // lifted back onto the surface starts at phi = 0) can end beyond the band, inside a solid
  // thicker than it, where snap() finds no normal: lifted again, it stepped through again
  // until its step limit. Where the step went in is found by bisection instead.
  if (!(field.phi(from) >= 0.0)) return false;
  Vec3d out = from, in = x;
  for (int it = 0; it < 30 && (out - in).length() > 1e-3 * dx_; ++it) {
    const Vec3d mid = 0.5 * (out + in);
    (field.phi(mid) < 0.0 ? in : out) = mid;
  }
  x = out;
  return true;
}

bool PackageMover::escape(UnionField& field, Vec3d& x) const {
  // Inside a feature thinner than the gradient stencil (a one-voxel plate) the gradient
  // vanishes and snap() cannot find the interface: climb phi over the 26 neighbours instead.
  for (int it = 0; it < 16; ++it) {
    const double here = field.phi(x);
    if (here > 0.0) return true;
    Vec3d best = x;
    double bestPhi = here;
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j)
        for (int k = -1; k <= 1; ++k) {
          if (i == 0 && j == 0 && k == 0) continue;
          const Vec3d y = x + Vec3d(i, j, k) * (0.5 * dx_);
          const double v = field.phi(y);
          if (v > bestPhi) bestPhi = v, best = y;
        }
    if (best == x) return false;
    x = best;
  }
  return field.phi(x) > 0.0;
}

bool PackageMover::outOfBounds(Package& pk, int maxSteps, Event& ev) const {
  // Past its step limit (it never settles: discarded and booked) or out of the domain.
  if (++pk.steps > maxSteps) {
    ev.kind = EventKind::kDiscard;
    return true;
  }
  if (!inDomain(pk.f.x)) {
    ev.kind = EventKind::kLeft;
    ev.impact = pk.f.x;
    return true;
  }
  return false;
}

bool PackageMover::trapped(Package& pk, Event& ev) const {
  // Held in a pocket or pit narrower than any stable shape it could leave there: it gets
  // nowhere, so it packs where it is (a free package moves metres in kTrapSteps steps).
  if (pk.steps % kTrapSteps != 0) return false;
  // A saltating package moves a voxel a step: one that got less than a quarter of that far
  // circles (round a spot where the surface winds spiral) or shuttles.
  const bool saltating = pk.saltation == SaltationHistory::kSaltated;
  const double held = saltating ? 0.25 * kTrapSteps * dx_ : 2.0 * dx_;
  if (pk.steps > 0 && (pk.f.x - pk.anchor).length() < held) {
    if (saltating) {
      // Saltation that gets nowhere (against a wall it cannot climb, where the surface
      // winds meet): the flux converges, so the snow settles here like any package.
      pk.saltation = SaltationHistory::kStopped;
      if (pk.mode == PackageMode::kSaltating) pk.mode = PackageMode::kSliding;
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

void PackageMover::advance(Package& pk, UnionField& field, Event& ev) const {
  PhiAt last;
  for (;;) {
    const bool ended = pk.flying() ? fly(pk, field, last, ev) : slide(pk, field, ev);
    if (ended) return;
  }
}

bool PackageMover::fly(Package& pk, UnionField& field, PhiAt& last, Event& ev) const {
  Flyer& f = pk.f;
  if (outOfBounds(pk, p_.maxFlightSteps, ev) || trapped(pk, ev)) return true;
  const double here = last.valid && last.x == f.x ? last.phi : field.phi(f.x);
  if (here < 0.0) {
    // The snow grew around a package in flight: lift it out against gravity, then snap.
    int n = 0;
    while (field.phi(f.x) < -(w_ - dx_) && n++ < 100000) f.x -= down_ * dx_;
    if (!snap(field, f.x) && !escape(field, f.x)) {
      // Shut in a gap the grid has closed (no way up the distance field): pack it there.
      ev.kind = EventKind::kPack;
      ev.impact = f.x;
      return true;
    }
  }
  Vec3d uw = wind_.velocity(f.x);
  const double dt = flightTimeStep(model_, f, uw);
  if (p_.turbulentDispersion) uw = turbulentWind(wind_, uw, f, pk.rng, dt);
  const Vec3d prev = f.x;
  flightStep(model_, f, uw, dt);
  const double phi = field.phi(f.x);
  last = PhiAt{f.x, phi, true};
  if (phi >= beta_) return false;
  if (!(phi < 0.0) && !(field.grad(f.x).dot(f.x - prev) < 0.0)) return false;
  Vec3d xc = f.x;
  if (!snap(field, xc) && !(phi < 0.0 && crossing(field, prev, xc) && snap(field, xc)))
    return false;
  const Vec3d g = field.grad(xc);
  if (g.length() < 0.2) return false;
  const Vec3d n = g.unitSafe();
  if (saltation_.land(pk, xc, ev)) return false;
  const size_t obj = field.nearest(xc);
  CollisionTest ct = testCollision(field, xc, n, pk.volume, pk.radius, smoothness_[obj], flying_);
  ev.impact = xc;
  ev.normal = n;
  ev.verdict = ct.verdict;
  if (ct.verdict == CollisionVerdict::kValid) {
    ev.kind = EventKind::kDeposit;
    ev.deposit = ct.deposit;
    ev.deposit.object = int(obj);
    if (p_.flux()) ev.objectNormal = objectNormal(field, obj, xc, n);
  } else {
    ev.kind = EventKind::kSplit;
  }
  return true;
}

bool PackageMover::slide(Package& pk, UnionField& field, Event& ev) const {
  // Sliding (eq. 3.11-3.16): stick, test, accelerate along the tangent plane.
  Flyer& f = pk.f;
  if (outOfBounds(pk, p_.maxSlideSteps, ev)) return true;
  const bool stuck = field.phi(f.x) < beta_ && snap(field, f.x);
  const Vec3d g = field.grad(f.x);
  if (!stuck || g.length() < 0.2) {  // dropped away from the surface: fly again
    if (pk.mode == PackageMode::kSaltating) f.u -= down_ * saltation_.liftOff(f.x);
    release(pk, ev);
    return false;
  }
  const Vec3d n = g.unitSafe();
  if (trace_) ev.path.push_back(f.x);
  if (trapped(pk, ev)) return true;
  if (n.dot(down_) > 0.0) {  // the surface faces down: nothing holds it there
    release(pk, ev);
    return false;
  }
  if (pk.mode == PackageMode::kSaltating && saltation_.step(pk, n)) return false;
  const size_t obj = field.nearest(f.x);
  CollisionTest ct = testCollision(field, f.x, n, pk.volume, pk.radius, smoothness_[obj], sliding_);
  const bool valid = ct.verdict == CollisionVerdict::kValid;
  // A slide package coming to rest where the wind shears the bed saltates on too.
  if (valid && pk.mode != PackageMode::kSettling && saltation_.land(pk, f.x, ev)) return false;
  const Vec3d gv = model_.gravity;
  const Vec3d a = (gv - n * gv.dot(n)) * p_.slideAcceleration;  // eq. 3.11-3.13
  // Saltation that ended where the snow cannot rest: on a windward slope (downhill is upwind)
  // it climbs on; elsewhere it slides down by gravity to a rest, as on a dune's lee face,
  // without a new landing test (its landing settled already; sliding back down a windward
  // face and testing again would loop).
  if (pk.mode == PackageMode::kSettling && !pk.stopped() && !valid &&
      a.dot(wind_.velocity(f.x)) < 0.0) {
    pk.mode = PackageMode::kSaltating;
    return false;
  }
  if (valid) {
    pk.mode = PackageMode::kSliding;
    ev.kind = EventKind::kDeposit;
    ev.verdict = ct.verdict;
    ev.deposit = ct.deposit;
    ev.deposit.object = int(obj);
    ev.impact = f.x;
    ev.normal = n;
    if (p_.flux()) ev.objectNormal = objectNormal(field, obj, f.x, n);
    return true;
  }
  f.u -= n * f.u.dot(n);  // stay on the tangent plane
  const double us = f.u.length(), al = a.length();
  // At most one voxel per step (eq. 3.15 solved for the distance dx), at most 0.1 s.
  const double den = us + std::sqrt(us * us + 2.0 * al * dx_);
  const double dt = den > 20.0 * dx_ ? 2.0 * dx_ / den : 0.1;
  f.x += f.u * dt + a * (0.5 * dt * dt);  // eq. 3.15
  f.u += a * dt;                          // eq. 3.16
  f.t += dt;
  return false;
}

Trajectory simulatePackage(const Wind& wind, const StageParams& params, const Vec3d& position,
                           double duration, double voxelSize, double halfWidth,
                           std::optional<double> uMax, std::optional<Vec3d> velocity) {
  auto bad = [](const char* what) { throw std::invalid_argument(what); };
  params.validate(0.0);
  if (!(duration > 0.0) || !std::isfinite(duration) || duration > 1e5)
    bad("duration must be in (0, 1e5] s");
  if (!(voxelSize > 0.0) || !(halfWidth >= 2.0)) bad("voxel_size > 0 and half_width >= 2 needed");
  MotionModel model = MotionModel::make(params.temperature, vec(params.gravity), params.airDensity,
                                        (halfWidth - 1.0) * voxelSize, params.liftRadiusMax);
  Rng rng(params.seed, params.stage, 0);
  Flyer f;
  drawFlyerProperties(model, rng, f);
  if (uMax) {
    if (!(*uMax > 0.0)) bad("u_max must be > 0");
    f.uMax = *uMax;
  }
  f.x = position;
  if (velocity) f.u = *velocity;
  Trajectory out;
  out.uMax = f.uMax;
  out.terminalSpeed = model.terminalSpeed(f.uMax);
  out.t.push_back(0.0);
  out.x.push_back(f.x);
  out.v.push_back(f.u);
  while (f.t < duration && out.t.size() < 10000000) {
    Vec3d uw = wind.velocity(f.x);
    double dt = flightTimeStep(model, f, uw);
    if (params.turbulentDispersion) uw = turbulentWind(wind, uw, f, rng, dt);
    flightStep(model, f, uw, dt);
    out.t.push_back(f.t);
    out.x.push_back(f.x);
    out.v.push_back(f.u);
  }
  return out;
}

}  // namespace snow
