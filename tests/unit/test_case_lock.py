"""The case lock on its own: a lock whose process died is recognised as stale, and a held lock
excludes every other process. Two real runs on one case: tests/integration/test_stage_loop.py."""

from __future__ import annotations

import logging
import os
import subprocess
import sys

import pytest

from coupler.case.lock import LOCK_FILE, case_lock
from coupler.errors import RunError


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
