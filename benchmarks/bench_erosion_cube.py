"""Erosion around Oikawa's 1 m cube the `cube` scene with erosion off and on.

The driftScalarDyFoam `snowAroundBuilding` set-up: wind 3 m/s at 1 m, z0 = 0.0002 m,
u*t = 0.15 m/s, A = 7e-4 s/m, bed density 150 kg/m³ (the scene's `erosion` dictionary). The
snowfall is one day (Oikawa et al. 1999's field runs each lasted one day) of 0.1 m of fresh
snow in three 8 h stages. The spawn rectangle is moved upwind by the flakes' drift (~5 m
from 1.6 m at ~0.8 m/s fall speed), so the whole ground, upstream included, gets snow.

Measured on the last stage's depth raster, each region's mean depth against the upstream
undisturbed depth (x in [-4, -2.5], |y| < 3.5):

- ``upwindCorners``: outside the cube, within 0.3 m of the corners (-0.5, ±0.5);
- ``sides``: 0.05–0.35 m off the side faces y = ±0.5, x in [-0.5, 0.5];
- ``front``: 0.05–0.35 m in front of the windward face x = -0.5, |y| < 0.35;
- ``nearUpwind``: 0.35–0.75 m in front of it and ``windwardDrift``: 0.75–2 m, |y| < 0.35
  (added after the centreline showed a scour ring round the cube and the windward drift
  beyond it, where the upstream separation lowers u*);
- ``flanks``: 0.35–1 m off the side faces, x in [-0.5, 1.5] (where this mesh's u* peaks,
  beyond the separation bubble on the sides); ``lee``: x in [0.55, 1.5], |y| < 0.35;

and, from the last solved wind's ``wallShearStress``, the friction velocity u* on the snow
faces of the same regions against u*t. Off and on use the same seed, so where erosion does
nothing the two rasters are equal; ``on − off`` isolates what erosion did.

Writes benchmarks/results/erosion_cube.json, docs/erosion_cube_off.png,
docs/erosion_cube_on.png and docs/erosion_cube_centreline.png. Usage (from the checkout root)::

    python -m benchmarks.bench_erosion_cube [--work DIR] [--analyse-only]
        [--near-cell-size 0.0625 [--near-distance 1]] [--seed N] [--only off] [--tag NAME]
        [--deposition threshold|tominaga] [--remesh-tolerance 2] [--u-star-threshold 0.18]
        [--turbulence-model kEpsilon|realizableKE|RNGkEpsilon]

``--near-cell-size`` sets ``wind.nearCellSize`` (default 0.0625 m: finer cells, bare ground
included, within ``--near-distance`` of the cube; see bench_cube_ustar.py; 0 for none).
``--deposition`` overrides the scene's ``snowfall.erosion.deposition`` (``tominaga``).
``--tag`` writes results/erosion_cube_NAME.json and results/erosion_cube_NAME_{off,on}.png
instead of the shipped figures; ``--only off`` with another ``--seed`` measures run-to-run
noise.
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

from benchmarks.harness import RESULTS, ROOT
from benchmarks.harness.metrics import grid_xy
from benchmarks.harness.record import Run
from benchmarks.harness.runner import run_point

DOCS = ROOT / "docs"
STAGES = 3
BASE: dict[str, Any] = {
    "snowfall.depth": 0.1,
    "snowfall.duration": 24.0,
    "snowfall.stages": STAGES,
    "snowfall.source.origin": [-12.0, -5.0, 1.6],
    "snowfall.source.u": [12.0, 0.0, 0.0],
    "snowfall.source.v": [0.0, 10.0, 0.0],
    # Coarser than the scene's 1 cm voxels / 2 cm packages to fit a shared 2-core machine.
    "levelSet.voxelSize": 0.02,
    "packages.radius": 0.05,
    "packages.minSlideRadius": 0.025,
    "wind.cellSize": 0.5,
    # 0.125 m surface cells, no level 3: on the bumpy snow of stage 1 level 3 tripled the
    # mesh (56k -> 160k cells, 6 min per solve here). The wind is re-solved every stage:
    # reusing the bare-ground wind (--remesh-tolerance 2) halves the cost but lets the snow
    # creep off the upstream ground (its depth 29 % low) and over-feeds the drifts.
    "wind.surfaceLevel": [2, 2],
    "wind.remeshTolerance": 0.0,
    "wind.iterations": 300,
    "wind.sampleSpacing": 0.1,
}
UPSTREAM = (-4.0, -2.5, -3.5, 3.5)  # x0, x1, y0, y1


def region_masks(x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """Boolean masks over (x, y) points of the measured regions around the cube."""
    outside = (np.abs(x) > 0.5) | (np.abs(y) > 0.5)
    corner = np.minimum(np.hypot(x + 0.5, y - 0.5), np.hypot(x + 0.5, y + 0.5))
    off_side = np.abs(y) - 0.5
    off_front = -0.5 - x
    return {
        "upstream": (x >= UPSTREAM[0])
        & (x <= UPSTREAM[1])
        & (y >= UPSTREAM[2])
        & (y <= UPSTREAM[3]),
        "upwindCorners": outside & (corner <= 0.3),
        "sides": (np.abs(x) <= 0.5) & (off_side >= 0.05) & (off_side <= 0.35),
        # Where this CFD puts the side maximum of u*: beyond the separation bubble on the sides.
        "flanks": (x >= -0.5) & (x <= 1.5) & (off_side > 0.35) & (off_side <= 1.0),
        "front": (np.abs(y) <= 0.35) & (off_front >= 0.05) & (off_front <= 0.35),
        # The rest of the scour ring before the face, then the windward drift beyond it, where
        # the upstream separation slows the wind (0.75-2 m, up to 2 H before the face).
        "nearUpwind": (np.abs(y) <= 0.35) & (off_front > 0.35) & (off_front <= 0.75),
        "windwardDrift": (np.abs(y) <= 0.35) & (off_front > 0.75) & (off_front <= 2.0),
        "lee": (np.abs(y) <= 0.35) & (x >= 0.55) & (x <= 1.5),
    }


def depth_figures(run: Run) -> dict[str, Any]:
    x, y = grid_xy(run)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    masks = region_masks(xx, yy)
    up = float(run.depth[masks["upstream"]].mean())
    out: dict[str, Any] = {
        "upstreamDepth": up,
        "upstreamStd": float(run.depth[masks["upstream"]].std()),
    }
    # Along the centreline (|y| < 0.3 m), 0.125 m bins from x = -3 to 3: depth / upstream.
    edges = np.arange(-3.0, 3.0001, 0.125)
    strip = np.abs(y) < 0.3
    out["centreline"] = {
        "x": [float(e) for e in edges[:-1] + 0.0625],
        "ratio": [
            float(run.depth[(x >= a) & (x < b)][:, strip].mean() / up)
            for a, b in zip(edges[:-1], edges[1:], strict=True)
        ],
    }
    for name, mask in masks.items():
        if name == "upstream":
            continue
        d = run.depth[mask]
        out[name] = {
            "meanDepth": float(d.mean()),
            "ratio": float(d.mean() / up),
            "points": int(mask.sum()),
        }
    return out


def friction_figures(case: Path, stats: dict[str, Any]) -> dict[str, Any]:
    """u* on the wall faces near the ground (z < 0.3 m) of the last solved wind, by region,
    and the depth the Naaim law erodes there per stage (noise-free, unlike the rasters)."""
    from coupler.config import load_properties
    from coupler.wind.friction import eroded_depth, read_friction

    props = load_properties(case)
    erosion = props.snowfall.erosion
    seconds = props.snowfall.duration * 3600.0 / props.snowfall.stages
    stage = stats["stages"][-1]["windStage"]
    faces = read_friction(case, str(stage + 1))
    low = faces.centres[:, 2] < 0.3
    c, u = faces.centres[low], faces.u_star[low]
    depth = eroded_depth(u, erosion, props.air_density, seconds)
    masks = region_masks(c[:, 0], c[:, 1])
    out: dict[str, Any] = {
        "windStage": stage,
        "uStarThreshold": erosion.u_star_threshold,
        "faceSize": float(np.sqrt(np.median(faces.areas[low]))),
    }
    for name, mask in masks.items():
        if mask.any():
            out[name] = {
                "meanUStar": float(u[mask].mean()),
                "maxUStar": float(u[mask].max()),
                "shareAboveThreshold": float(np.mean(u[mask] > erosion.u_star_threshold)),
                "erodedPerStageMean": float(depth[mask].mean()),
                "erodedPerStageMax": float(depth[mask].max()),
                "faces": int(mask.sum()),
            }
    out["maxUStarNearGround"] = float(u.max())
    return out


def erosion_per_stage(stats: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for s in stats["stages"]:
        e = s.get("erosion", {})
        rows.append(
            {
                "stage": s["stage"],
                "emitted": s["volume"]["emitted"],
                "eroded": s["volume"]["eroded"],
                "erodingFaces": e.get("erodingFaces"),
                "faces": e.get("faces"),
                "maxUStar": e.get("maxUStar"),
                "maxDepth": e.get("maxDepth"),
                "windReason": s["windReason"],
                "cells": s["cells"],
            }
        )
    return rows


def plot_centreline(results: dict[str, Any], out: Path) -> None:
    """Depth / upstream depth along the centreline, off and on, with u*/u*t of the last wind."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 3.2))
    for label, style in (("off", "-"), ("on", "-")):
        c = results[label]["depth"]["centreline"]
        ax.plot(c["x"], c["ratio"], style, label=f"erosion {label}")
    ax.axvspan(-0.5, 0.5, color="0.8", label="cube")
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel("x [m] along the wind (centreline, |y| < 0.3 m)")
    ax.set_ylabel("depth / upstream depth")
    ax.set_xlim(-3, 3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def render(case: Path, stage: int, out: Path, clim: tuple[float, float], title: str) -> None:
    from coupler.output.render import render_depth

    render_depth(case, stage, out, clim=clim, region=(-3.0, 4.0, -3.0, 3.0), title=title)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=None, help="keep the cases here")
    parser.add_argument(
        "--analyse-only", action="store_true", help="measure the cases already in --work"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="skip: no short version of these CFD runs is meaningful (snowdrift bench --quick)",
    )
    parser.add_argument(
        "--near-cell-size", type=float, default=0.0625, help="wind.nearCellSize (0: none)"
    )
    parser.add_argument("--near-distance", type=float, default=1.0, help="wind.nearDistance")
    parser.add_argument(
        "--u-star-threshold",
        type=float,
        default=None,
        help="snowfall.erosion.uStarThreshold [m/s] (default: the scene's 0.15)",
    )
    parser.add_argument(
        "--turbulence-model",
        default=None,
        choices=["kEpsilon", "realizableKE", "RNGkEpsilon"],
        help="wind.turbulenceModel (default: the scene's)",
    )
    parser.add_argument(
        "--remesh-tolerance",
        type=float,
        default=None,
        help="wind.remeshTolerance (default 0: the wind is re-solved every stage)",
    )
    parser.add_argument("--seed", type=int, default=None, help="seed (default: the scene's)")
    parser.add_argument("--only", choices=("off", "on"), default=None, help="one run only")
    parser.add_argument("--tag", default="", help="name the outputs (keeps the shipped ones)")
    parser.add_argument(
        "--deposition",
        choices=("threshold", "tominaga"),
        default=None,
        help="snowfall.erosion.deposition (default: the scene's)",
    )
    parser.add_argument(
        "--noise-reference",
        type=Path,
        default=None,
        help="with --only: a case of the same settings and another seed, to compare against",
    )
    args = parser.parse_args()
    if args.quick:
        print("bench_erosion_cube.py: skipped with --quick (about 25 min on 2 loaded cores)")
        return
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_erosion_cube_"))
    work.mkdir(parents=True, exist_ok=True)
    from coupler.case.scenes import cube_scene

    erosion = cube_scene().properties.snowfall.erosion
    base = dict(BASE)
    if args.near_cell_size > 0:
        base.update({"wind.nearCellSize": args.near_cell_size})
        base.update({"wind.nearDistance": args.near_distance})
    if args.seed is not None:
        base["seed"] = args.seed
    if args.u_star_threshold is not None:
        base["snowfall.erosion.uStarThreshold"] = args.u_star_threshold
    if args.turbulence_model is not None:
        base["wind.turbulenceModel"] = args.turbulence_model
    if args.remesh_tolerance is not None:
        base["wind.remeshTolerance"] = args.remesh_tolerance
    if args.deposition is not None:
        base["snowfall.erosion.deposition"] = args.deposition
    labels = [(k, v) for k, v in (("off", False), ("on", True)) if args.only in (None, k)]
    runs: dict[str, Run] = {}
    for label, enabled in labels:
        overrides = {**base, "snowfall.erosion.enabled": enabled}
        case = work / f"cube-{label}"
        if args.analyse_only:
            runs[label] = load_run(case, overrides)
            continue
        start = time.perf_counter()
        runs[label] = run_point("cube", overrides, work, name=label, keep=True)
        print(f"erosion {label}: {time.perf_counter() - start:.0f} s wall", flush=True)
    results: dict[str, Any] = {
        "scene": "cube",
        "overrides": base,
        "erosion": {
            "uStarThreshold": base.get("snowfall.erosion.uStarThreshold", erosion.u_star_threshold),
            "A": erosion.a,
            "bedDensity": erosion.bed_density,
        },
        "machine": {"cpus": os.cpu_count(), "loadAverage": list(os.getloadavg())},
    }
    for label, run in runs.items():
        case = work / f"cube-{label}"
        results[label] = {
            "run": run.summary(),
            "depth": depth_figures(run),
            "friction": friction_figures(case, run.stats),
            "stages": erosion_per_stage(run.stats),
        }
    suffix = f"_{args.tag}" if args.tag else ""
    if len(runs) < 2:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / f"erosion_cube{suffix}.json").write_text(json.dumps(results, indent=1))
        for label in runs:
            d = results[label]["depth"]
            ratios = ", ".join(
                f"{k} {d[k]['ratio']:.3f}"
                for k in d
                if isinstance(d[k], dict) and k != "centreline"
            )
            print(f"{label}: upstream {d['upstreamDepth']:.4f} m; {ratios}")
        if args.noise_reference is not None:
            label = next(iter(runs))
            other = load_run(args.noise_reference, base)
            results["seedNoise"] = seed_noise(runs[label], other)
            (RESULTS / f"erosion_cube{suffix}.json").write_text(json.dumps(results, indent=1))
            print(json.dumps(results["seedNoise"], indent=1))
        return
    diff = runs["on"].depth - runs["off"].depth
    x, y = grid_xy(runs["on"])
    xx, yy = np.meshgrid(x, y, indexing="ij")
    results["onMinusOff"] = {
        name: {"meanDepth": float(diff[mask].mean()), "min": float(diff[mask].min())}
        for name, mask in region_masks(xx, yy).items()
    }
    results["onMinusOff"]["changedPoints"] = int(np.count_nonzero(np.abs(diff) > 1e-6))
    # Noise floor of a region mean: on − off over 0.5 m × 0.5 m tiles of the upstream band,
    # where u* < u*t erodes nothing (the two runs' packages diverge once any deposit differs).
    tiles = []
    for x0 in np.arange(UPSTREAM[0], UPSTREAM[1] - 0.49, 0.5):
        for y0 in np.arange(UPSTREAM[2], UPSTREAM[3] - 0.49, 0.5):
            tile = (xx >= x0) & (xx < x0 + 0.5) & (yy >= y0) & (yy < y0 + 0.5)
            tiles.append(float(diff[tile].mean()))
    results["onMinusOff"]["tileNoiseStd"] = float(np.std(tiles))
    results["onMinusOff"]["tiles"] = len(tiles)
    up = results["off"]["depth"]["upstreamDepth"]
    clim = (0.0, float(2.0 * up))
    last = STAGES - 1
    images = RESULTS if args.tag else DOCS
    images.mkdir(parents=True, exist_ok=True)
    for label in runs:
        render(
            work / f"cube-{label}",
            last,
            images / f"erosion_cube{suffix}_{label}.png",
            clim,
            f"cube, wind 3 m/s at 1 m from the left (+x), 24 h, erosion {label}: snow depth"
            + (f" (near-cube cells {args.near_cell_size:g} m)" if args.near_cell_size else ""),
        )
    plot_centreline(results, images / f"erosion_cube{suffix}_centreline.png")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"erosion_cube{suffix}.json").write_text(json.dumps(results, indent=1))
    print_table(results)


