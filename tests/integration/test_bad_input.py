"""Bad input gets a clear error naming the key or file, and nothing already written is lost."""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import meshio
import numpy as np
import pytest
import pyvista as pv

import coupler.case.checks as checks
import coupler.output.stage
from coupler.case.layout import SURFACE_NAME
from coupler.case.scenes import Shape, mesh_object, scene_names, write_scene
from coupler.case.surfaces import (
    GENERATED_SURFACE,
    TRI_SURFACE_DIR,
    SurfaceError,
    load_closed_surface,
    self_intersections,
)
from coupler.cli import main
from coupler.config import load_properties
from coupler.errors import RunError
from coupler.loop.stages import run_case
from tests.helpers.cases import TINY_FLAT
from tests.helpers.meshes import box, write_binary_stl


def test_source_outside_a_windless_scene_is_rejected(case_factory):
    case = case_factory("flat", **TINY_FLAT, **{"snowfall.source.origin": [10.0, 10.0, 1.0]})
    with pytest.raises(RunError, match="snowfall.source.*no package could land"):
        run_case(case, show_progress=False)
    assert not (case / "snow").exists()


def test_source_below_the_scene_is_rejected(case_factory):
    case = case_factory("flat", **TINY_FLAT, **{"snowfall.source.origin": [-1.0, -1.0, -3.0]})
    with pytest.raises(RunError, match="below the bottom of the scene"):
        run_case(case, show_progress=False)


def test_resume_refuses_changed_inputs_and_foreign_vdb(case_factory):
    case = case_factory("flat", **{**TINY_FLAT, "snowfall.stages": 3})
    other = case_factory("flat", name="other", **TINY_FLAT, **{"seed": 7})
    run_case(other, show_progress=False)
    stats_file = case / "snow" / "stats.json"
    run_case(case, show_progress=False)
    stats = json.loads(stats_file.read_text())
    stats["stages"] = stats["stages"][:1]  # as if killed after stage 0
    stats_file.write_text(json.dumps(stats))

    vdb = case / "snow" / "stage_0000" / "snow.vdb"
    saved = vdb.read_bytes()
    vdb.write_bytes((other / "snow" / "stage_0000" / "snow.vdb").read_bytes())
    with pytest.raises(RunError, match="stage_0000/snow.vdb.*another case"):
        run_case(case, resume=True, show_progress=False)
    vdb.write_bytes(saved)

    props = case / "constant" / "snowProperties"
    props.write_text(props.read_text().replace("seed 1;", "seed 2;"))
    with pytest.raises(RunError, match="inputs .* changed"):
        run_case(case, resume=True, show_progress=False)


def test_disk_full_keeps_earlier_stages_and_resume_completes(case_factory, monkeypatch):
    case = case_factory("flat", **TINY_FLAT)
    real_write = coupler.output.stage.write_mesh
    calls = {"n": 0}

    def failing_write(mesh, path):
        calls["n"] += 1
        if calls["n"] == 5:  # during stage 1's outputs
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real_write(mesh, path)

    monkeypatch.setattr(coupler.output.stage, "write_mesh", failing_write)
    with pytest.raises(OSError, match="No space left"):
        run_case(case, show_progress=False)
    stats = json.loads((case / "snow" / "stats.json").read_text())
    assert [s["stage"] for s in stats["stages"]] == [0]
    assert sorted(p.name for p in (case / "snow").iterdir()) == [
        "snow.pvd",
        "stage_0000",
        "stats.json",
    ]  # no half-written stage_0001
    monkeypatch.setattr(coupler.output.stage, "write_mesh", real_write)
    final = run_case(case, resume=True, show_progress=False)
    assert [s["stage"] for s in final["stages"]] == [0, 1]


