"""An empty domain keeps the inlet log-law profile downstream (horizontal homogeneity).

k-epsilon with sigmaEps from Hargreaves & Wright, the ABL inlet and the rough-wall function
on the same z0 must hold the Richards & Hoxey profile along the fetch. Checked on the
solver's own cell-centre values (sampling adds a linear ramp to U = 0 at the wall below the
first cell centre), up to two thirds of the domain height: the slip top bends the profile
above that.
"""

from __future__ import annotations

import numpy as np
import pytest
from foamlib import FoamFieldFile

from coupler.case.scenes import ground
from coupler.config import Wind
from coupler.wind.abl import log_law
from coupler.wind.case import WindCase
from coupler.wind.domain import Padding
from tests.helpers.wind import write_stl

WIND = Wind(
    speed=5.0,
    reference_height=2.0,
    roughness=0.01,
    cell_size=0.5,
    surface_level=(1, 1),
    iterations=50,
)


@pytest.mark.cfd
def test_empty_domain_keeps_log_law(tmp_path):
    stl = write_stl(tmp_path / "slab.stl", ground(0, -0.5, 4, 0.5), 0.5)  # ground only
    wc = WindCase(tmp_path / "case", WIND)
    wc.padding = Padding(upstream=0, downstream=20, sides=0.5, top=2)
    wc.prepare((0.0, -0.5, -1.0), (4.0, 0.5, 2.0))  # H = 2 m: a 6 m deep, 44 m long box
    info = wc.solve(stl, 0)
    assert info.cells < 20_000 and info.iterations == WIND.iterations

    time_dir = tmp_path / "case" / "1"
    u = np.asarray(FoamFieldFile(time_dir / "U").internal_field)
    c = np.asarray(FoamFieldFile(time_dir / "C").internal_field)
    lo, hi = np.asarray(wc.domain_min), np.asarray(wc.domain_max)
    top = lo[2] + 2.0 / 3.0 * (hi[2] - lo[2])
    for fraction in (0.5, 0.8, 0.95):  # downstream stations along the fetch
        x = lo[0] + fraction * (hi[0] - lo[0])
        column = (np.abs(c[:, 0] - x) <= 0.25) & (c[:, 2] < top)
        assert column.sum() >= 8
        expected = log_law(WIND, c[column, 2] - lo[2])
        error = np.abs(u[column, 0] / expected - 1.0)
        assert error.max() < 0.05, (fraction, error.max())
        assert np.abs(u[column, 1:]).max() < 0.05 * WIND.speed
