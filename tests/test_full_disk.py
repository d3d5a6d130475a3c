"""A real small filesystem that fills up, or turns read-only, in the middle of a run.

The case lives on a tmpfs mounted for the test (CI runs as root, so file modes would not
stop a write; a mount does). After stage 0 completes the filesystem is filled (or remounted
read-only); stage 1 must fail with an OSError naming the file, leave stage 0 and stats.json
exactly as they were, and `--resume` must finish the run once space is back.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from coupler.case.layout import stage_dir
from coupler.case.scenes import write_scene
from coupler.config import edit_properties
from coupler.loop.stages import StageLoop, file_sha1, run_case

TINY = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.02,
    "levelSet.voxelSize": 0.03,
    "packages.radius": 0.06,
    "packages.minSlideRadius": 0.04,
}
PAGE = 4096


@pytest.fixture
def small_fs(tmp_path):
    mount = tmp_path / "fs"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip() or 'not root'})")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def fill(mount: Path, keep: int) -> Path:
    """Leave only ``keep`` bytes free on ``mount`` (tmpfs allocates whole pages)."""
    filler = mount / "filler"
    free = os.statvfs(mount).f_bavail * os.statvfs(mount).f_frsize
    with open(filler, "wb") as f:
        try:
            f.truncate(0)
            block = b"\0" * (1 << 20)
            left = max(free - keep, 0)
            while left > 0:
                left -= f.write(block[: min(len(block), left)])
            f.flush()
            os.fsync(f.fileno())
        except OSError as error:
            assert error.errno == errno.ENOSPC
    return filler


def state(case: Path) -> tuple[str, str]:
    return (case / "snow" / "stats.json").read_text(), file_sha1(stage_dir(case, 0) / "snow.vdb")


def du(path: Path) -> int:
    return sum(-(-p.stat().st_size // PAGE) * PAGE for p in path.rglob("*") if p.is_file())


@pytest.mark.parametrize("where", ["vdb", "stats"])
def test_disk_fills_during_a_stage(small_fs, where):
    case = small_fs / "flat"
    write_scene(case, "flat")
    edit_properties(case, TINY)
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
    case = small_fs / "flat"
    write_scene(case, "flat")
    edit_properties(case, TINY)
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
    case = small_fs / "flat"
    write_scene(case, "flat")
    edit_properties(case, TINY)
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
