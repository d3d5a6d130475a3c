"""The package motion model (thesis eq. 3.3-3.10, the drag integrated by the implicit midpoint
rule in sub-steps of at most half a relaxation time) against analytic answers."""

import math

import numpy as np
import pytest

import snow_core as sc


def uniform_wind(u):
    """Exactly uniform wind: a 2x2x2 sampled grid with equal nodes covering the test."""
    velocity = np.empty((2, 2, 2, 3), dtype=np.float32)
    velocity[:] = np.asarray(u, dtype=np.float32)
    return sc.Wind(speed=0.0, velocity=velocity, origin=(-5e3, -5e3, -5e3), spacing=1e4)


def params(**kw):
    p = sc.StageParams()
    p.lift_radius_max = 0.0  # no lift circle: analytic comparisons
    for k, v in kw.items():
        setattr(p, k, v)
    return p


@pytest.mark.parametrize("temperature,u_max", [(-3.0, 0.5), (-3.0, 1.5), (-0.5, 2.0)])
def test_still_air_terminal_speed(temperature, u_max):
    p = params(temperature=temperature)
    tr = sc.simulate_package(sc.Wind(speed=0.0), p, (0, 0, 100), 10.0, u_max=u_max)
    expected = u_max * math.sqrt(1 - 1.29 / sc.flake_density(temperature))
    assert tr["terminal_speed"] == pytest.approx(expected)
    v = tr["v"]
    assert abs(-v[-1, 2] - expected) <= 0.01 * expected  # within 1 % (it is exact here)
    assert np.abs(v[:, :2]).max() == 0.0
    # Started at rest: the fall speed rises monotonically and never overshoots.
    speed = -v[:, 2]
    assert np.all(np.diff(speed) >= -1e-12)
    assert speed.max() <= expected * (1 + 1e-9)


@pytest.mark.parametrize("voxel", [0.02, 0.2])
def test_still_air_fall_matches_closed_form(voxel):
    # From rest in still air the fall obeys v' = b g - k v^2, so z(t) = vt^2/(b g) ln cosh(b g t /
    # vt) with vt = u_max sqrt(b). A first-order drag step (backward Euler at a tenth of the
    # relaxation time) missed 0.08-0.4 % of a 1 s fall; the second-order one is held to 0.05 %.
    T = -3.0
    b = 1 - 1.29 / sc.flake_density(T)
    still = sc.Wind(speed=0.0)
    for u_max in (0.5, 1.0, 1.5):
        tr = sc.simulate_package(
            still, params(temperature=T), (0, 0, 50), 1.0, voxel_size=voxel, u_max=u_max
        )
        t, z = tr["t"], tr["x"][:, 2]
        vt, bg = u_max * math.sqrt(b), b * 9.81
        exact = vt**2 / bg * np.log(np.cosh(bg * t / vt))
        assert np.abs((50 - z) - exact).max() <= 5e-4 * exact[-1]


def test_uniform_wind_drift_matches_relaxation():
    """Package at rest in a uniform horizontal wind: du/dt = b g + k |w| w, w = u_wind - u,
    k = |g|/u_max^2. The horizontal drift is compared with an RK4 solution of the same ODE
    at a 1e-4 s step (the coupled quadratic drag has no closed form with gravity)."""
    U, u_max, T = 6.0, 1.2, -3.0
    p = params(temperature=T)
    wind = uniform_wind((U, 0, 0))
    z0 = 50.0
    uw = U
    tr = sc.simulate_package(wind, p, (0, 0, z0), 2.0, u_max=u_max)
    t, x, v = tr["t"], tr["x"], tr["v"]
    g = 9.81
    k = g / u_max**2
    b = 1 - 1.29 / sc.flake_density(T)
    # RK4 reference of du/dt = b g + k |w| w, w = (uw - u), in the (x, z) plane.

    def f(u):
        w = np.array([uw - u[0], -u[1]])
        return np.array([0.0, -b * g]) + k * np.linalg.norm(w) * w

    u = np.zeros(2)
    X = 0.0
    h = 1e-4
    ref_t, ref_x, ref_u = [0.0], [0.0], [0.0]
    for n in range(int(2.0 / h)):
        k1 = f(u)
        k2 = f(u + 0.5 * h * k1)
        k3 = f(u + 0.5 * h * k2)
        k4 = f(u + h * k3)
        un = u + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        X += 0.5 * h * (u[0] + un[0])
        u = un
        ref_t.append((n + 1) * h)
        ref_x.append(X)
        ref_u.append(u[0])
    ref_t, ref_x, ref_u = map(np.array, (ref_t, ref_x, ref_u))
    ref_at_t = np.interp(t, ref_t, ref_u)
    ux = v[:, 0]
    # Horizontal velocity relaxes to the wind as the reference does, within 2 % of U.
    assert np.abs(ux - ref_at_t).max() <= 0.02 * uw
    # The lag behind the wind (U t - x) matches within 1 %: the drag's sub-steps are second order
    # (a first-order step at a tenth of the relaxation time was 2-3 % off).
    lag = uw * t[-1] - x[-1, 0]
    ref_lag = uw * ref_t[-1] - ref_x[-1]
    assert lag == pytest.approx(ref_lag, rel=0.01)
    # Late times: the closed form of the quadratic-drag relaxation bounds w_x from above.
    assert ux[-1] <= uw and ux[-1] > 0.95 * uw


def test_integrator_stable_at_largest_step():
    # A coarse band (voxel 0.5 m) gives the largest steps eq. 3.18 allows: still no overshoot
    # or reversal of the velocity towards the wind.
    p = params(temperature=-3.0)
    wind = uniform_wind((0, 8.0, 0))
    tr = sc.simulate_package(wind, p, (0, 0, 200), 30.0, voxel_size=0.5, u_max=0.5)
    t, v = tr["t"], tr["v"]
    uw = wind.sample(tr["x"])[:, 1]
    dt = np.diff(t)
    assert dt.max() > 0.15  # large steps were taken (0.2 s)
    rel = uw - v[:, 1]
    assert np.all(rel >= -1e-9)  # never overtakes the wind
    assert np.all(np.diff(v[:, 1]) >= -1e-9)  # monotone
    vt = tr["terminal_speed"]
    assert -v[:, 2].min() <= vt * (1 + 1e-9)
    assert np.isfinite(tr["x"]).all()