def test_missing_openfoam_is_reported_before_any_snow_work(case_factory):
    case = case_factory("cube", **{"wind.cellSize": 1.0})
    env = dict(os.environ, SNOWDRIFT_FOAM_BASHRC="/nonexistent/openfoam/etc/bashrc")
    result = subprocess.run(
        [sys.executable, "-m", "coupler.cli", "run", str(case)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 2
    assert "/nonexistent/openfoam/etc/bashrc not found" in result.stderr
    assert not (case / "snow").exists()


def test_empty_and_non_manifold_surfaces_are_rejected(tmp_path: Path):
    empty = tmp_path / "empty.stl"
    empty.write_text("solid empty\nendsolid empty\n")
    with pytest.raises(SurfaceError, match="empty.stl"):
        load_closed_surface(empty)
    # Three triangles on one edge: a fin glued to a sheet.
    points = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], float)
    fins = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    path = tmp_path / "fins.stl"
    meshio.write(path, meshio.Mesh(points, [("triangle", fins)]))
    with pytest.raises(SurfaceError, match="fins.stl.*shared by more than two"):
        load_closed_surface(path)


def _write_boxes(path: Path, *boxes) -> Path:
    """Several boxes as separate shells of one STL, as a CAD export of unjoined parts does."""
    return write_binary_stl(path, *(box(lo, hi) for lo, hi in boxes))


def test_overlapping_boxes_in_one_stl_are_rejected_with_the_file_and_the_fix(tmp_path: Path):
    path = _write_boxes(tmp_path / "overlap.stl", ((0, 0, 0), (1, 1, 1)), ((0.5,) * 3, (1.5,) * 3))
    points, triangles = load_closed_surface(path, check_self_intersection=False)  # closed
    crossing = self_intersections(points, triangles)
    assert len(crossing) >= 6
    # The crossing triangles are the faces of each box that enter the other one.
    assert crossing.min() >= 0.0 and crossing.max() <= 1.5
    assert crossing.max(axis=(1, 2)).min() >= 1.0 and crossing.min(axis=(1, 2)).max() <= 0.5
    with pytest.raises(SurfaceError) as error:
        load_closed_surface(path)
    message = str(error.value)
    assert "overlap.stl: the surface intersects itself" in message
    assert f"{len(crossing)} of 24 triangles" in message
    assert "boolean union" in message and "its own entry in snowProperties objects" in message


def test_self_intersecting_surface_stops_a_run_before_any_work(case_factory):
    case = case_factory("flat", **TINY_FLAT)
    # A hut sunk into the ground slab, exported with the ground as one unjoined file.
    _write_boxes(
        case / "constant" / "triSurface" / "ground.stl",
        ((-1.5, -1.5, -0.5), (1.5, 1.5, 0.0)),
        ((-0.3, -0.3, -0.2), (0.3, 0.3, 0.5)),
    )
    with pytest.raises(SurfaceError, match="ground.stl: the surface intersects itself"):
        run_case(case, show_progress=False)
    assert not (case / "snow").exists()


def test_clean_closed_surfaces_pass_the_self_intersection_check(tmp_path: Path):
    apart = _write_boxes(tmp_path / "apart.stl", ((0, 0, 0), (1, 1, 1)), ((2, 0, 0), (3, 1, 1)))
    points, triangles = load_closed_surface(apart)
    assert len(triangles) == 24 and len(self_intersections(points, triangles)) == 0
    # A boolean union of the same overlapping shapes (gmsh OCC fuse) is clean.
    points, triangles = mesh_object(
        [Shape("sphere", (0, 0, 0), 1.0), Shape("box", (0.3, -0.5, -0.5), (1.5, 1.0, 1.0))], 0.1
    )
    union = tmp_path / "union.stl"
    meshio.write(union, meshio.Mesh(points, [("triangle", triangles)]))
    points, triangles = load_closed_surface(union)
    assert len(self_intersections(points, triangles)) == 0


