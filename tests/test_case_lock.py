"""One run per case: a second `snowdrift run` refuses at once naming the first's process;
a lock left by a killed run is stale and taken over; neither run corrupts the case."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from coupler.case.lock import LOCK_FILE, case_lock
from coupler.cli import main
from coupler.errors import RunError
from coupler.loop.stages import run_case

TINY = {
    "snowfall.stages": 6,
    "snowfall.depth": 0.02,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
}


def start_run(case: Path, *args: str) -> subprocess.Popen:
    """`snowdrift run CASE` in its own process group (so one killpg stops all of it)."""
    return subprocess.Popen(
        [sys.executable, "-m", "coupler.cli", "run", str(case), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def wait_for_lock(case: Path, pid: int, timeout: float = 60.0) -> None:
    lock = case / LOCK_FILE
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if lock.is_file() and lock.read_text().startswith(f"{pid}\n"):
            return
        time.sleep(0.05)
    raise AssertionError(f"run {pid} never took the lock")


def test_second_run_refuses_at_once_and_a_killed_run_leaves_a_stale_lock(case_factory, caplog):
    case = case_factory("flat", **TINY)
    first = start_run(case)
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


def test_lock_of_a_dead_process_is_recognised_as_stale(tmp_path, caplog):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_FILE).write_text(f"{dead.pid}\nsnowdrift run (old)\n")
    with caplog.at_level(logging.INFO, logger="snowdrift"), case_lock(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().startswith(f"{os.getpid()}\n")
    assert f"of process {dead.pid} (no longer running)" in caplog.text


def test_lock_is_exclusive_between_processes(tmp_path):
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pathlib import Path; from coupler.case.lock import case_lock\n"
            "with case_lock(Path(sys.argv[1])):\n    print('held', flush=True); time.sleep(60)",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunError, match=f"process {holder.pid}"), case_lock(tmp_path):
            pass
    finally:
        holder.kill()
        holder.wait()
    with case_lock(tmp_path):  # free again once the holder is gone
        pass
