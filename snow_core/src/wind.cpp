#include "snow_core/wind.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace snow {

Wind::Wind(double speed, const Vec3d& direction, double roughness, double referenceHeight,
           double groundLevel)
    : speed_(speed), z0_(roughness), zref_(referenceHeight), zg_(groundLevel) {
  if (!std::isfinite(speed) || speed < 0.0)
    throw std::invalid_argument("Wind: speed must be finite and >= 0, got " +
                                std::to_string(speed));
  if (!(roughness > 0.0) || !std::isfinite(roughness))
    throw std::invalid_argument("Wind: roughness (z0) must be > 0, got " +
                                std::to_string(roughness));
  if (!(referenceHeight > 0.0) || !std::isfinite(referenceHeight))
    throw std::invalid_argument("Wind: reference_height must be > 0, got " +
                                std::to_string(referenceHeight));
  if (!std::isfinite(groundLevel)) throw std::invalid_argument("Wind: ground level not finite");
  // The log law is horizontal: drop any vertical component of the direction.
  dir_ = Vec3d(direction.x(), direction.y(), 0.0);
  const double len = dir_.length();
  if (!std::isfinite(len) || (len == 0.0 && speed > 0.0))
    throw std::invalid_argument("Wind: direction must have a non-zero horizontal component");
  if (len > 0.0) dir_ /= len;
  norm_ = std::log((zref_ + z0_) / z0_);
}

void Wind::setGrid(std::vector<float> velocity, std::vector<uint8_t> fluidMask,
                   std::vector<float> k, int nx, int ny, int nz, const Vec3d& origin,
                   double spacing) {
  if (nx < 2 || ny < 2 || nz < 2)
    throw std::invalid_argument("Wind: velocity grid needs at least 2 nodes per axis");
  const size_t n = size_t(nx) * ny * nz;
  if (velocity.size() != 3 * n)
    throw std::invalid_argument("Wind: velocity must have shape (nx,ny,nz,3)");
  if (!fluidMask.empty() && fluidMask.size() != n)
    throw std::invalid_argument("Wind: fluid_mask must have shape (nx,ny,nz) like velocity");
  if (!k.empty() && k.size() != n)
    throw std::invalid_argument("Wind: k must have shape (nx,ny,nz) like velocity");
  if (!(spacing > 0.0) || !std::isfinite(spacing))
    throw std::invalid_argument("Wind: spacing must be > 0");
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(origin[a])) throw std::invalid_argument("Wind: origin must be finite");
  for (float v : velocity)
    if (!std::isfinite(v)) throw std::invalid_argument("Wind: velocity has non-finite values");
  for (float v : k)
    if (!std::isfinite(v) || v < 0.0f)
      throw std::invalid_argument("Wind: k must be finite and >= 0");
  // Fold the mask into the samples once: solid nodes are zero velocity and zero k.
  if (!fluidMask.empty()) {
    for (size_t i = 0; i < n; ++i) {
      if (fluidMask[i]) continue;
      velocity[3 * i] = velocity[3 * i + 1] = velocity[3 * i + 2] = 0.0f;
      if (!k.empty()) k[i] = 0.0f;
    }
  }
  u_ = std::move(velocity);
  mask_ = std::move(fluidMask);
  k_ = std::move(k);
  nx_ = nx;
  ny_ = ny;
  nz_ = nz;
  origin_ = origin;
  spacing_ = spacing;
}

bool Wind::cell(const Vec3d& p, int& i, int& j, int& k, double w[3]) const {
  if (nx_ == 0) return false;
  const int n[3] = {nx_, ny_, nz_};
  int idx[3];
  for (int a = 0; a < 3; ++a) {
    const double s = (p[a] - origin_[a]) / spacing_;
    if (!(s >= 0.0) || s > double(n[a] - 1)) return false;
    int c = int(std::floor(s));
    if (c >= n[a] - 1) c = n[a] - 2;
    idx[a] = c;
    w[a] = s - c;
  }
  i = idx[0];
  j = idx[1];
  k = idx[2];
  return true;
}

Vec3d Wind::globalVelocity(const Vec3d& p) const {
  const double h = p.z() - zg_;
  if (h <= 0.0 || speed_ == 0.0) return Vec3d(0.0);
  return dir_ * (speed_ * std::log((h + z0_) / z0_) / norm_);
}

Vec3d Wind::velocity(const Vec3d& p) const {
  int i, j, k;
  double w[3];
  if (!cell(p, i, j, k, w)) return globalVelocity(p);
  Vec3d out(0.0);
  for (int c = 0; c < 8; ++c) {
    const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
    const double wt = (di ? w[0] : 1 - w[0]) * (dj ? w[1] : 1 - w[1]) * (dk ? w[2] : 1 - w[2]);
    const float* v = &u_[3 * node(i + di, j + dj, k + dk)];
    out += Vec3d(v[0], v[1], v[2]) * wt;
  }
  return out;
}

double Wind::turbulentKineticEnergy(const Vec3d& p) const {
  int i, j, k;
  double w[3];
  if (k_.empty() || !cell(p, i, j, k, w)) return 0.0;
  double out = 0.0;
  for (int c = 0; c < 8; ++c) {
    const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
    const double wt = (di ? w[0] : 1 - w[0]) * (dj ? w[1] : 1 - w[1]) * (dk ? w[2] : 1 - w[2]);
    out += k_[node(i + di, j + dj, k + dk)] * wt;
  }
  return out;
}

}  // namespace snow
