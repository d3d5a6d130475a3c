"""The snow's roughness on an exposed flat roof: u* follows the log law of the snow's z0.

A long, low platform (20 m along the wind, 0.5 m high, across the whole box) stands on a
terrain of z0 = 1 cm; its faces get ``wind.snowRoughness`` (0.5 mm,
:mod:`coupler.wind.roughness`), the ground keeps the terrain's z0. u* is the coupler's,
√|τ_w| from ``wallShearStress`` (:mod:`coupler.wind.friction`), on the roof's faces from 12 to
19.5 m behind its leading edge (24 to 39 roof heights: past the separation at the edge and
most of the adjustment of k to the smoother surface, before the rear edge). The log law of the
snow's z0 through the speed U_P of the cell above each face, u* = κ U_P / ln((y_P + z0)/z0) at
that cell centre's height y_P above the roof, must match it within 10 %; with the terrain's z0
the same speeds give a u* about twice as large.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from foamlib import FoamFieldFile

from coupler.case.scenes import box, ground, mesh_object
from coupler.output.files import surface_mesh
from coupler.wind.abl import KAPPA
from coupler.wind.case import WindCase
from coupler.wind.domain import Padding
from coupler.wind.friction import WALL_PATCHES, read_friction
from tests.cfd.test_wind_abl import SNOW_Z0, WIND
from tests.helpers.wind import write_stl

ROOF = 0.5  # platform height [m]
LENGTH = 20.0  # along the wind [m]


@pytest.mark.cfd
def test_exposed_flat_roof_has_the_snow_log_law(tmp_path):
    wind = replace(WIND, snow_roughness=SNOW_Z0)
    platform = box(0.0, -3.0, LENGTH, 3.0, ROOF)
    stl = write_stl(tmp_path / "platform.stl", ground(-6, -3, LENGTH + 8, 3) + [platform], 0.5)
    wc = WindCase(tmp_path / "case", wind)
    wc.padding = Padding(upstream=2, downstream=3, sides=0.5, top=2)
    wc.objects = [surface_mesh(*mesh_object([platform], 0.5))]
    wc.prepare((0.0, -0.5, -1.0), (LENGTH, 0.5, 2.0))  # H = 2 m: the box reaches 6 m
    info = wc.solve(stl, 0)
    assert info.cells < 20_000

    faces = read_friction(wc.case_dir, "1")
    x, z = faces.centres[:, 0], faces.centres[:, 2]
    roof = (faces.patch == WALL_PATCHES.index("snow")) & (np.abs(z - ROOF) < 0.02)
    roof &= (x > 12.0) & (x < LENGTH - 0.5)
    assert roof.sum() >= 10
    time_dir = wc.case_dir / "1"
    u = np.asarray(FoamFieldFile(time_dir / "U").internal_field)
    c = np.asarray(FoamFieldFile(time_dir / "C").internal_field)
    above = faces.centres[roof] + np.array([0.0, 0.0, 0.5 * wc.surface_cell_size])
    cell = np.argmin(np.linalg.norm(c[None, :, :] - above[:, None, :], axis=2), axis=1)
    y_p = c[cell, 2] - ROOF
    speed = np.linalg.norm(u[cell], axis=1)
    weights = faces.areas[roof]
    measured = float(np.average(faces.u_star[roof], weights=weights))

    def log_law_u_star(z0: float) -> float:
        return float(np.average(KAPPA * speed / np.log((y_p + z0) / z0), weights=weights))

    # 10 %: the wall function's u* is √(u*_k · κ U_P / ln((y_P + z0)/z0)), u*_k = Cμ^¼ √k_P,
    # and k over the roof still carries some of the rougher approach's turbulence (measured:
    # u*_k 0.31 against 0.27 m/s from U_P, so √|τ_w| is 5-7 % above the log law's).
    assert measured == pytest.approx(log_law_u_star(SNOW_Z0), rel=0.10)
    assert measured < 0.7 * log_law_u_star(wind.roughness)
    assert math.isfinite(measured) and measured > 0.0
