"""SIGKILL `snowdrift run` at seeded random moments, resume, and compare with an unbroken run.

A tiny windy case (the cube scene at 1 m CFD cells, wind re-solved every stage, --np 1) is
run once uninterrupted: the reference. Then, per kill, a fresh copy of the case is started
and killed (SIGKILL to its process group; OpenFOAM dies with it) at a moment drawn from a
fixed seed: a stage and a fraction of the reference's duration of one phase (meshing, CFD,
sampling, core, writing). The phase is the one with the fewest kills so far (by where they
landed), so a kill that lands late, in the next phase, is made up by a later one. The phase
is read from the run's own output: the progress bar's "stage N: <phase>" and, inside the
wind phase, the stage's OpenFOAM working case (no log.simpleFoam yet: meshing; until the
wind is published as the stage's time directory: CFD; then sampling). The killed case is
resumed (`--resume`) to the end and must match the reference: stats.json volumes, depth.vti
arrays, and the .vdb files byte for byte outside the header's random UUID (so grid topology
and voxel values are identical).

    python -m benchmarks.bench_stress_kill [--kills 20] [--seed 15] [--quick]
        [--reuse] [--start N]   # keep the unbroken runs and the first N kills' results
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyvista as pv

from benchmarks.harness import RESULTS
from coupler.case import layout

PHASES = ("mesh", "cfd", "sample", "core", "write")
CASE_OVERRIDES = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.02,
    "wind.cellSize": 1.0,
    "wind.iterations": 20,
    "wind.sampleSpacing": 0.2,
    "wind.remeshTolerance": 0.0,  # re-solve every stage: CFD and sampling in each
    "levelSet.voxelSize": 0.05,
    "packages.radius": 0.1,
    "packages.minSlideRadius": 0.05,
}
# OpenVDB writes a random UUID into each file's header: magic (8 bytes), file version and
# library version (3 x 4), the grid-offsets flag (1), then 36 ASCII characters.
UUID_SLICE = slice(21, 57)
# The progress bar's postfix ("…, stage 1: wind (simpleFoam)]"), not the log lines.
POSTFIX = re.compile(r", stage (\d+): ([^\]]+)\]")


def make_case(path: Path) -> Path:
    from coupler.case.layout import install_template
    from coupler.case.scenes import write_scene
    from coupler.config import edit_properties

    if path.exists():
        shutil.rmtree(path)
    write_scene(path, "cube")
    install_template(path)
    edit_properties(path, CASE_OVERRIDES)
    return path


def command(case: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "coupler.cli", "run", str(case), "--np", "1", *extra]


class Monitor:
    """Follows a running `snowdrift run`: its current (stage, phase) from its output."""

    def __init__(self, case: Path, proc: subprocess.Popen) -> None:
        self.case, self.proc = case, proc
        self.postfix: tuple[int, str] | None = None
        self.text: list[str] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        buffer = ""
        fd = self.proc.stderr.fileno()
        while True:
            chunk = os.read(fd, 4096)  # what is there: a buffered read would wait for more
            if not chunk:
                return
            buffer += chunk.decode(errors="replace")
            *parts, buffer = re.split(r"[\r\n]", buffer)
            self.text += parts
            # tqdm ends a redraw with no newline ("\r" starts the next one): the bar now on
            # screen is the unfinished tail, and during the wind nothing follows it for long.
            for part in [*parts, buffer]:
                for stage, name in POSTFIX.findall(part):
                    self.postfix = (int(stage), name.strip())

    def phase(self) -> tuple[int, str] | None:
        if self.postfix is None:
            return None
        stage, name = self.postfix
        if name.startswith("mesh"):
            return stage, "mesh"
        if name.startswith("wind"):
            if (self.case / layout.time_name(stage)).is_dir():
                return stage, "sample"  # the solve is published (after postProcess)
            if not (layout.wind_work_dir(self.case, stage) / "log.simpleFoam").is_file():
                return stage, "mesh"  # snappyHexMesh, checkMesh
            return stage, "cfd"
        if name.startswith(("snow packages", "erosion")):
            return stage, "core"
        if name.startswith("write"):
            return stage, "write"
        return stage, name


def run_to_end(case: Path, *extra: str) -> float:
    start = time.perf_counter()
    done = subprocess.run(command(case, *extra), capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(
            f"{case}: snowdrift run {' '.join(extra)} failed:\n{done.stderr[-3000:]}"
        )
    return time.perf_counter() - start


def outputs(case: Path) -> dict:
    stats = json.loads((case / "snow" / "stats.json").read_text())
    out = {"volumes": [s["volume"] for s in stats["stages"]], "depth": [], "vdb": []}
    for s in stats["stages"]:
        stage = case / "snow" / f"stage_{s['stage']:04d}"
        out["depth"].append(np.asarray(pv.read(stage / "depth.vti").point_data["depth"]))
        data = bytearray((stage / "snow.vdb").read_bytes())
        data[UUID_SLICE] = b"-" * 36
        out["vdb"].append(bytes(data))
    return out


def differences(got: dict, ref: dict) -> list[str]:
    diffs = []
    if got["volumes"] != ref["volumes"]:
        diffs.append("stats.json volumes differ")
    for i, (a, b) in enumerate(zip(got["depth"], ref["depth"], strict=True)):
        if not np.array_equal(a, b):
            diffs.append(f"stage {i} depth.vti differs (max {np.abs(a - b).max():.3g} m)")
    for i, (a, b) in enumerate(zip(got["vdb"], ref["vdb"], strict=True)):
        if a != b:
            diffs.append(f"stage {i} snow.vdb differs")
    if len(got["volumes"]) != len(ref["volumes"]):
        diffs.append(f"{len(got['volumes'])} stages, reference {len(ref['volumes'])}")
    return diffs


def processes_in(case: Path) -> list[str]:
    """'PID command' of every process whose working directory is inside ``case``."""
    found = []
    root = str(case.resolve())
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cwd = os.readlink(entry / "cwd")
            if cwd == root or cwd.startswith(root + "/"):
                found.append(f"{entry.name} {(entry / 'comm').read_text().strip()}")
        except OSError:
            continue
    return found


def order(at: tuple[int, str]) -> tuple[int, int]:
    """Position of (stage, phase) in a run; a phase not in PHASES sorts first."""
    return at[0], PHASES.index(at[1]) if at[1] in PHASES else -1


def next_phase(i: int, rows: list[dict]) -> str:
    """The phase with the fewest kills so far (where they landed), first from ``i % 5`` on:
    the plain cycle over PHASES while every kill lands where it was aimed."""
    landed = [r["killedAt"][1] for r in rows if r["killedAt"]]
    cycle = [PHASES[(i + k) % len(PHASES)] for k in range(len(PHASES))]
    return min(cycle, key=landed.count)


def kill_once(case: Path, target: tuple[int, str], delay: float, timeout: float) -> dict:
    proc = subprocess.Popen(
        command(case),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    monitor = Monitor(case, proc)
    entered = None
    start = time.perf_counter()
    actual = None
    seen: list = []  # the phases observed, with seconds since the start
    try:
        while proc.poll() is None and time.perf_counter() - start < timeout:
            now = monitor.phase()
            if now is not None and (not seen or seen[-1][1] != list(now)):
                seen.append([round(time.perf_counter() - start, 2), list(now)])
            if entered is None and now is not None and order(now) >= order(target):
                entered = time.perf_counter()
            # At the drawn delay, or at once if the phase ended sooner than in the reference
            # (the machine's load varies): the phase killed in is recorded either way.
            late = entered is not None and now is not None and order(now) > order(target)
            if entered is not None and (time.perf_counter() - entered >= delay or late):
                actual = monitor.phase()
                os.killpg(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None and actual is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    # Nothing of the killed run may survive it: OpenFOAM runs in its own session, so look
    # for any process working in the case.
    time.sleep(1.0)
    survivors = processes_in(case)
    return {
        "killedAt": actual,
        "seconds": time.perf_counter() - start,
        "finishedFirst": actual is None,
        "survivors": survivors,
        "phasesSeen": seen,
    }


def unbroken(path: Path, reuse: bool) -> tuple[Path, float]:
    """An uninterrupted run (kept from an earlier call if ``reuse`` and it completed)."""
    record = path / "seconds.txt"
    if reuse and record.is_file():
        return path, float(record.read_text())
    make_case(path)
    seconds = run_to_end(path)
    record.write_text(f"{seconds}\n")
    return path, seconds


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--seed", type=int, default=15)
    parser.add_argument("--work", default="/tmp/snowdrift-bench-kill")
    parser.add_argument("--quick", action="store_true", help="5 kills, one per phase")
    parser.add_argument("--reuse", action="store_true", help="keep completed unbroken runs")
    parser.add_argument("--start", type=int, default=0, help="keep the first kills' results")
    args = parser.parse_args()
    if args.quick:
        args.kills = min(args.kills, len(PHASES))
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    RESULTS.mkdir(parents=True, exist_ok=True)

    reference, ref_seconds = unbroken(work / "reference", args.reuse)
    ref = outputs(reference)
    stats = json.loads((reference / "snow" / "stats.json").read_text())
    durations = {(s["stage"], k): v for s in stats["stages"] for k, v in s["seconds"].items()}
    # The same case run again must match too, or "identical" would mean nothing.
    again, _ = unbroken(work / "again", args.reuse)
    repeat = differences(outputs(again), ref)

    rng = np.random.default_rng(args.seed)
    rows = []
    if args.start and (RESULTS / "stress_kill.json").is_file():
        rows = json.loads((RESULTS / "stress_kill.json").read_text())["kills"][: args.start]
    for i in range(args.kills):
        phase = next_phase(i, rows)
        stage = int(rng.integers(0, len(stats["stages"])))
        fraction = float(rng.uniform(0.05, 0.95))
        delay = fraction * durations.get((stage, phase), 0.0)
        if i < len(rows):
            continue
        case = make_case(work / f"kill_{i:02d}")
        kill = kill_once(case, (stage, phase), delay, timeout=20 * ref_seconds)
        resume_seconds = run_to_end(case, "--resume")
        diffs = differences(outputs(case), ref)
        row = {
            "kill": i,
            "target": [stage, phase],
            "delay": delay,
            **kill,
            "resumeSeconds": resume_seconds,
            "differences": diffs,
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
        (RESULTS / "stress_kill.json").write_text(
            json.dumps(
                {
                    "seed": args.seed,
                    "referenceSeconds": ref_seconds,
                    "repeatDifferences": repeat,
                    "byPhase": by_phase(rows),
                    "kills": rows,
                },
                indent=2,
            )
            + "\n"
        )
        shutil.rmtree(case)
    bad = [r for r in rows if r["differences"] or r["survivors"]]
    counts = by_phase(rows)
    print(json.dumps({"kills": len(rows), "byPhase": counts, "failed": len(bad), "repeat": repeat}))
    return 1 if bad or repeat else 0


def by_phase(rows: list[dict]) -> dict[str, int]:
    """Kills per phase they landed in (a run that finished first counts in none)."""
    return {p: sum(1 for r in rows if r["killedAt"] and r["killedAt"][1] == p) for p in PHASES}


if __name__ == "__main__":
    sys.exit(main())
