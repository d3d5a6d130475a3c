"""snow_core closed-form physics: eq. 3.19 (corrected), eq. 3.1-3.2, f_c and eq. 3.23."""

import math

import numpy as np
import pytest

import snow_core as sc


def test_theta_aor_continuous_at_minus_8_5():
    # Both branches of the corrected eq. 3.19 give 26.14 deg at -8.5 C.
    below = 50 - 30 * 2.5**-0.25
    assert sc.theta_aor_deg(-8.5) == pytest.approx(below, abs=1e-12)
    assert below == pytest.approx(26.1418, abs=1e-4)
    assert sc.theta_aor_deg(-8.5 + 1e-9) == pytest.approx(26.1418, abs=1e-6)
    assert sc.theta_aor_deg(-8.5 - 1e-9) == pytest.approx(26.1418, abs=1e-4)
    # |T| in the second branch: positive angles, growing as it gets colder.
    assert sc.theta_aor_deg(-2) == pytest.approx(26.1418 * 2 / 8.5)
    assert sc.theta_aor_deg(-2) < sc.theta_aor_deg(-8)


def test_flake_radius_and_density():
    assert sc.flake_radius(-3) == pytest.approx(0.0075 * 3**-0.35)
    assert sc.flake_radius(-0.01) == 0.02
    assert sc.flake_density(-3) == pytest.approx(0.085 / sc.flake_radius(-3))  # dry
    assert sc.flake_density(-0.5) == pytest.approx(0.362 / sc.flake_radius(-0.5))  # wet


@pytest.mark.parametrize("c", [0.1, 0.5, 0.8, 1.0])
def test_collision_function_c1_and_monotone(c):
    h1, x1 = 0.3, 0.1
    x0 = c * x1
    f = lambda x: sc.collision_function(x, h1, x1, c)  # noqa: E731
    e = 1e-7
    assert f(x0 - e) == pytest.approx(f(x0 + e), abs=1e-6)  # C0
    left = (f(x0 - e) - f(x0 - 2 * e)) / e
    right = (f(x0 + 2 * e) - f(x0 + e)) / e
    assert left == pytest.approx(-h1 / x1, rel=1e-3)  # C1: the slope of L at x0
    if c < 1.0:
        assert right == pytest.approx(-h1 / x1, rel=1e-3)
    xs = np.linspace(0, 1.2 * x1, 2001)
    ys = np.array([f(x) for x in xs])
    assert np.all(np.diff(ys) <= 1e-15)  # monotone decreasing
    assert ys[0] == pytest.approx(h1 * (1 - c / 2))
    assert f(x1) == pytest.approx(0.0, abs=1e-15) and f(1.1 * x1) == 0.0


@pytest.mark.parametrize("c", [0.0, 0.3, 0.7, 1.0])
def test_collision_volume_matches_quadrature(c):
    h1, x1 = 0.25, 0.12
    xs = np.linspace(0, x1, 20001)
    ys = np.array([sc.collision_function(x, h1, x1, c) for x in xs]) * xs
    quad = 2 * math.pi * float(np.sum((ys[1:] + ys[:-1]) * 0.5 * np.diff(xs)))
    assert sc.collision_volume(h1, x1, c) == pytest.approx(quad, rel=1e-6)
    assert sc.collision_volume(h1, x1, c) == pytest.approx(
        math.pi * h1 * x1**2 * (1 / 3 - c**3 / 12), rel=1e-12
    )


def test_bad_arguments_raise_value_error():
    with pytest.raises(ValueError):
        sc.collision_function(0.0, 1.0, 0.0, 0.5)
    with pytest.raises(ValueError):
        sc.collision_volume(1.0, 1.0, 1.5)
