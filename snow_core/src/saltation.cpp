// Saltation of a stage's packages where the wind shears the bed. See saltation.h.
#include "snow_core/saltation.h"

#include <algorithm>
#include <cmath>

namespace snow {

bool Saltation::land(Package& pk, const Vec3d& at, Event& ev) const {
  if (zones_.empty() || pk.stopped()) return false;
  const ScourZones::Landing l = zones_.landing(at);
  ++ev.landings;
  if (l.stick >= 1.0 || (l.stick > 0.0 && pk.rng.uniform() < l.stick)) return false;
  pk.f.x = at;
  pk.f.u = Vec3d(0.0);  // this landing was tested: the next is a hop further
  pk.mode = PackageMode::kSaltating;
  pk.saltation = SaltationHistory::kSaltated;
  ++ev.hops;
  return true;
}

bool Saltation::step(Package& pk, const Vec3d& n) const {
  Flyer& f = pk.f;
  const ScourZones::Landing l = zones_.landing(f.x);
  if (f.u.length() > 0.0) {
    const double hop = std::max(7.1 * threshold_ * l.uStar / gravity_, 1e-4);
    const double landings = dx_ / hop;  // one step covers one voxel
    const double settle = l.stick >= 1.0 ? 1.0 : 1.0 - std::pow(1.0 - l.stick, landings);
    if (settle >= 1.0 || (settle > 0.0 && pk.rng.uniform() < settle)) {
      pk.mode = PackageMode::kSettling;
      f.u = Vec3d(0.0);
      return false;
    }
  }
  Vec3d t = wind_->velocity(f.x);
  t -= n * t.dot(n);
  if (t.length() < 1e-6) t = wind_->direction() - n * wind_->direction().dot(n);
  const double speed = 2.8 * threshold_;
  if (t.length() < 1e-6) {  // a wall facing the wind: blown off upward
    pk.mode = PackageMode::kFlying;
    f.u = -down_ * saltationLiftOff(l.uStar);
    return true;
  }
  f.u = t.unitSafe() * speed;
  f.x += t.unitSafe() * dx_;
  f.t += dx_ / speed;
  return true;
}

}  // namespace snow
