"""Remesh only when needed: surface distance and the tolerance rule; the case template."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import pyvista as pv
from foamlib import FoamFile

from coupler.case.layout import install_template, template_dir
from coupler.config import Wind
from coupler.loop.reuse import needs_remesh, surface_moved


def test_surface_moved_is_distance_to_the_triangles():
    plane = pv.Plane(i_size=4, j_size=4, i_resolution=8, j_resolution=8).triangulate()
    # Points on the old plane but between its vertices: 0 to the triangles, not to corners.
    between = pv.Plane(i_size=4, j_size=4, i_resolution=7, j_resolution=7).triangulate()
    assert surface_moved(plane, between) < 1e-6
    assert surface_moved(plane.points, between.points) > 0.1  # points only: an upper bound
    lifted = plane.copy()
    lifted.points[:, 2] += 0.07
    assert surface_moved(plane, lifted) == pytest.approx(0.07, abs=1e-6)


def test_surface_moved_sees_a_heap_appear_and_disappear():
    flat = pv.Plane(i_size=4, j_size=4, i_resolution=16, j_resolution=16).triangulate()
    heap = flat.copy()
    r = np.linalg.norm(heap.points[:, :2], axis=1)
    heap.points[:, 2] = np.maximum(0.0, 0.4 - r)  # a 0.4 m cone in the middle
    assert surface_moved(flat, heap) == pytest.approx(0.4, rel=1e-3)
    assert surface_moved(heap, flat) == pytest.approx(0.4, rel=1e-3)


def test_needs_remesh_against_the_surface_cell():
    wind = Wind(cell_size=1.0, surface_level=(2, 3), remesh_tolerance=0.5)
    cell = wind.cell_size / 2 ** wind.surface_level[0]  # 0.25 m
    assert not needs_remesh(0.1, wind, cell)
    assert not needs_remesh(0.125, wind, cell)
    assert needs_remesh(0.13, wind, cell)


def test_template_installs_and_parses(tmp_path):
    install_template(tmp_path)
    for part in ("system", "constant", "0.orig"):
        assert (tmp_path / part).is_dir()
    assert (tmp_path / "case.foam").is_file()
    control = FoamFile(tmp_path / "system" / "controlDict")
    assert control["writeFormat"] == "binary"
    assert FoamFile(tmp_path / "constant" / "turbulenceProperties")["RAS", "RASModel"] == "kEpsilon"
    nut = FoamFile(tmp_path / "0.orig" / "nut")["boundaryField"]
    assert nut["ground"]["type"] == "nutkAtmRoughWallFunction"
    assert FoamFile(tmp_path / "0.orig" / "U")["boundaryField"]["inlet"]["type"] == (
        "atmBoundaryLayerInletVelocity"
    )
    assert "residualControl" in FoamFile(tmp_path / "system" / "fvSolution")["SIMPLE"]
    assert (template_dir() / "system" / "snappyHexMeshDict").is_file()


def test_reuse_policy_follows_the_remesh_tolerance():
    # Wind(): cellSize 0.5, surfaceLevel (2 3) -> surface cell 0.125 m; tolerance 0.5 -> 0.0625 m.
    from coupler.loop.reuse import decide

    wind = Wind()
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), [0.0]), -1)
    points = grid.reshape(-1, 3)
    first = decide(wind, None, None, points)
    assert first.solve and first.warm_start and first.faces_offset == 0.0

    small = decide(wind, wind, points, points + [0.0, 0.0, 0.01])  # 1 cm < 6.25 cm: reuse
    assert not small.solve and small.moved == pytest.approx(0.01)
    assert small.faces_offset == pytest.approx(0.01)  # the reused faces lie 1 cm off

    large = decide(wind, wind, points, points + [0.0, 0.0, 0.1])  # 10 cm > 6.25 cm: re-solve
    assert large.solve and large.warm_start and large.faces_offset == 0.0

    turned = decide(replace(wind, direction=(0.0, 1.0, 0.0)), wind, points, points)
    assert turned.solve and not turned.warm_start  # another wind is never warm-started
