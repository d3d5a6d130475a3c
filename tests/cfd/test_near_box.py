"""wind.nearCellSize: finer cells, bare ground included, in a box around the objects."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from coupler.wind.case import WindCase
from coupler.wind.friction import read_friction
from tests.helpers.wind import CUBE_PADDING, CUBE_SCENE, CUBE_WIND, cube_stl

CUBE = ((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0))


def ground_face_size(case, ring: tuple[float, float]) -> float:
    """Median edge of the bare ground's faces at a square ring ``ring`` [m] around the cube."""
    ground = read_friction(case, "1", patches=("ground",))
    off = np.max(np.abs(ground.centres[:, :2]), axis=1)
    inside = (off > ring[0]) & (off < ring[1])
    assert inside.sum() > 20
    return float(np.median(np.sqrt(ground.areas[inside])))


@pytest.mark.cfd
@pytest.mark.parametrize(("near", "next_to_cube"), [(0.0, 0.125), (0.0625, 0.0625)])
def test_ground_next_to_the_cube_gets_the_near_cells(tmp_path, near, next_to_cube):
    # Background 0.5 m, cube surface 0.125 m (level 2), refinement box 0.25 m. Without a
    # near box the ground next to the cube has the cube's surface cells (measured 0.125 m).
    wind = replace(CUBE_WIND, near_cell_size=near, near_distance=0.25, iterations=5)
    wc = WindCase(tmp_path / "case", wind)
    wc.padding = CUBE_PADDING
    wc.prepare(*CUBE_SCENE, objects_box=CUBE)
    info = wc.solve(cube_stl(tmp_path / "cube.stl"), 0)
    assert info.cells < 20_000  # measured 5,454 without, 12,979 with the near box
    snappy = tmp_path / "case" / "wind" / "stage_0000" / "system" / "snappyHexMeshDict"
    assert ("nearBox" in snappy.read_text()) == (near > 0)
    case = tmp_path / "case"
    assert ground_face_size(case, (0.5, 0.7)) == pytest.approx(next_to_cube, rel=0.05)
    # Beyond the box and its transition the ground keeps the refinement box's 0.25 m.
    assert ground_face_size(case, (1.0, 1.5)) == pytest.approx(0.25, rel=0.05)
