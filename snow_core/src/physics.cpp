#include "snow_core/physics.h"

#include <algorithm>
#include <cmath>

namespace snow {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

double thetaAorDeg(double t) {
  if (t <= -8.5) return 50.0 - 30.0 * std::pow(std::fabs(t + 6.0), -0.25);
  return 26.1418 * std::fabs(t) / 8.5;
}

double flakeRadius(double t) {
  if (t <= -0.061) return 0.0075 * std::pow(std::fabs(t), -0.35);
  return 0.02;
}

double flakeDensity(double t) {
  const double c = isDrySnow(t) ? 0.085 : 0.362;
  return c / flakeRadius(t);
}

double collisionFunction(double x, double h1, double x1, double c) {
  x = std::fabs(x);
  if (x > x1) return 0.0;
  const double x0 = c * x1;
  if (x <= x0 && c > 0.0) return h1 * (1.0 - 0.5 * c) - h1 * x * x / (2.0 * c * x1 * x1);
  return h1 * (1.0 - x / x1);
}

double collisionFunctionSlope(double x, double h1, double x1, double c) {
  const double s = x < 0.0 ? -1.0 : 1.0;
  x = std::fabs(x);
  if (x > x1) return 0.0;
  const double x0 = c * x1;
  if (x <= x0 && c > 0.0) return -s * h1 * x / (c * x1 * x1);
  return -s * h1 / x1;
}

double collisionVolume(double h1, double x1, double c) {
  return kPi * h1 * x1 * x1 * (1.0 / 3.0 - c * c * c / 12.0);
}

double collisionHeightForVolume(double volume, double x1, double c) {
  return volume / (kPi * x1 * x1 * (1.0 / 3.0 - c * c * c / 12.0));
}

}  // namespace snow
