"""Bad input is stopped at the door: each kind with a message naming the file or key and
the fix, before any snow or CFD work is done."""

from __future__ import annotations

import json
import os
from pathlib import Path

import meshio
import numpy as np
import pytest
import pyvista as pv

import coupler.case.checks as checks
from coupler.case.scenes import Shape, mesh_object, scene_names, write_scene
from coupler.case.surfaces import TRI_SURFACE_DIR, SurfaceError, load_closed_surface
from coupler.cli import main
from coupler.config import load_properties
from coupler.errors import RunError
from coupler.loop.stages import run_case
from coupler.wind.sample import check_cell_fields

TINY = {
    "snowfall.stages": 1,
    "snowfall.depth": 0.02,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
}


def box_mesh(size: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    return mesh_object([Shape("box", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))], size)


def write_stl(path: Path, points: np.ndarray, triangles: np.ndarray) -> Path:
    mesh = meshio.Mesh(points, [("triangle", np.asarray(triangles))])
    meshio.write(path, mesh, file_format="stl", binary=True)
    return path


def refused(path: Path) -> str:
    with pytest.raises(SurfaceError) as error:
        load_closed_surface(path)
    return str(error.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_infinite_coordinates(tmp_path, bad):
    points, triangles = box_mesh()
    points = points.copy()
    points[3, 1] = bad
    message = refused(write_stl(tmp_path / "bad.stl", points, triangles))
    assert "bad.stl: " in message and "NaN or infinite coordinates" in message
    assert "export again" in message


def test_zero_area_triangles(tmp_path):
    points, triangles = box_mesh()
    # Move one corner of a triangle onto the middle of its opposite edge: the surface is
    # still closed, but that triangle has no area and bounds nothing.
    a, b, c = triangles[0]
    points = points.copy()
    points[c] = (points[a] + points[b]) / 2
    message = refused(write_stl(tmp_path / "sliver.stl", points, triangles))
    assert "sliver.stl: 1 of" in message and "zero area" in message
    assert "Remove Zero Area Faces" in message


def test_duplicate_triangles(tmp_path):
    points, triangles = box_mesh()
    message = refused(
        write_stl(tmp_path / "twice.stl", points, np.vstack([triangles, triangles[:2]]))
    )
    assert "twice.stl: 2 duplicate triangles" in message and "Remove Duplicate Faces" in message


def test_truncated_binary_stl(tmp_path):
    points, triangles = box_mesh()
    path = write_stl(tmp_path / "cut.stl", points, triangles)
    whole = path.read_bytes()
    path.write_bytes(whole[:-75])  # one and a half triangles missing
    message = refused(path)
    assert "cut.stl: truncated binary STL" in message and f"{len(triangles)} triangles" in message
    assert "copy or export it again" in message
    path.write_bytes(whole[:50])  # not even a header
    assert "truncated" in refused(path)
    path.write_bytes(whole)
    load_closed_surface(path)


@pytest.mark.parametrize("factor, hint", [(1000.0, "millimetres"), (0.001, "Scale it by 1000")])
def test_model_in_the_wrong_unit(case_factory, factor, hint):
    case = case_factory("flat", **TINY)
    path = case / TRI_SURFACE_DIR / "ground.stl"
    mesh = pv.read(path)
    mesh.points *= factor
    mesh.save(path)
    with pytest.raises(RunError, match=f"objects.ground \\(ground.stl\\) is .*{hint}"):
        run_case(case, show_progress=False)
    assert not (case / "snow").exists()


def test_builtin_scenes_pass_the_scale_and_reach_checks(tmp_path):
    for name in scene_names():
        case = tmp_path / name
        write_scene(case, name)
        props = load_properties(case)
        for key, obj in props.objects.items():
            points, _ = load_closed_surface(case / TRI_SURFACE_DIR / obj.surface)
            checks.check_object_scale(key, obj.surface, points, props)
            checks.check_object_reach(key, obj.surface, points, props)


def test_object_out_of_the_windless_source_reach(case_factory):
    case = case_factory("flat", **TINY)
    far = mesh_object([Shape("box", (6.0, 0.0, 0.0), (0.5, 0.5, 0.5))], 0.25)
    write_stl(case / TRI_SURFACE_DIR / "far.stl", *far)
    text = (case / "constant" / "snowProperties").read_text()
    text = text.replace("objects\n{", "objects\n{\n    far { surface far.stl; }", 1)
    (case / "constant" / "snowProperties").write_text(text)
    assert "far" in load_properties(case).objects
    with pytest.raises(RunError, match="objects.far \\(far.stl.*outside snowfall.source"):
        run_case(case, show_progress=False)


def fields(u: np.ndarray, k: np.ndarray) -> pv.MultiBlock:
    grid = pv.ImageData(dimensions=(4, 4, 4)).cast_to_unstructured_grid()
    grid.cell_data["C"] = np.asarray(grid.cell_centers().points, dtype=float)
    grid.cell_data["U"] = u
    grid.cell_data["k"] = k
    return pv.MultiBlock({"internalMesh": grid, "boundary": pv.MultiBlock()})


def test_empty_wind_field_is_refused():
    n = 27
    check_cell_fields(fields(np.ones((n, 3)), np.ones(n)), "case/2")  # a real field passes
    with pytest.raises(RunError, match="case/2/U: the CFD wind is zero in every cell"):
        check_cell_fields(fields(np.zeros((n, 3)), np.ones(n)), "case/2")
    empty = pv.MultiBlock({"internalMesh": pv.UnstructuredGrid(), "boundary": pv.MultiBlock()})
    with pytest.raises(RunError, match="case/2: the CFD mesh has no cells"):
        check_cell_fields(empty, "case/2")


def test_more_ranks_than_cores_needs_a_hostfile(case_factory, monkeypatch, caplog):
    for name in checks.HOSTFILE_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    cores = os.cpu_count() or 1
    case = case_factory("flat", **TINY)
    assert main(["run", str(case), "--np", str(cores + 1)]) == 2
    assert f"--np {cores + 1} is more than this machine's {cores} cores" in caplog.text
    assert "hostfile" in caplog.text
    assert not (case / "snow").exists()
    checks.check_ranks(cores)  # up to the cores: fine
    monkeypatch.setenv(checks.HOSTFILE_VARIABLES[0], "/etc/hosts")
    checks.check_ranks(cores + 1)  # other machines named: fine


def test_case_written_by_a_newer_version(case_factory):
    case = case_factory("flat", **TINY)
    snow = case / "snow"
    snow.mkdir()
    stats = {"case": "flat", "caseFormat": checks.CASE_FORMAT + 1, "stages": [{"stage": 0}]}
    (snow / "stats.json").write_text(json.dumps(stats))
    with pytest.raises(RunError, match="stats.json: written by a newer Snowdrift"):
        run_case(case, resume=True, show_progress=False)
    assert json.loads((snow / "stats.json").read_text()) == stats  # left as it was


def test_runs_record_their_case_format(case_factory):
    case = case_factory("flat", **TINY)
    stats = run_case(case, show_progress=False)
    assert stats["caseFormat"] == checks.CASE_FORMAT
    assert json.loads((case / "snow" / "stats.json").read_text())["caseFormat"] == 1