@pytest.mark.parametrize("name", scene_names())
def test_builtin_scene_surfaces_do_not_intersect_themselves(tmp_path: Path, name: str):
    write_scene(tmp_path, name)
    for obj in load_properties(tmp_path).objects.values():
        points, triangles = load_closed_surface(
            tmp_path / TRI_SURFACE_DIR / obj.surface, check_self_intersection=False
        )
        assert len(self_intersections(points, triangles)) == 0, obj.surface


def test_the_coupler_cfd_surface_is_not_checked_for_self_intersection(tmp_path: Path):
    assert GENERATED_SURFACE == SURFACE_NAME
    boxes = ((0, 0, 0), (1, 1, 1)), ((0.5,) * 3, (1.5,) * 3)
    path = _write_boxes(tmp_path / GENERATED_SURFACE, *boxes)
    load_closed_surface(path)  # adaptive volumeToMesh output may cross by a fraction of a voxel
    with pytest.raises(SurfaceError, match="intersects itself"):
        load_closed_surface(path, check_self_intersection=True)


@pytest.mark.parametrize("factor, hint", [(1000.0, "millimetres"), (0.001, "Scale it by 1000")])
def test_model_in_the_wrong_unit(case_factory, factor, hint):
    case = case_factory("flat", **TINY_FLAT)
    path = case / TRI_SURFACE_DIR / "ground.stl"
    mesh = pv.read(path)
    mesh.points *= factor
    mesh.save(path)
    with pytest.raises(RunError, match=f"objects.ground \\(ground.stl\\) is .*{hint}"):
        run_case(case, show_progress=False)
    assert not (case / "snow").exists()


def test_object_out_of_the_windless_source_reach(case_factory):
    case = case_factory("flat", **TINY_FLAT)
    far = mesh_object([Shape("box", (6.0, 0.0, 0.0), (0.5, 0.5, 0.5))], 0.25)
    write_binary_stl(case / TRI_SURFACE_DIR / "far.stl", far)
    text = (case / "constant" / "snowProperties").read_text()
    text = text.replace("objects\n{", "objects\n{\n    far { surface far.stl; }", 1)
    (case / "constant" / "snowProperties").write_text(text)
    assert "far" in load_properties(case).objects
    with pytest.raises(RunError, match="objects.far \\(far.stl.*outside snowfall.source"):
        run_case(case, show_progress=False)


def test_more_ranks_than_cores_needs_a_hostfile(case_factory, monkeypatch, caplog):
    for name in checks.HOSTFILE_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    cores = os.cpu_count() or 1
    case = case_factory("flat", **TINY_FLAT)
    assert main(["run", str(case), "--np", str(cores + 1)]) == 2
    assert f"--np {cores + 1} is more than this machine's {cores} cores" in caplog.text
    assert "hostfile" in caplog.text
    assert not (case / "snow").exists()
    checks.check_ranks(cores)  # up to the cores: fine
    monkeypatch.setenv(checks.HOSTFILE_VARIABLES[0], "/etc/hosts")
    checks.check_ranks(cores + 1)  # other machines named: fine


def test_case_written_by_a_newer_version(case_factory):
    case = case_factory("flat", **TINY_FLAT)
    snow = case / "snow"
    snow.mkdir()
    stats = {"case": "flat", "caseFormat": checks.CASE_FORMAT + 1, "stages": [{"stage": 0}]}
    (snow / "stats.json").write_text(json.dumps(stats))
    with pytest.raises(RunError, match="stats.json: written by a newer Snowdrift"):
        run_case(case, resume=True, show_progress=False)
    assert json.loads((snow / "stats.json").read_text()) == stats  # left as it was


def test_runs_record_their_case_format(case_factory):
    case = case_factory("flat", **{**TINY_FLAT, "snowfall.stages": 1})
    stats = run_case(case, show_progress=False)
    assert stats["caseFormat"] == checks.CASE_FORMAT
    assert json.loads((case / "snow" / "stats.json").read_text())["caseFormat"] == 1
