"""Bad input is stopped at the door: each kind with a message naming the file or key and
the fix. Here the surface and CFD-field checks on their own; the refusals of a whole run
(units, reach, ranks, case format) are in tests/integration/test_bad_input.py."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import coupler.case.checks as checks
from coupler.case.scenes import Shape, mesh_object, scene_names, write_scene
from coupler.case.surfaces import TRI_SURFACE_DIR, load_closed_surface
from coupler.config import load_properties
from coupler.errors import RunError
from coupler.wind.sample import check_cell_fields
from tests.helpers.meshes import surface_refusal, write_binary_stl
from tests.helpers.wind import cell_fields


def box_mesh(size: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A gmsh unit cube, a few dozen triangles (closed, so each defect below is the only one)."""
    return mesh_object([Shape("box", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))], size)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_infinite_coordinates(tmp_path, bad):
    points, triangles = box_mesh()
    points = points.copy()
    points[3, 1] = bad
    message = surface_refusal(write_binary_stl(tmp_path / "bad.stl", (points, triangles)))
    assert "bad.stl: " in message and "NaN or infinite coordinates" in message
    assert "export again" in message


def test_zero_area_triangles(tmp_path):
    points, triangles = box_mesh()
    # Move one corner of a triangle onto the middle of its opposite edge: the surface is
    # still closed, but that triangle has no area and bounds nothing.
    a, b, c = triangles[0]
    points = points.copy()
    points[c] = (points[a] + points[b]) / 2
    message = surface_refusal(write_binary_stl(tmp_path / "sliver.stl", (points, triangles)))
    assert "sliver.stl: 1 of" in message and "zero area" in message
    assert "Remove Zero Area Faces" in message


def test_duplicate_triangles(tmp_path):
    points, triangles = box_mesh()
    message = surface_refusal(
        write_binary_stl(tmp_path / "twice.stl", (points, np.vstack([triangles, triangles[:2]])))
    )
    assert "twice.stl: 2 duplicate triangles" in message and "Remove Duplicate Faces" in message


def test_truncated_binary_stl(tmp_path):
    points, triangles = box_mesh()
    path = write_binary_stl(tmp_path / "cut.stl", (points, triangles))
    whole = path.read_bytes()
    path.write_bytes(whole[:-75])  # one and a half triangles missing
    message = surface_refusal(path)
    assert "cut.stl: truncated binary STL" in message and f"{len(triangles)} triangles" in message
    assert "copy or export it again" in message
    path.write_bytes(whole[:50])  # not even a header
    assert "truncated" in surface_refusal(path)
    path.write_bytes(whole)
    load_closed_surface(path)


def test_builtin_scenes_pass_the_scale_and_reach_checks(tmp_path):
    for name in scene_names():
        case = tmp_path / name
        write_scene(case, name)
        props = load_properties(case)
        for key, obj in props.objects.items():
            points, _ = load_closed_surface(case / TRI_SURFACE_DIR / obj.surface)
            checks.check_object_scale(key, obj.surface, points, props)
            checks.check_object_reach(key, obj.surface, points, props)


def test_empty_wind_field_is_refused():
    grid, n = pv.ImageData(dimensions=(4, 4, 4)), 27
    check_cell_fields(cell_fields(grid, np.ones((n, 3)), np.ones(n)), "case/2")  # a real one
    with pytest.raises(RunError, match="case/2/U: the CFD wind is zero in every cell"):
        check_cell_fields(cell_fields(grid, np.zeros((n, 3)), np.ones(n)), "case/2")
    empty = pv.MultiBlock({"internalMesh": pv.UnstructuredGrid(), "boundary": pv.MultiBlock()})
    with pytest.raises(RunError, match="case/2: the CFD mesh has no cells"):
        check_cell_fields(empty, "case/2")
