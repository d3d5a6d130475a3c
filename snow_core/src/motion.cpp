#include "snow_core/motion.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "snow_core/physics.h"

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;

// Orthonormal pair spanning the plane normal to gravity (z up: e1 = x, e2 = y).
void liftPlane(const Vec3d& g, Vec3d& e1, Vec3d& e2) {
  const Vec3d down = g.unitSafe();
  const Vec3d ref = std::fabs(down.x()) < 0.9 ? Vec3d(1, 0, 0) : Vec3d(0, 1, 0);
  e1 = (ref - down * ref.dot(down)).unitSafe();
  e2 = (-down).cross(e1);
}
}  // namespace

MotionModel MotionModel::make(double temperatureC, const Vec3d& gravity, double airDensity,
                              double beta, double liftRadiusMax) {
  MotionModel m;
  m.gravity = gravity;
  m.airDensity = airDensity;
  m.snowDensity = flakeDensity(temperatureC);
  m.dry = isDrySnow(temperatureC);
  m.maxDistance = 0.9 * 2.0 * beta;
  m.liftRadiusMax = liftRadiusMax;
  if (!(gravity.length() > 0.0)) throw std::invalid_argument("gravity must be a non-zero vector");
  if (!(airDensity >= 0.0) || airDensity >= m.snowDensity)
    throw std::invalid_argument(
        "air_density must be in [0, rho_snow = " + std::to_string(m.snowDensity) + ") kg/m^3");
  if (!(beta > 0.0)) throw std::invalid_argument("beta (band width) must be > 0");
  return m;
}

double MotionModel::terminalSpeed(double uMax) const { return uMax * std::sqrt(buoyancyFactor()); }

void drawFlyerProperties(const MotionModel& model, Rng& rng, Flyer& f) {
  f.uMax = model.dry ? rng.uniform(0.5, 1.5) : rng.uniform(1.0, 2.0);
  f.liftR = rng.uniform(0.0, model.liftRadiusMax);
  f.omega = rng.uniform(kPi / 4.0, kPi / 3.0);
  f.phase = rng.uniform(0.0, 2.0 * kPi);
}

Vec3d liftVelocity(const MotionModel& model, const Flyer& f, const Vec3d& uWind) {
  if (f.liftR <= 0.0) return Vec3d(0.0);
  const double rel = (uWind - f.u).length();
  const double speed = f.u.length();
  const double cVel = speed > rel ? rel / speed : (rel > 0.0 ? 1.0 : 0.0);
  Vec3d e1, e2;
  liftPlane(model.gravity, e1, e2);
  const double a = f.omega * f.t + f.phase;
  return (e1 * -std::sin(a) + e2 * std::cos(a)) * (cVel * f.omega * f.liftR);
}

Vec3d acceleration(const MotionModel& model, const Flyer& f, const Vec3d& uWind) {
  const double k = model.gravity.length() / (f.uMax * f.uMax);
  const Vec3d w = uWind - f.u;
  return model.gravity * model.buoyancyFactor() + w * (k * w.length());
}

double flightTimeStep(const MotionModel& model, const Flyer& f, const Vec3d& uWind) {
  const double s = f.u.length() + liftVelocity(model, f, uWind).length();
  const double a = acceleration(model, f, uWind).length();
  const double d = model.maxDistance;
  // eq. 3.18 written as 2d / (s + sqrt(s^2 + 2ad)): the same root, finite for a -> 0.
  const double den = s + std::sqrt(s * s + 2.0 * a * d);
  const double dt = den > 0.0 ? 2.0 * d / den : model.maxTimeStep;
  return std::min(dt, model.maxTimeStep);
}

void flightStep(const MotionModel& model, Flyer& f, const Vec3d& uWind, double dt) {
  const Vec3d lift = liftVelocity(model, f, uWind);
  const double k = model.gravity.length() / (f.uMax * f.uMax);
  const Vec3d gEff = model.gravity * model.buoyancyFactor();
  // Sub-cycle the drag so each step is at most half the relaxation time 1/(2 k |w|); the wind is
  // held fixed over the step, so this costs arithmetic only.
  const double rate = 2.0 * k * std::max((uWind - f.u).length(), model.terminalSpeed(f.uMax));
  const int n = std::clamp(int(std::ceil(dt * rate / 0.5)), 1, 128);
  const double h = dt / n;
  Vec3d dx(0.0);
  for (int i = 0; i < n; ++i) {
    // Implicit midpoint for w = uWind - u: the midpoint m solves m (1 + h/2 k |m|) = q,
    // q = w - h/2 gEff, in closed form, and w' = 2 m - w. Second order (with the trapezoidal
    // position, exact for a linear relaxation), its fixed point is the exact terminal state,
    // and it is monotone for sub-steps under two relaxation times.
    const Vec3d w = uWind - f.u;
    const Vec3d q = w - gEff * (0.5 * h);
    const double ql = q.length();
    double ml = ql;
    if (ql > 0.0 && k > 0.0) ml = 2.0 * ql / (1.0 + std::sqrt(1.0 + 2.0 * h * k * ql));
    const Vec3d mid = ql > 0.0 ? q * (ml / ql) : Vec3d(0.0);
    const Vec3d uNew = uWind - (mid * 2.0 - w);
    dx += (f.u + uNew) * (0.5 * h);  // eq. 3.8 with a = (u_new - u)/h
    f.u = uNew;
  }
  f.x += dx + lift * dt;
  f.angle += f.omega * dt;  // eq. 3.10
  f.t += dt;
}

Vec3d turbulentWind(const Wind& wind, const Vec3d& uWind, Flyer& f, Rng& rng, double dt) {
  const double kTurb = wind.turbulentKineticEnergy(f.x);
  if (kTurb <= 0.0) {
    f.uTurb = Vec3d(0.0);
    f.turbLeft = 0.0;
    return uWind;
  }
  const double sigma = std::sqrt(2.0 * kTurb / 3.0);
  f.turbLeft -= dt;
  if (f.turbLeft <= 0.0) {
    f.uTurb = Vec3d(rng.normal(), rng.normal(), rng.normal()) * sigma;
    f.turbLeft = std::max(wind.gridSpacing() / sigma, dt);
  }
  return uWind + f.uTurb;
}

}  // namespace snow