def seed_noise(a: Run, b: Run) -> dict[str, Any]:
    """Two runs that differ only in the seed: each region's depth ratio in both, and the
    std of the difference of 0.5 m tile means over the upstream band (the noise floor)."""
    x, y = grid_xy(a)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    masks = region_masks(xx, yy)
    fa, fb = depth_figures(a), depth_figures(b)
    out: dict[str, Any] = {
        name: {"ratioA": fa[name]["ratio"], "ratioB": fb[name]["ratio"]}
        for name in masks
        if name != "upstream"
    }
    diff = a.depth - b.depth
    tiles = []
    for x0 in np.arange(UPSTREAM[0], UPSTREAM[1] - 0.49, 0.5):
        for y0 in np.arange(UPSTREAM[2], UPSTREAM[3] - 0.49, 0.5):
            tile = (xx >= x0) & (xx < x0 + 0.5) & (yy >= y0) & (yy < y0 + 0.5)
            tiles.append(float(diff[tile].mean()))
    out["tileNoiseStd"] = float(np.std(tiles))
    out["upstreamDepth"] = [fa["upstreamDepth"], fb["upstreamDepth"]]
    return out


def load_run(case: Path, overrides: dict[str, Any]) -> Run:
    from benchmarks.harness.record import read_depth

    stats = json.loads((case / "snow" / "stats.json").read_text())
    last = stats["stages"][-1]["stage"]
    depth, origin, spacing = read_depth(case / "snow" / f"stage_{last:04d}" / "depth.vti")
    return Run("cube", overrides, stats, 0.0, 0.0, 0.0, depth, origin, spacing, (0, 0, 0))


