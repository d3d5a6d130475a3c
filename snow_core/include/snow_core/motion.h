#pragma once
/// @file motion.h
/// @brief The one movement model for snow packages and snowflakes (Hinks 2006 eq. 3.3-3.10,
/// eq. 3.17-3.18), with the thesis' gaps closed: eq. 3.18 alone does not keep the drag term
/// stable, eq. 3.2 takes the flake radius (never the package radius), and the lift circle lies
/// in the plane normal to gravity.
/// @details Per unit mass the forces are
///   F_down/m = (1 - rho_air/rho_snow) g                      (eq. 3.3 + 3.4 = 3.7)
///   F_drag/m = k |w| w,  w = u_wind - u,  k = |g| / u_max^2   (eq. 3.5)
/// so the flake radius cancels and the still-air terminal speed is u_max sqrt(1 - rho_air/rho).
/// Drag is integrated by the implicit midpoint rule (solved in closed form) in sub-steps of at
/// most half the relaxation time: second order, its fixed point the exact terminal velocity,
/// never overshooting it, and the sub-steps cost no field lookups.
/// Lift is the circular velocity of eq. 3.6 in the plane normal to gravity, with
/// C_vel = |w|/|u| capped at 1 (a package at rest gets no lift instead of an infinite one).

#include "snow_core/rng.h"
#include "snow_core/wind.h"

namespace snow {

/// Constants of the model shared by every package of a stage.
struct MotionModel {
  Vec3d gravity{0.0, 0.0, -9.81};
  double airDensity = 1.29;    ///< rho_air [kg/m^3]
  double snowDensity = 16.6;   ///< rho_snow from the flake radius (eq. 3.2) [kg/m^3]
  bool dry = true;             ///< dry snow: u_max in [0.5, 1.5], wet: [1.0, 2.0]
  double maxDistance = 0.07;   ///< d_max = 0.9 * 2 * beta of eq. 3.18 [m]
  double maxTimeStep = 0.25;   ///< hard cap on a step [s]
  double liftRadiusMax = 0.2;  ///< R is drawn from [0, liftRadiusMax] [m]

  /// Model for temperature @a temperatureC, gravity, air density and band width beta [m].
  /// @throw std::invalid_argument when rho_air >= rho_snow or |g| == 0.
  static MotionModel make(double temperatureC, const Vec3d& gravity, double airDensity, double beta,
                          double liftRadiusMax = 0.2);

  /// 1 - rho_air / rho_snow: gravity reduced by buoyancy.
  double buoyancyFactor() const { return 1.0 - airDensity / snowDensity; }
  /// Terminal fall speed in still air for a given u_max.
  double terminalSpeed(double uMax) const;
};

/// State of one snow package or snowflake in flight.
struct Flyer {
  Vec3d x{0.0};           ///< position [m]
  Vec3d u{0.0};           ///< velocity u_snowflake [m/s] (without the lift velocity)
  double t = 0.0;         ///< age [s]
  double uMax = 1.0;      ///< terminal-velocity parameter of eq. 3.5 [m/s]
  double liftR = 0.0;     ///< R of eq. 3.6 [m]
  double omega = 0.8;     ///< omega of eq. 3.6 [rad/s]
  double phase = 0.0;     ///< phase of the lift circle [rad]
  double angle = 0.0;     ///< rotation angle of eq. 3.10 (snowflakes) [rad]
  Vec3d uTurb{0.0};       ///< current turbulent fluctuation [m/s]
  double turbLeft = 0.0;  ///< time left on the current fluctuation [s]
};

/// Draw u_max, R, omega and the lift phase for a new flyer (eq. 3.5-3.6 intervals).
void drawFlyerProperties(const MotionModel& model, Rng& rng, Flyer& f);

/// Lift velocity u_circular of eq. 3.6 at the flyer's current age, for wind @a uWind.
Vec3d liftVelocity(const MotionModel& model, const Flyer& f, const Vec3d& uWind);

/// Acceleration (F_down + F_drag)/m of eq. 3.8 for wind @a uWind (explicit, for eq. 3.18).
Vec3d acceleration(const MotionModel& model, const Flyer& f, const Vec3d& uWind);

/// Largest step of eq. 3.18 (with |u| + |u_circular|), capped by model.maxTimeStep.
double flightTimeStep(const MotionModel& model, const Flyer& f, const Vec3d& uWind);

/// Advance the flyer by @a dt in the (locally constant) wind @a uWind: eq. 3.8-3.10 with the
/// drag integrated by the implicit midpoint rule. Updates x, u, t and angle.
void flightStep(const MotionModel& model, Flyer& f, const Vec3d& uWind, double dt);

/// Refresh the turbulent fluctuation (random walk from k, as OpenFOAM's
/// stochasticDispersionRAS): sigma = sqrt(2k/3) per component, held for an eddy time
/// spacing / sigma. Returns the wind plus the fluctuation.
Vec3d turbulentWind(const Wind& wind, const Vec3d& uWind, Flyer& f, Rng& rng, double dt);

}  // namespace snow
