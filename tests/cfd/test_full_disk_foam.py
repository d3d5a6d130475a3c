"""The disk fills while OpenFOAM writes: snappyHexMesh's mesh or simpleFoam's time directory.

The smallest windy case (the cube, the wind re-solved in stage 1) runs on a tmpfs. After
stage 0, as soon as stage 1's application has started, the filesystem is filled to leave
room for the application's log but not for what it writes. The run stops with an error
naming the step and its log; stage 0's outputs, stats.json and stage 0's wind (time 1) are
byte for byte as they were; once space is back, `--resume` completes the run.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from coupler.case.layout import stage_dir, time_name, wind_work_dir
from coupler.loop.stages import StageLoop, file_sha1, run_case
from coupler.wind.foam_run import FoamError
from tests.helpers.cases import TINY_CUBE, make_case
from tests.helpers.disk import fill, tmpfs

WINDY = {**TINY_CUBE, "wind.remeshTolerance": 0.0}  # stage 1 meshes and solves again
# Free space left once the application runs: its log (50 kB for snappyHexMesh, 30 kB for
# simpleFoam here) fits, the mesh (about 1.5 MB) or the time directory (about 1.2 MB) does not.
LOG_ROOM = 256 * 1024


def completed(case: Path) -> dict[str, str]:
    """SHA-1 of stats.json and of every file of stage 0: its outputs and its wind time."""
    files = [case / "snow" / "stats.json"]
    for folder in (stage_dir(case, 0), case / time_name(0)):
        files += sorted(p for p in folder.rglob("*") if p.is_file())
    return {str(p.relative_to(case)): file_sha1(p) for p in files}


class FillWhenStarted(threading.Thread):
    """Fills the filesystem once ``log`` (the application's log) exists."""

    def __init__(self, log: Path, mount: Path) -> None:
        super().__init__(daemon=True)
        self.log, self.mount = log, mount
        self.filler: Path | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            if self.log.is_file():
                self.filler = fill(self.mount, LOG_ROOM)
                return
            time.sleep(0.005)


@pytest.mark.parametrize("app", ["snappyHexMesh", "simpleFoam"])
def test_disk_fills_while_openfoam_writes(tmp_path, app):
    with tmpfs(tmp_path / "fs", "128m") as mount:
        case = make_case(mount / "cube", "cube", WINDY)
        watch = FillWhenStarted(wind_work_dir(case, 1) / f"log.{app}", mount)
        saved: dict = {}

        def after(record) -> None:  # a coupler.loop.record.StageRecord
            if record.stage == 0:
                saved["completed"] = completed(case)
                watch.start()

        try:
            with pytest.raises(FoamError) as error:
                StageLoop(case, show_progress=False).run(on_stage=after)
        finally:
            watch.stop.set()
            watch.join()
        assert watch.filler is not None, f"log.{app} never appeared"
        message = str(error.value)
        assert error.value.step == app, message
        assert error.value.log == wind_work_dir(case, 1) / f"log.{app}"
        assert f"log: {error.value.log}" in message
        assert "No space left on device" in message and "--resume" in message
        assert completed(case) == saved["completed"]  # stage 0 and the stats untouched

        watch.filler.unlink()  # space is back
        final = run_case(case, resume=True, show_progress=False)
        assert [s["stage"] for s in final["stages"]] == [0, 1]
        assert final["stages"][1]["remeshed"] is True
