"""Every built-in scene with its shipped settings, end to end: stages, cells, voxels, and
seconds per phase. Writes benchmarks/results/scenes.json and scenes.md (the README table).

    python -m benchmarks.bench_scenes [--quick] [--only NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from benchmarks.harness import RESULTS
from coupler.case.scenes import scene_names, write_scene
from coupler.loop.stages import run_case

QUICK = ("flat", "sphere", "overhang")


def run_scene(name: str, work: Path) -> dict:
    case = work / name
    write_scene(case, name)
    start = time.perf_counter()
    stats = run_case(case, show_progress=False)
    wall = time.perf_counter() - start
    stages = stats["stages"]
    seconds = {k: round(sum(s["seconds"][k] for s in stages), 1) for k in stages[0]["seconds"]}
    emitted = sum(s["volume"]["emitted"] for s in stages)
    return {
        "scene": name,
        "stages": len(stages),
        "cells": max(s["cells"] for s in stages),
        "voxels": stages[-1]["voxels"],
        "packages": sum(s["packages"] for s in stages),
        "remeshed": sum(s["remeshed"] for s in stages),
        "seconds": seconds,
        "wall": round(wall, 1),
        "depositedFraction": sum(s["volume"]["deposited"] for s in stages) / emitted,
        "discardedFraction": sum(s["volume"]["discarded"] for s in stages) / emitted,
        "maxSlopeDeg": max(s["maxSlopeDeg"] for s in stages),
        "slopeBoundDeg": 90.0 - stages[0]["thetaAORDeg"],
    }


def markdown(rows: list[dict]) -> str:
    lines = [
        "| scene | stages | cells | voxels | packages | mesh s | cfd s | sample s | core s "
        "| write s | total s | deposited | discarded | max slope / bound |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        s = r["seconds"]
        lines.append(
            f"| `{r['scene']}` | {r['stages']} | {r['cells']:,} | {r['voxels']:,} | "
            f"{r['packages']:,} | {s['mesh']} | {s['cfd']} | {s['sample']} | {s['core']} | "
            f"{s['write']} | {r['wall']} | {r['depositedFraction']:.1%} | "
            f"{r['discardedFraction']:.2%} | {r['maxSlopeDeg']:.0f}° / {r['slopeBoundDeg']:.0f}° |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="only the windless scenes")
    parser.add_argument("--only", help="one scene")
    args = parser.parse_args()
    names = [args.only] if args.only else list(QUICK if args.quick else scene_names())
    work = Path(tempfile.mkdtemp(prefix="bench_scenes_"))
    rows = []
    try:
        for name in names:
            row = run_scene(name, work)
            rows.append(row)
            print(json.dumps(row))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    RESULTS.mkdir(exist_ok=True)
    suffix = "_quick" if args.quick else ""
    (RESULTS / f"scenes{suffix}.json").write_text(
        json.dumps({"load": os.getloadavg(), "cpus": os.cpu_count(), "rows": rows}, indent=2)
    )
    table = markdown(rows)
    (RESULTS / f"scenes{suffix}.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
