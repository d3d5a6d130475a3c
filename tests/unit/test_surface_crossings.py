"""Valid tilted thin boxes pass the self-intersection check; real crossings do not.

gmsh OCC boxes 1 cm to 1 m thick, rotated about any axis, meshed at 2 to 20 cm and written
as binary STL (float32 coordinates) are closed solids: triangles lying side by side in one
of their faces are neighbours, not crossings, however the rounding falls. Two overlapping
boxes in one file, a surface folded through itself and a hut sunk into the ground slab
cross by far more than the tolerance (1e-6 x the bounding-box diagonal) and are refused
with the file, the count and the place.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from coupler.case.scenes import Shape, mesh_object
from coupler.case.surfaces import (
    CROSSING_DEPTH,
    crossing_depths,
    load_closed_surface,
    self_intersections,
)
from tests.helpers.meshes import surface_refusal, write_binary_stl
from tests.helpers.solids import plate

UP = (0.0, 0.0, 2.0)  # a 1 m x 1 m plate's centre 2 m up (a canopy, a panel)


@pytest.mark.parametrize(
    "thickness, degrees, size",
    # The plates of the report: a 5 cm canopy tilted 70 deg at 5 cm, the same 20 cm thick,
    # and the coarse 292-triangle mesh tilted 30, 45 and 70 deg.
    [(0.05, 70, 0.05), (0.2, 70, 0.05), (0.05, 30, 0.25), (0.05, 45, 0.25), (0.05, 70, 0.25)],
)
def test_reported_tilted_plates_are_accepted(tmp_path, thickness, degrees, size):
    path = write_binary_stl(tmp_path / "plate.stl", plate(UP, (1, 1), thickness, degrees, size))
    points, triangles = load_closed_surface(path)
    assert len(triangles) > 200


unit_axis = st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(
    max_examples=10,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    thickness=st.floats(0.01, 1.0),
    axis=unit_axis,
    degrees=st.floats(0.0, 180.0),
    size=st.floats(0.02, 0.2),
)
@example(thickness=0.01, axis=(1.0, 0.0, 0.0), degrees=89.0, size=0.02)
@example(thickness=1.0, axis=(0.3, -0.8, 0.5), degrees=123.0, size=0.2)
@example(thickness=0.05, axis=(0.0, 0.0, 1.0), degrees=17.0, size=0.05)
def test_rotated_thin_boxes_are_accepted(tmp_path, thickness, axis, degrees, size):
    path = write_binary_stl(tmp_path / "box.stl", plate(UP, (1, 1), thickness, degrees, size, axis))
    points, triangles = load_closed_surface(path)
    assert len(self_intersections(points, triangles)) == 0


def where(message: str) -> tuple[np.ndarray, np.ndarray]:
    """The (x y z) and (x y z) of '... between (x y z) and (x y z)' in a message."""
    inside = message.split("between (", 1)[1]
    lo, rest = inside.split(") and (", 1)
    hi = rest.split(")", 1)[0]
    return np.array(lo.split(), float), np.array(hi.split(), float)


@pytest.mark.parametrize("degrees", [0.0, 37.0])
def test_overlapping_boxes_are_refused_with_file_count_and_place(tmp_path, degrees):
    a = plate((0.0, 0.0, 1.0), (1.0, 1.0), 0.3, degrees, 0.1, axis=(1, 1, 0))
    b = plate((0.4, 0.3, 1.1), (1.0, 1.0), 0.3, degrees, 0.1, axis=(1, 1, 0))
    message = surface_refusal(write_binary_stl(tmp_path / "two.stl", a, b))
    assert "two.stl: the surface intersects itself" in message
    count = int(message.split("itself (", 1)[1].split(" of ", 1)[0])
    assert count >= 8
    lo, hi = where(message)
    # The crossing lies where the boxes overlap, well inside their union.
    assert np.all(lo > [-0.8, -0.8, 0.3]) and np.all(hi < [1.2, 1.1, 1.8])
    assert np.all(lo < [0.0, 0.0, 1.0]) or np.all(hi > [0.4, 0.3, 1.1])


def test_a_surface_folded_through_itself_is_refused(tmp_path):
    points, triangles = plate((0.0, 0.0, 1.0), (1.0, 1.0), 0.4, 0.0, 0.1, axis=(0, 0, 1))
    # Push the top vertex nearest the centre down through the bottom face.
    top = np.flatnonzero(np.isclose(points[:, 2], 1.2))
    centre = top[np.argmin(np.linalg.norm(points[top, :2], axis=1))]
    points = points.copy()
    points[centre, 2] = 0.6
    message = surface_refusal(write_binary_stl(tmp_path / "folded.stl", (points, triangles)))
    assert "folded.stl: the surface intersects itself" in message
    lo, hi = where(message)
    assert np.all(np.abs(lo[:2]) < 0.3) and np.all(np.abs(hi[:2]) < 0.3)  # around the vertex


def test_a_sunk_hut_is_refused(tmp_path):
    slab = mesh_object([Shape("box", (-2.0, -2.0, -0.5), (4.0, 4.0, 0.5))], 0.25)
    hut = plate((0.3, -0.2, 0.2), (1.0, 0.7), 0.8, 30.0, 0.1, axis=(0, 0, 1))
    message = surface_refusal(write_binary_stl(tmp_path / "site.stl", slab, hut))
    assert "site.stl: the surface intersects itself" in message
    lo, hi = where(message)
    assert lo[2] >= -0.5 - 1e-6 and hi[2] <= 0.6  # the hut's walls crossing the slab's top


@pytest.mark.parametrize("factor, refused", [(10.0, True), (0.1, False)])
def test_crossing_depth_threshold(tmp_path, factor, refused):
    # Two unit cubes, the second sunk into the first by factor x the tolerance.
    a = mesh_object([Shape("box", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))], 0.5)
    diag = np.linalg.norm([2.0, 1.0, 1.0])
    sink = factor * CROSSING_DEPTH * diag
    b = mesh_object([Shape("box", (1.0 - sink, 0.25, 0.25), (1.0, 0.5, 0.5))], 0.5)
    path = write_binary_stl(tmp_path / "touch.stl", a, b)
    if refused:
        assert "touch.stl: the surface intersects itself" in surface_refusal(path)
    else:
        load_closed_surface(path)


def test_crossing_depth_is_the_separating_shift():
    a = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    # Pierced by a vertical triangle reaching 0.1 below A's plane: a shift of 0.1 separates.
    b = np.array([[[0.2, 0.2, -0.1], [0.3, 0.2, 1.0], [0.2, 0.3, 1.0]]])
    assert crossing_depths(a, b, 1e-9)[0] == pytest.approx(0.1, rel=1e-9)
    # Side by side in one plane, sharing an edge: touching only.
    c = np.array([[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]])
    assert crossing_depths(a, c, 1e-9)[0] == pytest.approx(0.0, abs=1e-12)
    # Folded flat onto A (same plane, overlapping): the in-plane overlap counts.
    d = np.array([[[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.5, 0.0]]])
    assert crossing_depths(a, d, 1e-9)[0] > 0.2
