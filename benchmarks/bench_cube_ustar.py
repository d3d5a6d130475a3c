"""Friction velocity around Oikawa's 1 m cube against the near-cube cell size.

One wind solve (stage 0, bare ground and cube, no snow stage) of the `cube` scene with the
settings of ``bench_erosion_cube.py`` for each ``wind.nearCellSize`` given: cells, times, the
bare ground's face size next to the cube, and u* = sqrt(|τ_w|) on the ground faces of each
region of ``bench_erosion_cube.region_masks`` against the upstream (open-ground) u* and
u*t = 0.15 m/s, with the Naaim depth eroded per 8 h stage.

Only ground faces count (centres below ``GROUND_Z``: the blockMesh floor sits 6 mm above the
ground's top; the cube's wall faces start higher), not the cube's walls.

Writes benchmarks/results/cube_ustar.json. Usage (from the checkout root)::

    python -m benchmarks.bench_cube_ustar [--sizes 0 0.125 0.0625] [--distance 1] [--work DIR]
        [--models kEpsilon realizableKE RNGkEpsilon] [--tag NAME]

``0`` is the shipped behaviour (no near box); ``kEpsilon`` the shipped RAS model. ``--tag``
writes results/cube_ustar_NAME.json instead.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_erosion_cube import BASE, STAGES, region_masks
from benchmarks.harness import RESULTS
from benchmarks.harness.cases import make_case

GROUND_Z = 0.015  # [m] face centres below this are the bare ground (blockMesh floor)


def solve_once(case: Path) -> dict[str, Any]:
    """Stage 0's wind exactly as the stage loop meshes and solves it; no snow stage."""
    from coupler.case.layout import SNOW_SURFACE
    from coupler.loop.stages import StageLoop

    loop = StageLoop(case, np_ranks=1, show_progress=False)
    loop.wind.write_cfd_surface(loop.scene)
    info = loop.wind.case.solve(case / SNOW_SURFACE, 0)
    return {
        "cells": info.cells,
        "iterations": info.iterations,
        "converged": info.converged,
        "secondsMesh": info.seconds_mesh,
        "secondsCfd": info.seconds_cfd,
        "residuals": info.residuals,
        "meshWarnings": info.mesh_warnings,
    }


def ground_friction(case: Path) -> dict[str, Any]:
    from coupler.config import load_properties
    from coupler.wind.friction import eroded_depth, read_friction

    props = load_properties(case)
    erosion = props.snowfall.erosion
    seconds = props.snowfall.duration * 3600.0 / props.snowfall.stages
    faces = read_friction(case, "1")
    low = faces.centres[:, 2] < GROUND_Z
    c, u, size = faces.centres[low], faces.u_star[low], np.sqrt(faces.areas[low])
    depth = eroded_depth(u, erosion, props.air_density, seconds)
    masks = region_masks(c[:, 0], c[:, 1])
    up = float(u[masks["upstream"]].mean())
    out: dict[str, Any] = {"upstreamUStar": up, "uStarThreshold": erosion.u_star_threshold}
    for name, mask in masks.items():
        if not mask.any():
            continue
        out[name] = {
            "faces": int(mask.sum()),
            "faceSize": float(np.median(size[mask])),
            "meanUStar": float(u[mask].mean()),
            "maxUStar": float(u[mask].max()),
            "maxOverUpstream": float(u[mask].max() / up),
            "meanOverUpstream": float(u[mask].mean() / up),
            "shareAboveThreshold": float(np.mean(u[mask] > erosion.u_star_threshold)),
            "erodedPerStageMean": float(depth[mask].mean()),
            "erodedPerStageMax": float(depth[mask].max()),
        }
    out["maxUStar"] = float(u.max())
    where = c[int(np.argmax(u))]
    out["maxAt"] = [float(where[0]), float(where[1])]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[0.0, 0.125, 0.0625])
    parser.add_argument("--distance", type=float, default=1.0, help="wind.nearDistance [m]")
    parser.add_argument("--work", type=Path, default=None, help="keep the cases here")
    parser.add_argument("--quick", action="store_true", help="skip (several CFD solves)")
    parser.add_argument(
        "--models", nargs="+", default=["kEpsilon"], help="wind.turbulenceModel values"
    )
    parser.add_argument("--tag", default="", help="name the result file")
    args = parser.parse_args()
    if args.quick:
        print("bench_cube_ustar.py: skipped with --quick (one cube wind solve per size)")
        return
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_cube_ustar_"))
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for near, model in [(n, m) for n in args.sizes for m in args.models]:
        overrides = {**BASE, "wind.nearCellSize": near, "wind.nearDistance": args.distance}
        overrides["wind.turbulenceModel"] = model
        case = make_case(work / f"cube-near{near:g}-{model}", "cube", overrides)
        start = time.perf_counter()
        solve = solve_once(case)
        row = {"nearCellSize": near, "nearDistance": args.distance, "turbulenceModel": model}
        row.update(solve)
        row["wall"] = time.perf_counter() - start
        row["friction"] = ground_friction(case)
        rows.append(row)
        print_row(row)
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = {
        "scene": "cube",
        "overrides": BASE,
        "stageHours": 24.0 / STAGES,
        "machine": {"cpus": os.cpu_count(), "loadAverage": list(os.getloadavg())},
        "rows": rows,
    }
    name = f"cube_ustar_{args.tag}.json" if args.tag else "cube_ustar.json"
    (RESULTS / name).write_text(json.dumps(out, indent=1))


def print_row(row: dict[str, Any]) -> None:
    f = row["friction"]
    print(
        f"nearCellSize {row['nearCellSize']:g}, {row['turbulenceModel']}: {row['cells']} cells, "
        f"{row['iterations']} it "
        f"(converged {row['converged']}), mesh {row['secondsMesh']:.0f} s, "
        f"cfd {row['secondsCfd']:.0f} s; upstream u* {f['upstreamUStar']:.4f}, "
        f"max u* {f['maxUStar']:.3f} at {f['maxAt'][0]:.2f}, {f['maxAt'][1]:.2f}",
        flush=True,
    )
    for name in ("upwindCorners", "sides", "flanks", "front", "lee"):
        r = f.get(name)
        if r is None:
            continue
        print(
            f"  {name:14s} face {r['faceSize']:.3f} m  u* mean/max {r['meanUStar']:.3f} / "
            f"{r['maxUStar']:.3f}  max/upstream {r['maxOverUpstream']:.2f}  "
            f"> u*t {100 * r['shareAboveThreshold']:3.0f} %  Naaim mm/stage mean/max "
            f"{1000 * r['erodedPerStageMean']:.2f} / {1000 * r['erodedPerStageMax']:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
