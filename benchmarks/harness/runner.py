"""One benchmark run in a fresh Python process, so that each point reports its own peak RSS."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.harness import ROOT
from benchmarks.harness.cases import make_case
from benchmarks.harness.record import Run, read_depth


def peak_rss_mib() -> float:
    """Peak resident set size of this process [MiB] (VmHWM, else ru_maxrss)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child_main(case_dir: str) -> None:
    """Run one case and print one JSON line: wall seconds, peak RSS (self and children)."""
    from coupler.loop.stages import run_case

    start = time.perf_counter()
    run_case(Path(case_dir), show_progress=False)
    wall = time.perf_counter() - start
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    print(
        "BENCH_RESULT "
        + json.dumps({"wall": wall, "peakRssMiB": peak_rss_mib(), "childPeakRssMiB": children})
    )


def run_in_child(case: Path, label: str = "") -> dict[str, float]:
    """Run ``case`` in a fresh Python process from the top of the checkout; return what it
    measured: ``wall`` seconds of the stage loop, ``peakRssMiB``, ``childPeakRssMiB``."""
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks.harness.runner", "run", str(case)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("BENCH_RESULT ")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(
            f"{label or case}: run failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
        )
    return json.loads(lines[-1].split(" ", 1)[1])


def run_point(
    scene: str,
    overrides: dict[str, Any],
    work: Path,
    name: str | None = None,
    keep: bool = False,
) -> Run:
    """Write and run one case in a fresh Python process; return its :class:`Run`."""
    name = name or "_".join(f"{k.split('.')[-1]}{v}" for k, v in overrides.items()) or scene
    case = make_case(Path(work) / f"{scene}-{name}", scene, overrides)
    load = os.getloadavg()
    info = run_in_child(case, f"{scene} {overrides}")
    stats = json.loads((case / "snow" / "stats.json").read_text())
    last = stats["stages"][-1]["stage"]
    depth, origin, spacing = read_depth(case / "snow" / f"stage_{last:04d}" / "depth.vti")
    from coupler.config import load_properties

    props = load_properties(case)
    src = props.snowfall.source
    corners = np.array([src.origin]) + np.array([[0, 0], [1, 0], [0, 1], [1, 1]]) @ np.array(
        [src.u, src.v]
    )
    run = Run(
        scene,
        dict(overrides),
        stats,
        info["wall"],
        info["peakRssMiB"],
        info["childPeakRssMiB"],
        depth,
        origin,
        spacing,
        tuple(round(x, 2) for x in load),
        props.snowfall.depth,
        (
            *(float(c) for c in corners.min(axis=0)[:2]),
            *(float(c) for c in corners.max(axis=0)[:2]),
        ),
    )
    if not keep:
        shutil.rmtree(case, ignore_errors=True)
    return run


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "run":
        _child_main(sys.argv[2])
    else:
        print("usage: python -m benchmarks.harness.runner run CASE_DIR", file=sys.stderr)
        sys.exit(2)
