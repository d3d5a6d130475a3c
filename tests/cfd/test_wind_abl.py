"""An empty domain keeps the inlet log-law profile downstream (horizontal homogeneity).

k-epsilon with sigmaEps from Hargreaves & Wright, the ABL inlet and the rough-wall function
on the same z0 must hold the Richards & Hoxey profile along the fetch. Checked on the
solver's own cell-centre values (sampling adds a linear ramp to U = 0 at the wall below the
first cell centre), up to two thirds of the domain height: the slip top bends the profile
above that. Twice: over the terrain's z0 (1 cm), and over a fully snow-covered site, where
the ground's z0 and the inlet's are the snow's (``wind.roughness`` = ``wind.snowRoughness``).

On the snow-covered ground the friction velocity is also the log law's, u* = κ U_ref /
ln((Z_ref + z0)/z0): the flat-plate check of where u* comes from. The coupler takes u* from
the wall shear stress, u* = √|τ_w| (``wallShearStress``, :mod:`coupler.wind.friction`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from foamlib import FoamFieldFile

from coupler.case.scenes import ground
from coupler.config import Wind
from coupler.wind.abl import friction_velocity, log_law
from coupler.wind.case import WindCase
from coupler.wind.domain import Padding
from coupler.wind.friction import WALL_PATCHES, read_friction
from tests.helpers.wind import write_stl

WIND = Wind(
    speed=5.0,
    reference_height=2.0,
    roughness=0.01,
    cell_size=0.5,
    surface_level=(1, 1),
    iterations=50,
)
SNOW_Z0 = 0.0005  # the snowRoughness default
STATIONS = (0.5, 0.8, 0.95)  # downstream stations along the fetch, fractions of the box


def solve_empty(tmp_path: Path, wind: Wind) -> WindCase:
    stl = write_stl(tmp_path / "slab.stl", ground(0, -0.5, 4, 0.5), 0.5)  # ground only
    wc = WindCase(tmp_path / "case", wind)
    wc.padding = Padding(upstream=0, downstream=20, sides=0.5, top=2)
    wc.prepare((0.0, -0.5, -1.0), (4.0, 0.5, 2.0))  # H = 2 m: a 6 m deep, 44 m long box
    info = wc.solve(stl, 0)
    assert info.cells < 20_000 and info.iterations == wind.iterations
    return wc


def assert_log_law(wc: WindCase, wind: Wind) -> None:
    """U within 5 % of the inlet's log law in a column at each station (the check of the
    ABL's horizontal homogeneity; 5 %: first-order wall treatment on 0.5 m cells)."""
    time_dir = wc.case_dir / "1"
    u = np.asarray(FoamFieldFile(time_dir / "U").internal_field)
    c = np.asarray(FoamFieldFile(time_dir / "C").internal_field)
    lo, hi = np.asarray(wc.domain_min), np.asarray(wc.domain_max)
    top = lo[2] + 2.0 / 3.0 * (hi[2] - lo[2])
    for fraction in STATIONS:
        x = lo[0] + fraction * (hi[0] - lo[0])
        column = (np.abs(c[:, 0] - x) <= 0.25) & (c[:, 2] < top)
        assert column.sum() >= 8
        expected = log_law(wind, c[column, 2] - lo[2])
        error = np.abs(u[column, 0] / expected - 1.0)
        assert error.max() < 0.05, (fraction, error.max())
        assert np.abs(u[column, 1:]).max() < 0.05 * wind.speed


@pytest.mark.cfd
def test_empty_domain_keeps_log_law(tmp_path):
    assert_log_law(solve_empty(tmp_path, WIND), WIND)


@pytest.mark.cfd
def test_snow_covered_domain_keeps_its_log_law_and_u_star(tmp_path):
    wind = replace(WIND, roughness=SNOW_Z0, snow_roughness=SNOW_Z0)
    wc = solve_empty(tmp_path, wind)
    assert_log_law(wc, wind)
    # u* = √|τ_w| on the ground faces at the same stations (each a 0.5 m strip across the
    # box) against the inlet's u* (0.247 m/s here). 5 %: as the profile, which the wall
    # function ties to u* through the first cell centre's speed.
    faces = read_friction(wc.case_dir, "1")
    on_ground = faces.patch == WALL_PATCHES.index("ground")
    lo, hi = np.asarray(wc.domain_min), np.asarray(wc.domain_max)
    expected = friction_velocity(wind)
    for fraction in STATIONS:
        x = lo[0] + fraction * (hi[0] - lo[0])
        strip = on_ground & (np.abs(faces.centres[:, 0] - x) <= 0.25)
        assert strip.sum() >= 4
        measured = float(np.average(faces.u_star[strip], weights=faces.areas[strip]))
        assert measured == pytest.approx(expected, rel=0.05), (fraction, measured, expected)
