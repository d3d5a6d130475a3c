"""CFD knobs on ``houses``: ``wind.cellSize``, ``wind.sampleSpacing`` (and, in the full run,
``wind.iterations``) against the error they cost in the snow.

Every point is a whole run (snappyHexMesh, simpleFoam, sampling, core, outputs). Error =
L1 of depth.vti against the finest run of the sweep, relative to its mean depth, both
averaged on 2 m cells first (the drift pattern around 5-6 m houses; ``errorRaster`` on the
raster itself keeps the package-scale bumps); the finest settings with another seed give
the seed-to-seed noise floor. The snowfall is small (a few thousand packages) so that the
CFD dominates the run time, as it does in real cases. Writes benchmarks/results/cfd_knobs.json
and cfd_knobs.png (``_quick`` with --quick).

    python3 -m benchmarks.bench_cfd_knobs [--quick]
"""

from __future__ import annotations

import argparse
import json
import shutil

from benchmarks.harness import RESULTS
from benchmarks.harness.cases import work_dir
from benchmarks.harness.metrics import l1_vs_reference
from benchmarks.harness.plots import plot_sweep
from benchmarks.harness.record import Run
from benchmarks.harness.results import table, write_results
from benchmarks.harness.runner import run_point
from benchmarks.harness.sweeps import SWEEP_COLUMNS, seed_noise

CELL = 2.0  # [m] common grid of the comparison (the houses are 5-6 m wide)

COLUMNS = SWEEP_COLUMNS[:4] + [
    ("cells", "cells", "d"),
    ("mesh s", "meshSeconds", ".1f"),
    ("cfd s", "cfdSeconds", ".1f"),
    ("sample s", "sampleSeconds", ".1f"),
    ("core s", "coreSeconds", ".1f"),
    ("packages", "packages", "d"),
    ("left", "leftShare", ".1%"),
    ("cfd MiB", "childPeakRssMiB", ".0f"),
]


def plan(quick: bool) -> dict:
    if quick:
        base = {
            "snowfall.stages": 1,
            "snowfall.depth": 0.01,  # ~700 packages of 0.15 m: cost figures, errors at noise
            "levelSet.voxelSize": 0.1,
            "packages.radius": 0.15,
            "packages.minSlideRadius": 0.1,
            "wind.iterations": 50,
        }
        return {
            "base": base,
            "cellSize": ([6.0, 4.0, 3.0], {"wind.sampleSpacing": 0.5}),
            "sampleSpacing": ([1.0, 0.5, 0.25], {"wind.cellSize": 4.0}),
            "iterations": None,
        }
    base = {
        "snowfall.stages": 1,
        "snowfall.depth": 0.15,  # the shipped depth in one stage: ~10 000 packages of 0.15 m
        "levelSet.voxelSize": 0.1,
        "packages.radius": 0.15,
        "packages.minSlideRadius": 0.1,
    }
    return {
        "base": base,
        "cellSize": ([4.0, 2.8, 2.0, 1.4], {"wind.sampleSpacing": 0.25}),
        "sampleSpacing": ([1.0, 0.5, 0.25], {"wind.cellSize": 2.0}),
        "iterations": ([50, 100, 200, 400], {"wind.cellSize": 2.0, "wind.sampleSpacing": 0.25}),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 points per knob, 50 iterations")
    parser.add_argument("--replot", action="store_true", help="tables and PNG from the JSON")
    args = parser.parse_args()
    if args.replot:
        name = f"cfd_knobs{'_quick' if args.quick else ''}.json"
        show(json.loads((RESULTS / name).read_text()), args.quick)
        return
    cfg = plan(args.quick)
    base = cfg["base"]
    work = work_dir("cfd_knobs")
    cache: dict[tuple, Run] = {}

    def run(overrides: dict) -> Run:
        key = tuple(sorted({**base, **overrides}.items()))
        if key not in cache:
            label = "_".join(f"{k.split('.')[-1]}{v}" for k, v in overrides.items())
            cache[key] = run_point("houses", {**base, **overrides}, work, name=label)
            r = cache[key]
            print(
                f"  houses {overrides}: {r.seconds:.1f} s, {r.cells} cells, {r.voxels} voxels,"
                f" {r.packages} packages; {r.phase_seconds()}",
                flush=True,
            )
        return cache[key]

    result: dict = {"base": base, "compareCell": CELL, "sweeps": {}}
    try:
        for knob in ("cellSize", "sampleSpacing", "iterations"):
            if not cfg[knob]:
                continue
            values, fixed = cfg[knob]
            key = f"wind.{knob}"
            runs = [run({**fixed, key: v}) for v in values]
            ref = runs[-1]
            rows = []
            for v, r in zip(values, runs, strict=True):
                ph = r.phase_seconds()
                rows.append(
                    {
                        "setting": f"{v:g}",
                        "knob": key,
                        "error": l1_vs_reference(r, ref, CELL),
                        "errorRaster": l1_vs_reference(r, ref),
                        "meshSeconds": ph["mesh"],
                        "cfdSeconds": ph["cfd"],
                        "sampleSeconds": ph["sample"],
                        "coreSeconds": ph["core"],
                        "leftShare": r.volume("left") / r.volume("emitted"),
                        **r.summary(),
                    }
                )
            result["sweeps"][knob] = {"fixed": fixed, "rows": rows}
        # Noise floor: the finest cellSize run with another seed (same wind, other packages).
        values, fixed = cfg["cellSize"]
        finest = run({**fixed, "wind.cellSize": values[-1]})
        noise, _ = seed_noise(finest, work, CELL)
        result["seedNoise"] = {"settings": {**fixed, "wind.cellSize": values[-1]}, **noise}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    write_results("cfd_knobs", result, args.quick)
    show(result, args.quick)


def show(result: dict, quick: bool) -> None:
    """Print the tables and draw cfd_knobs.png. The x axis is the wind phases' seconds
    (mesh + cfd + sample: what the knob buys); the core's share, the same work in every run
    but sensitive to the load of a shared machine, is in the tables."""
    panels = []
    for knob, data in result["sweeps"].items():
        fixed = ", ".join(f"{k.split('.')[-1]} {v:g}" for k, v in data["fixed"].items())
        print(f"\nhouses: wind.{knob} sweep ({fixed}; error: L1 vs finest on {CELL} m cells)")
        print(table(data["rows"], COLUMNS))
        panels.append(
            {
                "rows": [
                    {
                        "seconds": r["meshSeconds"] + r["cfdSeconds"] + r["sampleSeconds"],
                        "error": r["error"],
                        "label": r["setting"],
                    }
                    for r in data["rows"]
                ],
                "floor": result["seedNoise"]["error"],
                "xlabel": "wind seconds (mesh + cfd + sample)",
                "ylabel": f"L1 vs finest / mean depth ({CELL:g} m cells)",
                "title": f"houses: wind.{knob} ({fixed})",
            }
        )
    n = result["seedNoise"]
    print(f"\nseed-to-seed noise: {n['error']:.4f} (raster {n['errorRaster']:.4f})")
    plot_sweep("cfd_knobs", quick, panels, "CFD knobs on houses: wind run time against drift error")


if __name__ == "__main__":
    main()