def print_table(results: dict[str, Any]) -> None:
    print(
        "region          off ratio   on ratio   on-off [mm]   u* mean / max   > u*t"
        "   Naaim mm/stage mean / max"
    )
    for name in ("upwindCorners", "sides", "flanks", "front", "nearUpwind", "windwardDrift", "lee"):
        off, on = results["off"]["depth"][name], results["on"]["depth"][name]
        f = results["on"]["friction"].get(name, {})
        dm = 1000 * results["onMinusOff"][name]["meanDepth"]
        print(
            f"{name:14s}  {off['ratio']:9.3f}  {on['ratio']:9.3f}  {dm:11.2f}"
            f"   {f.get('meanUStar', np.nan):.3f} / {f.get('maxUStar', np.nan):.3f}"
            f"   {100 * f.get('shareAboveThreshold', np.nan):4.0f} %"
            f"   {1000 * f.get('erodedPerStageMean', np.nan):.2f} / "
            f"{1000 * f.get('erodedPerStageMax', np.nan):.2f}"
        )
    noise = results["onMinusOff"]
    print(f"on − off noise: std {1000 * noise['tileNoiseStd']:.2f} mm over {noise['tiles']} tiles")
    f = results["on"]["friction"]["upstream"]
    threshold = results["erosion"]["uStarThreshold"]
    print(f"upstream u* {f['meanUStar']:.3f} (max {f['maxUStar']:.3f}), u*t {threshold}")
    for label in ("off", "on"):
        d = results[label]["depth"]
        print(f"{label}: upstream depth {d['upstreamDepth']:.4f} m (std {d['upstreamStd']:.4f})")
        for s in results[label]["stages"]:
            print(f"  stage {s['stage']}: eroded {s['eroded']:.4g} m³, {s['windReason']}")


if __name__ == "__main__":
    main()
