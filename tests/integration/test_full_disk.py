"""A real small filesystem that fills up, or turns read-only, in the middle of a run.

The case lives on a tmpfs mounted for the test (the ``small_fs`` fixture). After stage 0
completes the filesystem is filled (or remounted read-only); stage 1 must fail with an
OSError naming the file, leave stage 0 and stats.json exactly as they were, and `--resume`
must finish the run once space is back. The same during OpenFOAM's own writes:
tests/cfd/test_full_disk_foam.py.
"""

from __future__ import annotations

import errno
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coupler.case.layout import stage_dir
from coupler.loop.stages import StageLoop, file_sha1, run_case
from tests.helpers.cases import TINY_FLAT, make_case
from tests.helpers.disk import PAGE, du, fill


def state(case: Path) -> tuple[str, str]:
    return (case / "snow" / "stats.json").read_text(), file_sha1(stage_dir(case, 0) / "snow.vdb")


@pytest.mark.parametrize("where", ["vdb", "stats"])
def test_disk_fills_during_a_stage(small_fs, where):
    case = make_case(small_fs / "flat", "flat", TINY_FLAT)
    saved: dict = {}

    def after(entry) -> None:  # a coupler.loop.record.StageRecord
        if entry.stage == 0:
            saved["state"] = state(case)
            # "vdb": nothing left, the stage's first file (snow.vdb) fails. "stats": room
            # for the stage folder (stage 1 is about stage 0's size) but not for stats.json.
            keep = 0 if where == "vdb" else du(stage_dir(case, 0)) + 16 * PAGE
            saved["filler"] = fill(small_fs, keep)

    with pytest.raises(OSError) as error:
        StageLoop(case, show_progress=False).run(on_stage=after)
    assert error.value.errno == errno.ENOSPC, error.value
    assert error.value.filename.endswith("snow.vdb" if where == "vdb" else "stats.json")
    assert state(case) == saved["state"]  # stage 0 and the stats untouched
    stats = json.loads((case / "snow" / "stats.json").read_text())
    assert [s["stage"] for s in stats["stages"]] == [0]
    saved["filler"].unlink()  # space is back
    final = run_case(case, resume=True, show_progress=False)
    assert [s["stage"] for s in final["stages"]] == [0, 1]
    assert not [p for p in (case / "snow").rglob(".*") if p.name != ".snowdrift.lock"]


def test_read_only_mount_during_a_stage(small_fs, caplog):
    case = make_case(small_fs / "flat", "flat", TINY_FLAT)
    saved: dict = {}

    def after(entry) -> None:  # a coupler.loop.record.StageRecord
        if entry.stage == 0:
            saved["state"] = state(case)
            subprocess.run(["mount", "-o", "remount,ro", str(small_fs)], check=True)

    with pytest.raises(OSError) as error:
        StageLoop(case, show_progress=False).run(on_stage=after)
    assert error.value.errno == errno.EROFS, error.value
    assert state(case) == saved["state"]
    # The command line says what happened and what to do.
    from coupler.cli import main

    assert main(["run", str(case), "--resume"]) == 2
    assert "Read-only file system" in caplog.text and "--resume" in caplog.text
    subprocess.run(["mount", "-o", "remount,rw", str(small_fs)], check=True)
    final = run_case(case, resume=True, show_progress=False)
    assert [s["stage"] for s in final["stages"]] == [0, 1]


def test_cli_reports_a_full_disk(small_fs):
    case = make_case(small_fs / "flat", "flat", TINY_FLAT)
    filler = fill(small_fs, 0)
    done = subprocess.run(
        [sys.executable, "-m", "coupler.cli", "run", str(case)], capture_output=True, text=True
    )
    assert done.returncode == 2, done.stderr
    assert "No space left on device" in done.stderr and "Traceback" not in done.stderr
    filler.unlink()
    assert (
        subprocess.run(
            [sys.executable, "-m", "coupler.cli", "run", str(case), "--resume"]
        ).returncode
        == 0
    )
    shutil.rmtree(case)
