"""The CFD domain box follows the wind direction (blockMesh run, no solver)."""

from __future__ import annotations

import pytest
from foamlib import FoamFile

from coupler.config import Wind
from coupler.wind.case import WindCase


def test_padding_follows_the_wind_direction(tmp_path):
    wc = WindCase(tmp_path, Wind(direction=(0.0, -1.0, 0.0), cell_size=1.0))
    wc.prepare((0.0, 0.0, -1.0), (10.0, 10.0, 2.0))  # H = 2; the wind blows towards -y
    assert wc.domain_min[1] == pytest.approx(-30.0)  # 15 H downstream
    assert wc.domain_max[1] == pytest.approx(20.0)  # 5 H upstream
    assert wc.domain_min[0] == pytest.approx(-10.0) and wc.domain_max[0] == pytest.approx(20.0)
    assert wc.domain_max[2] == pytest.approx(12.0)  # H + 5 H
    boundary = dict(FoamFile(tmp_path / "system" / "blockMeshDict")["boundary"])
    assert boundary["inlet"]["faces"] == [[3, 7, 6, 2]]  # the +y face
    assert boundary["outlet"]["faces"] == [[0, 1, 5, 4]]
    abl = FoamFile(tmp_path / "0.orig" / "include" / "ABLConditions")
    assert abl["flowDir"] == pytest.approx([0.0, -1.0, 0.0])
