"""Study scaling: an 8-direction ``houses`` study on the machine's Dask workers, its wall time
against the sum of its members' serial times.

The same study runs twice from clean members: first on one worker (each member alone on
the machine: its serial time), then on a LocalCluster of ``cores // np`` workers. Speed-up =
Σ serial member times / parallel wall time; the target is ≥ 0.7 × workers. Scheduling costs
(cluster start, the members' process start, the combiner) are inside the wall time. Writes
benchmarks/results/study.json. ``--quick`` skips it (sixteen CFD runs have no short version
within the quick suite's budget).

Timings only mean something on a quiet machine: the script refuses to run when the load
average is above a quarter of the cores (``--force`` runs anyway and records the load).

    python -m benchmarks.bench_study [--force]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

from benchmarks.harness.cases import work_dir
from benchmarks.harness.results import write_results
from coupler.study.dictionary import STUDY_DICT
from coupler.study.members import MEMBERS_DIR
from coupler.study.project import edit_properties, install_template, write_scene
from coupler.study.runner import machine_cores, run_study

DIRECTIONS = [0, 45, 90, 135, 180, 225, 270, 315]


SETTINGS = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.03,  # a few thousand 0.15 m packages: the CFD dominates, as in studies
    "levelSet.voxelSize": 0.1,
    "packages.radius": 0.15,
    "packages.minSlideRadius": 0.1,
    "wind.iterations": 150,
    "wind.sampleSpacing": 0.5,
}


def make_study(path: Path) -> Path:
    write_scene(path, "houses")
    install_template(path)
    edit_properties(path, SETTINGS)
    rows = " ".join(f"({d} 5 1)" for d in DIRECTIONS)
    (path / STUDY_DICT).write_text(f"FoamFile {{ object studyDict; }}\nwindRose ({rows});\n")
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip (snowdrift bench --quick)")
    parser.add_argument("--force", action="store_true", help="run even on a loaded machine")
    args = parser.parse_args()
    if args.quick:
        print("bench_study.py: skipped with --quick (16 houses CFD runs)")
        return 0
    cores = len(machine_cores())
    load = os.getloadavg()[0]
    if load > cores / 4 and not args.force:
        print(
            f"bench_study: load average {load:.1f} on {cores} cores: the timings would measure "
            "the other jobs. Run it on a quiet machine (or with --force)"
        )
        return 0
    root = work_dir("study")
    try:
        study = make_study(root / "houses")
        start = time.perf_counter()
        serial = run_study(study, workers=1, show_progress=False)
        serial_wall = time.perf_counter() - start
        shutil.rmtree(study / MEMBERS_DIR)
        start = time.perf_counter()
        parallel = run_study(study, show_progress=False)
        wall = time.perf_counter() - start
        if serial.failed or parallel.failed:
            print("bench_study: members failed:", {**serial.failed, **parallel.failed})
            return 1
        member_sum = sum(serial.seconds.values())
        speedup = member_sum / wall
        data = {
            "members": len(serial.seconds),
            "workers": parallel.workers,
            "serialMemberSeconds": {k: round(v, 2) for k, v in serial.seconds.items()},
            "serialSumSeconds": round(member_sum, 2),
            "serialWallSeconds": round(serial_wall, 2),
            "parallelWallSeconds": round(wall, 2),
            "parallelMemberSeconds": {k: round(v, 2) for k, v in parallel.seconds.items()},
            "speedup": round(speedup, 3),
            "efficiency": round(speedup / parallel.workers, 3),
            "target": 0.7,
            "loadAverageAtStart": round(load, 2),
        }
        print(
            f"bench_study: {data['members']} members, Σ serial {member_sum:.0f} s, wall "
            f"{wall:.0f} s on {parallel.workers} workers: speed-up {speedup:.2f} "
            f"({data['efficiency']:.0%} of the workers; target 70 %)"
        )
        write_results("study", data, quick=False)
        return 0 if data["efficiency"] >= 0.7 else 1
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
