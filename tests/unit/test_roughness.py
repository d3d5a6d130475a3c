"""Which wall faces get the snow's z0: those on the objects above the ground (no CFD)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from coupler.case.scenes import Shape, box, mesh_object
from coupler.config import Wind
from coupler.output.files import surface_mesh
from coupler.wind.roughness import face_roughness, on_objects, write_wall_roughness

TEMPLATE = Path(__file__).resolve().parents[2] / "foam_case" / "0.orig"


@pytest.fixture(scope="module")
def building():
    """A 2 m × 2 m × 1 m block on the ground (x, y 0…2), base sunk 0.2 m into the slab."""
    return surface_mesh(*mesh_object([box(0.0, 0.0, 2.0, 2.0, 1.0)], 0.5))


def test_faces_on_the_building_and_on_the_ground(building):
    tol = 0.1  # half a CFD surface cell
    centres = np.array(
        [
            [1.0, 1.0, 1.0],  # the roof
            [1.0, 1.0, 1.4],  # snow on the roof
            [2.0, 1.0, 0.5],  # the lee wall
            [2.05, 1.0, 0.3],  # a drift against the wall, within tol of it
            [2.5, 1.0, 0.3],  # the same drift further out: ground
            [-3.0, 1.0, 0.1],  # the upwind ground's snow
            [1.0, 5.0, 2.0],  # high above the ground beside the building
        ]
    )
    expected = [True, True, True, True, False, False, False]
    assert on_objects(centres, [building], tol).tolist() == expected
    wind = Wind(roughness=0.03, snow_roughness=0.0005)
    z0 = face_roughness(centres, wind, [building], tol)
    np.testing.assert_array_equal(z0, np.where(expected, 0.0005, 0.03))
    # Without objects (a bare site) every face keeps the terrain's z0.
    np.testing.assert_array_equal(face_roughness(centres, wind, [], tol), 0.03)
    with pytest.raises(ValueError, match="tolerance"):
        on_objects(centres, [building], 0.0)


def test_a_thin_canopy_is_seen_from_above(building):
    # A 5 cm slab 1.5 m up, under a column sampled every 0.25 m up to the 5 m tower's top:
    # a sample falls within a tolerance of it, though none need fall inside.
    canopy = surface_mesh(*mesh_object([Shape("box", (5.0, 0.0, 1.5), (2.0, 2.0, 0.05))], 0.5))
    tower = surface_mesh(*mesh_object([box(20.0, 0.0, 21.0, 1.0, 5.0)], 0.5))
    centres = np.array([[6.0, 1.0, 2.5], [6.0, 1.0, 1.0], [8.0, 1.0, 2.5]])
    found = on_objects(centres, [building, canopy, tower], 0.25)
    assert found.tolist() == [True, False, False]


def test_z0_per_face_is_written_for_openfoam(tmp_path):
    nut = tmp_path / "nut"
    shutil.copy(TEMPLATE / "nut", nut)
    write_wall_roughness(nut, "snow", np.array([0.0005, 0.03, 0.0005]))
    text = nut.read_text()
    # The patch's own entry (it overrides "snow.*") with a nonuniform z0 of one value per face.
    entry = text[text.index("\n    snow\n") :]
    assert "nutkAtmRoughWallFunction" in entry
    assert "z0 nonuniform List<scalar> (0.0005 0.03 0.0005);" in " ".join(entry.split())
    assert '"snow.*"' in text  # the template's pattern stays for other snow patches
