"""The windless stage loop end to end: outputs load in pyvista, volumes close, resume is exact,
and one run per case (a second refuses at once, a killed run's lock is stale)."""

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from coupler.case.lock import LOCK_FILE
from coupler.cli import main
from coupler.errors import RunError
from coupler.loop.stages import run_case
from tests.helpers.cases import TINY_FLAT
from tests.helpers.volumes import closes

STILL_AIR = {
    "snowfall.stages": 3,
    "snowfall.depth": 0.05,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
}


def test_still_air_run_writes_every_output(case_factory):
    case = case_factory("overhang", **STILL_AIR)
    stats = run_case(case, show_progress=False)
    assert [s["stage"] for s in stats["stages"]] == [0, 1, 2]
    on_disk = json.loads((case / "snow" / "stats.json").read_text())
    assert on_disk == stats
    for entry in stats["stages"]:
        assert closes(entry["volume"]) < 1e-3
        assert 0.0 <= entry["volume"]["packed"] <= entry["volume"]["deposited"]  # part of it
        assert entry["remeshed"] is False and entry["cells"] == 0  # no wind: no OpenFOAM
        assert set(entry["seconds"]) == {"mesh", "cfd", "sample", "core", "write"}
    stage = case / "snow" / "stage_0002"
    surface = pv.read(stage / "surface.vtp")
    assert surface.n_cells > 0 and "depth" in surface.point_data
    assert pv.read(stage / "surface.ply").n_cells == surface.n_cells
    depth = pv.read(stage / "depth.vti")
    assert depth.dimensions[2] == 1 and depth.point_data["depth"].max() > 0.0
    series = pv.get_reader(case / "snow" / "snow.pvd")
    assert list(series.time_values) == [1.0, 2.0, 3.0]


def test_measured_snow_volume_matches_deposited(case_factory):
    # The level set's snow volume is summed with the ramp Heaviside the deposits' gains are
    # measured with, so it holds what was deposited to the ledger's 1e-3. The depth raster
    # (column lengths, 0.05 m = 3.3 voxels a stage) misses the walls' snow: within 5 %.
    resolved = {
        "levelSet.voxelSize": 0.015,
        "packages.radius": 0.045,
        "packages.minSlideRadius": 0.03,
    }
    case = case_factory("overhang", **{**STILL_AIR, **resolved})
    stages = run_case(case, show_progress=False)["stages"]
    for entry in stages:
        assert entry["volume"]["levelSet"] == pytest.approx(entry["volume"]["deposited"], rel=1e-3)
    depth = pv.read(case / "snow" / "stage_0002" / "depth.vti")
    total = sum(s["volume"]["deposited"] for s in stages)
    raster = depth.point_data["depth"].sum() * depth.spacing[0] * depth.spacing[1]
    assert raster == pytest.approx(total, rel=0.05)


def test_existing_results_are_not_overwritten(case_factory):
    case = case_factory("flat", **{"snowfall.stages": 1, "snowfall.depth": 0.02})
    run_case(case, show_progress=False)
    with pytest.raises(RunError, match="--resume"):
        run_case(case, show_progress=False)


def _run_cli(case: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "coupler.cli", "run", str(case), *extra],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group: SIGKILL takes its children too
    )


def test_resume_after_sigkill_ends_where_an_uninterrupted_run_ends(case_factory):
    whole = case_factory("overhang", name="whole", **STILL_AIR)
    killed = case_factory("overhang", name="killed", **STILL_AIR)
    run_case(whole, show_progress=False)

    process = _run_cli(killed)
    stats_file = killed / "snow" / "stats.json"
    deadline = time.time() + 300
    while time.time() < deadline:  # kill it during stage 1, after stage 0 landed
        if stats_file.is_file() and len(json.loads(stats_file.read_text())["stages"]) == 1:
            break
        time.sleep(0.05)
    time.sleep(0.3)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    landed = json.loads(stats_file.read_text())["stages"]
    assert 1 <= len(landed) < 3, "the kill must land mid-run"

    resumed = _run_cli(killed, "--resume")
    assert resumed.wait(timeout=600) == 0, resumed.stderr.read().decode()[-2000:]

    a = json.loads((whole / "snow" / "stats.json").read_text())["stages"]
    b = json.loads(stats_file.read_text())["stages"]
    assert [s["volume"] for s in a] == [s["volume"] for s in b]
    for stage in range(3):
        da = pv.read(whole / "snow" / f"stage_{stage:04d}" / "depth.vti").point_data["depth"]
        db = pv.read(killed / "snow" / f"stage_{stage:04d}" / "depth.vti").point_data["depth"]
        np.testing.assert_array_equal(da, db)


def wait_for_lock(case: Path, pid: int, timeout: float = 60.0) -> None:
    lock = case / LOCK_FILE
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if lock.is_file() and lock.read_text().startswith(f"{pid}\n"):
            return
        time.sleep(0.05)
    raise AssertionError(f"run {pid} never took the lock")


def test_second_run_refuses_at_once_and_a_killed_run_leaves_a_stale_lock(case_factory, caplog):
    case = case_factory("flat", **{**TINY_FLAT, "snowfall.stages": 6})
    first = _run_cli(case)
    try:
        wait_for_lock(case, first.pid)
        start = time.monotonic()
        with pytest.raises(RunError, match=f"process {first.pid} .*already working on this case"):
            run_case(case, show_progress=False)
        assert time.monotonic() - start < 2.0  # at once: before loading any surface
        assert main(["clean", str(case)]) == 2  # nor can a clean pull the case away
        assert f"process {first.pid}" in caplog.text and f"kill {first.pid}" in caplog.text
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    # The kernel dropped the killed run's flock; its PID is still in the file.
    assert (case / LOCK_FILE).read_text().startswith(f"{first.pid}\n")
    with caplog.at_level(logging.INFO, logger="snowdrift"):
        stats = run_case(case, resume=True, show_progress=False)
    assert f"stale lock {case / LOCK_FILE} of process {first.pid}" in caplog.text
    assert [s["stage"] for s in stats["stages"]] == list(range(6))
    saved = json.loads((case / "snow" / "stats.json").read_text())
    assert [s["stage"] for s in saved["stages"]] == list(range(6))
    assert not (case / LOCK_FILE).exists()  # a finished run leaves no lock
