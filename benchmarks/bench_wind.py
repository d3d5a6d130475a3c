"""Wind benchmark: CFD run time against cell count and sampled-wind error, MPI speed-up, and
the reattachment length behind a cube against Martinuzzi & Tropea (1993).

- houses scene (three box houses on open ground, wind 5 m/s at 10 m) at three background
  cell sizes: mesh / solve / sample seconds, cells, and the RMS and max difference of the
  sampled wind from the finest run on a common grid (fluid nodes of every run);
- the finest houses run again on 2 MPI ranks: solver speed-up;
- 1 m cube, wind 3 m/s at 1 m: X_R/H on the floor centreline behind the lee face.

Writes benchmarks/results/wind.json and prints a table. ``--quick`` runs coarse versions
(wind_quick.json).
Usage: ``python -m benchmarks.bench_wind [--quick]`` (from the top of the checkout).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from benchmarks.harness import RESULTS
from coupler.case.scenes import box, ground
from coupler.config import Wind
from coupler.wind.case import WindCase
from coupler.wind.domain import Padding
from tests.helpers.wind import write_stl

HOUSES = ground(-15, -12, 25, 12) + [
    box(-6, -7, 0, -2, 4.0),
    box(-6, 2, -1, 7, 3.5),
    box(4, -3, 9, 3, 4.5),
]
HOUSES_BOX = ((-15.0, -12.0, -1.0), (25.0, 12.0, 4.5))
HOUSES_WIND = Wind(speed=5.0, reference_height=10.0, roughness=0.01, surface_level=(2, 3))
# Reduced from the 5/15/5/5 H default to fit a 2-core machine; the comparison between
# resolutions is on the same domain.
HOUSES_PADDING = Padding(upstream=3, downstream=6, sides=2, top=2)
SAMPLE = ((-14.0, -11.0, 0.25), 0.5, (70, 45, 14))  # around the houses, up to 7 m

CUBE = ground(-2, -2, 6, 2, thickness=0.5) + [box(-0.5, -0.5, 0.5, 0.5, 1.0)]
CUBE_BOX = ((-2.0, -2.0, -0.5), (6.0, 2.0, 1.0))
CUBE_WIND = Wind(speed=3.0, reference_height=1.0, roughness=0.0002, surface_level=(2, 3))
MARTINUZZI_TROPEA_XR = 1.612  # X_R/H, channel flow at Re_H = 40 000


def houses_run(work: Path, stl: Path, cell: float, iterations: int, np_: int = 1) -> dict:
    wind = replace(HOUSES_WIND, cell_size=cell, iterations=iterations)
    wc = WindCase(work, wind, np=np_)
    wc.padding = HOUSES_PADDING
    wc.prepare(*HOUSES_BOX)
    info = wc.solve(stl, 0)
    t0 = time.perf_counter()
    sampled = wc.sample(0, *SAMPLE)
    seconds_sample = time.perf_counter() - t0
    return {
        "cell_size": cell,
        "np": np_,
        "cells": info.cells,
        "iterations": info.iterations,
        "converged": info.converged,
        "seconds_mesh": round(info.seconds_mesh, 2),
        "seconds_cfd": round(info.seconds_cfd, 2),
        "seconds_sample": round(seconds_sample, 2),
        "_sampled": sampled,
    }


def reattachment(work: Path, stl: Path, cell: float, iterations: int) -> dict:
    wind = replace(CUBE_WIND, cell_size=cell, iterations=iterations)
    wc = WindCase(work, wind)
    wc.padding = Padding(upstream=3, downstream=8, sides=2.5, top=3)
    wc.prepare(*CUBE_BOX)
    info = wc.solve(stl, 0)
    dx = 0.01
    xs = np.arange(0.5 + dx, 5.0, dx)
    # Just above the floor: the near-wall reverse flow under the wake.
    z = wc.domain_min[2] + 0.05
    u = wc.sample(0, (xs[0], 0.0, z), dx, (len(xs), 1, 1)).velocity[:, 0, 0, 0]
    reverse = np.flatnonzero(u < 0.0)
    x_r = float(xs[reverse[-1]] - 0.5) if len(reverse) else 0.0
    return {
        "cell_size": cell,
        "surface_cell": cell / 2 ** wind.surface_level[0],
        "cells": info.cells,
        "iterations": info.iterations,
        "converged": info.converged,
        "XR_over_H": round(x_r, 3),
        "Martinuzzi_Tropea_XR_over_H": MARTINUZZI_TROPEA_XR,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse, a minute or two")
    args = parser.parse_args()
    cells = (6.0, 4.0, 3.0) if args.quick else (4.0, 2.8, 2.0)
    iterations = 60 if args.quick else 150
    cube_cell, cube_iterations = (0.5, 100) if args.quick else (0.25, 300)

    results: dict = {"quick": args.quick, "houses": [], "parallel": {}, "cube": {}}
    with tempfile.TemporaryDirectory(prefix="bench_wind_") as tmp:
        tmp_path = Path(tmp)
        stl = write_stl(tmp_path / "houses.stl", HOUSES, 1.0)
        runs = [houses_run(tmp_path / f"houses_{c}", stl, c, iterations) for c in cells]
        finest = runs[-1]["_sampled"]
        for run in runs:
            s = run.pop("_sampled")
            common = (s.fluid_mask & finest.fluid_mask).astype(bool)
            diff = np.linalg.norm(s.velocity - finest.velocity, axis=-1)[common]
            run["wind_rms_error_vs_finest"] = round(float(np.sqrt(np.mean(diff**2))), 4)
            run["wind_max_error_vs_finest"] = round(float(diff.max()), 4)
            run["relative_rms_error"] = round(run["wind_rms_error_vs_finest"] / 5.0, 4)
            results["houses"].append(run)
        par = houses_run(tmp_path / "houses_np2", stl, cells[-1], iterations, np_=2)
        par.pop("_sampled")
        serial = results["houses"][-1]
        results["parallel"] = {
            **par,
            "speedup_cfd": round(serial["seconds_cfd"] / par["seconds_cfd"], 2),
            "note": "snappyHexMesh runs serially (WindCase.parallel_mesh=False); "
            "seconds_cfd covers mapping, decomposition, solver and reconstruction. "
            "MPI ranks busy-wait: with other work on the cores the speed-up collapses",
            "load_average_1min": round(os.getloadavg()[0], 2),
            "cpu_count": os.cpu_count(),
        }
        cube_stl = write_stl(tmp_path / "cube.stl", CUBE, 0.2)
        results["cube"] = reattachment(tmp_path / "cube", cube_stl, cube_cell, cube_iterations)

    # A quick run never replaces the full figures.
    out = RESULTS / f"wind{'_quick' if args.quick else ''}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")

    print(
        f"{'cell':>5} {'np':>3} {'cells':>8} {'its':>4} {'mesh s':>7} {'cfd s':>7} "
        f"{'sample s':>8} {'rms err':>8} {'max err':>8}"
    )
    for r in [*results["houses"], results["parallel"]]:
        print(
            f"{r['cell_size']:5.2f} {r['np']:3d} {r['cells']:8d} {r['iterations']:4d} "
            f"{r['seconds_mesh']:7.2f} {r['seconds_cfd']:7.2f} {r['seconds_sample']:8.2f} "
            f"{r.get('wind_rms_error_vs_finest', float('nan')):8.4f} "
            f"{r.get('wind_max_error_vs_finest', float('nan')):8.4f}"
        )
    print(f"np 2 solver speed-up: {results['parallel']['speedup_cfd']}x")
    c = results["cube"]
    print(
        f"cube: X_R/H = {c['XR_over_H']} with steady k-epsilon on {c['cells']} cells "
        f"(Martinuzzi & Tropea: {MARTINUZZI_TROPEA_XR}); wrote {out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
