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

import coupler.stages
from coupler.errors import RunError
from coupler.stages import run_case
from coupler.surfaces import SurfaceError, load_closed_surface

TINY = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.02,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
}


def test_source_outside_a_windless_scene_is_rejected(case_factory):
    case = case_factory("flat", **TINY, **{"snowfall.source.origin": [10.0, 10.0, 1.0]})
    with pytest.raises(RunError, match="snowfall.source.*no package could land"):
        run_case(case, show_progress=False)
    assert not (case / "snow").exists()


def test_source_below_the_scene_is_rejected(case_factory):
    case = case_factory("flat", **TINY, **{"snowfall.source.origin": [-1.0, -1.0, -3.0]})
    with pytest.raises(RunError, match="below the bottom of the scene"):
        run_case(case, show_progress=False)


def test_resume_refuses_changed_inputs_and_foreign_vdb(case_factory):
    case = case_factory("flat", **{**TINY, "snowfall.stages": 3})
    other = case_factory("flat", name="other", **TINY, **{"seed": 7})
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
    case = case_factory("flat", **TINY)
    real_write = coupler.stages.write_mesh
    calls = {"n": 0}

    def failing_write(mesh, path):
        calls["n"] += 1
        if calls["n"] == 5:  # during stage 1's outputs
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real_write(mesh, path)

    monkeypatch.setattr(coupler.stages, "write_mesh", failing_write)
    with pytest.raises(OSError, match="No space left"):
        run_case(case, show_progress=False)
    stats = json.loads((case / "snow" / "stats.json").read_text())
    assert [s["stage"] for s in stats["stages"]] == [0]
    assert sorted(p.name for p in (case / "snow").iterdir()) == [
        "snow.pvd",
        "stage_0000",
        "stats.json",
    ]  # no half-written stage_0001
    monkeypatch.setattr(coupler.stages, "write_mesh", real_write)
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
