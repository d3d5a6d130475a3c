#pragma once
/// @file physics.h
/// @brief Closed-form snow physics of Hinks (2006) ch. 3, with the thesis' typos corrected:
/// angle of repose (eq. 3.19, |T| in the second branch, so both branches meet at -8.5 C),
/// flake radius and density (eq. 3.1-3.2) and the collision function f_c with its solid of
/// revolution (eq. 3.20-3.23; eq. 3.21 is garbled in the text, so P(x) is the C1 quadratic
/// that meets the line at x0 = C x1).

namespace snow {

/// Angle of repose theta_AOR [deg] as the elevation angle of the surface normal (eq. 3.19,
/// corrected): 50 - 30|T+6|^-0.25 for T <= -8.5 C, 26.1418|T|/8.5 above. Both give 26.14 at -8.5.
double thetaAorDeg(double temperatureC);

/// Mean snowflake radius [m] (eq. 3.1): 0.0075|T|^-0.35 for T <= -0.061 C, else 0.02.
double flakeRadius(double temperatureC);

/// Snowflake density [kg/m^3] (eq. 3.2) C_humidity / r with the eq. 3.1 radius;
/// C_dry = 0.085 below -1 C, C_wet = 0.362 from -1 C up.
double flakeDensity(double temperatureC);

/// True for dry snow (T < -1 C): selects C_dry and the dry terminal-velocity interval.
inline bool isDrySnow(double temperatureC) { return temperatureC < -1.0; }

/// Collision function f_c(x) (eq. 3.20): P(x) = h1(1 - C/2) - h1 x^2/(2 C x1^2) on [0, C x1],
/// L(x) = h1(1 - x/x1) on (C x1, x1], 0 beyond. Monotone decreasing and C1 on [0, x1].
/// Requires h1 >= 0, x1 > 0, C in [0, 1]; x is a distance (negative x is mirrored).
double collisionFunction(double x, double h1, double x1, double smoothness);

/// Derivative df_c/dx (<= 0) of collisionFunction.
double collisionFunctionSlope(double x, double h1, double x1, double smoothness);

/// Solid of revolution of f_c (eq. 3.23 corrected): V = pi h1 x1^2 (1/3 - C^3/12).
double collisionVolume(double h1, double x1, double smoothness);

/// Height h with collisionVolume(h, x1, C) == volume (the volume-conserving h_vc of 3.5.2).
double collisionHeightForVolume(double volume, double x1, double smoothness);

}  // namespace snow
