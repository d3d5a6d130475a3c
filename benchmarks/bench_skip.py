"""Skip logic on and off, as speed ratios measured in the same run, with the error each costs.

1. Remesh tolerance (``houses``, several stages): ``wind.remeshTolerance 0`` (remesh and
   re-solve every stage) against the shipped 0.5 x surface cell (re-solve only when the snow
   surface moved that far). Error: L1 of the final depth.vti of the skipping run against the
   always-solving run, relative to its mean depth, on 2 m cells.
2. No CFD for a windless scene (``sphere``): ``wind.solver none`` against the same scene with
   simpleFoam at 0.01 m/s (what a run would cost if it did not skip the CFD for still air).
   Error: L1 between the two depth maps on 0.2 m cells; seed-to-seed noise alongside.
3. Renormalising only what changed (``sphere``, in this process): the core's local update
   (per level-set update: seconds and voxels renormalised, from ``last_update_log``) against
   one OpenVDB ``LevelSetTracker::normalize`` sweep of the whole snow grid, and of the
   whole grid with a mask of as many voxels as the local update touched (the masked call
   still visits every leaf), both from ``Scene.time_tracker_normalize``, at several voxel
   sizes (the ratio must grow with the scene). Error of the local update: the eikonal
   residual ||grad phi| - 1| of the snow level set on its surface away from the solids,
   against the same residual of the freshly built solid level sets (meshToLevelSet), and
   OpenVDB's checkLevelSet verdict.

Writes benchmarks/results/skip.json and skip.png (``_quick`` with --quick).

    python3 -m benchmarks.bench_skip [--quick]
"""

from __future__ import annotations

import argparse
import re
import shutil
import time
from pathlib import Path

import numpy as np

from benchmarks.harness.cases import make_case, slide_radius, work_dir
from benchmarks.harness.metrics import l1_vs_reference
from benchmarks.harness.plots import plot_sweep
from benchmarks.harness.results import table, write_results
from benchmarks.harness.runner import run_point
from benchmarks.harness.sweeps import seed_noise

HOUSES_CELL, SPHERE_CELL = 2.0, 0.2


def remesh(quick: bool, work: Path) -> dict:
    if quick:
        base = {
            "snowfall.stages": 2,
            "snowfall.depth": 0.02,
            "levelSet.voxelSize": 0.1,
            "packages.radius": 0.15,
            "packages.minSlideRadius": 0.1,
            "wind.cellSize": 4.0,
            "wind.iterations": 50,
            "wind.sampleSpacing": 0.5,
        }
        tolerances = (0.0, 0.5)
    else:
        base = {
            "snowfall.stages": 4,
            "snowfall.depth": 0.08,  # ~1400 packages of 0.15 m per stage
            "levelSet.voxelSize": 0.1,
            "packages.radius": 0.15,
            "packages.minSlideRadius": 0.1,
            "wind.cellSize": 2.0,
        }
        tolerances = (0.0, 0.5, 1.0, 2.0)
    rows = []
    runs = {}
    for tol in tolerances:
        r = run_point("houses", {**base, "wind.remeshTolerance": tol}, work, name=f"tol{tol}")
        runs[tol] = r
        print(
            f"  houses remeshTolerance {tol}: {r.seconds:.1f} s, {r.stats['stages'][-1]}",
            flush=True,
        )
    always = runs[0.0]
    for tol, r in runs.items():
        ph = r.phase_seconds()
        rows.append(
            {
                "setting": f"{tol:g}",
                "seconds": r.seconds,
                "cfdSeconds": ph["mesh"] + ph["cfd"] + ph["sample"],
                "solves": sum(bool(s["remeshed"]) for s in r.stages),
                "stages": len(r.stages),
                "surfaceMoved": [s["windReason"] for s in r.stages],
                "speedup": always.seconds / r.seconds,
                "cfdSpeedup": sum(always.phase_seconds()[k] for k in ("mesh", "cfd", "sample"))
                / max(ph["mesh"] + ph["cfd"] + ph["sample"], 1e-9),
                "error": l1_vs_reference(r, always, HOUSES_CELL),
                "errorRaster": l1_vs_reference(r, always),
                "volumeError": r.volume_error(),
                "load": r.load,
            }
        )
    # Noise floor: the always-solving run with another seed (the full run only; it costs a
    # whole run).
    noise = None if quick else seed_noise(always, work, HOUSES_CELL)[0]
    return {"base": base, "rows": rows, "compareCell": HOUSES_CELL, "seedNoise": noise}


def no_cfd(quick: bool, work: Path) -> dict:
    voxel = 0.035 if quick else 0.025
    base = {
        "snowfall.stages": 1 if quick else 3,
        "snowfall.depth": 0.1 if quick else 0.3,
        "levelSet.voxelSize": voxel,
        "packages.minSlideRadius": slide_radius("sphere", 0.05, voxel),
    }
    cfd = {
        "wind.solver": "simpleFoam",
        "wind.speed": 0.01,
        "wind.cellSize": 1.0,
        "wind.surfaceLevel": [1, 2],
        "wind.iterations": 50 if quick else 200,
        "wind.sampleSpacing": 0.25 if quick else 0.1,
        "wind.referenceHeight": 2.0,
    }
    none = run_point("sphere", base, work, name="none")
    foam = run_point("sphere", {**base, **cfd}, work, name="simpleFoam")
    noise, _ = seed_noise(none, work, SPHERE_CELL)
    rows = []
    for label, r in (("solver none", none), ("simpleFoam 0.01 m/s", foam)):
        ph = r.phase_seconds()
        rows.append(
            {
                "setting": label,
                "seconds": r.seconds,
                "cfdSeconds": ph["mesh"] + ph["cfd"] + ph["sample"],
                "cells": r.cells,
                "speedup": foam.seconds / r.seconds,
                "error": l1_vs_reference(r, foam, SPHERE_CELL),
                "errorRaster": l1_vs_reference(r, foam),
                "phaseSeconds": ph,
                "load": r.load,
            }
        )
        print(f"  sphere {label}: {r.seconds:.1f} s {ph}", flush=True)
    return {"base": base, "cfd": cfd, "rows": rows, "seedNoise": noise, "compareCell": SPHERE_CELL}


def eikonal_residual(scene, voxel: float, points: np.ndarray, rng) -> dict:
    """||grad phi| - 1| by central differences (step = one voxel) of the union snow level set
    at surface points at least 2 voxels outside every solid (so on snow, or the bare solid
    when ``points`` is the solid surface)."""
    if len(points) > 20000:
        points = points[rng.choice(len(points), 20000, replace=False)]
    h = voxel
    grads = []
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = h
        plus = np.asarray(scene.sample_phi(points + e))
        minus = np.asarray(scene.sample_phi(points - e))
        grads.append((plus - minus) / (2 * h))
    g = np.linalg.norm(np.stack(grads, axis=1), axis=1)
    r = np.abs(g - 1.0)
    return {
        "points": int(len(points)),
        "median": float(np.median(r)),
        "p95": float(np.percentile(r, 95)),
        "max": float(r.max()),
    }


def norm_grad_failures(check: str) -> int:
    """Voxels OpenVDB's checkLevelSet finds outside NormGrad [0.5, 1.5], over all grids."""
    return sum(int(n) for n in re.findall(r"(\d+) voxels are outside the range of NormGrad", check))


def surface_points(scene, voxel: float, away_from_solid: bool) -> np.ndarray:
    points, _ = scene.mesh_surface(voxel, 0.0)
    points = np.asarray(points, dtype=np.float64)
    if away_from_solid:
        solid = np.asarray(scene.sample_solid_phi(points))
        points = points[solid > 2 * voxel]
    return points


def renormalise(quick: bool, work: Path) -> dict:
    import coupler.loop.stages as stages

    rng = np.random.default_rng(0)
    voxels = (0.05, 0.025) if quick else (0.05, 0.025, 0.0125)
    rows = []
    for voxel in voxels:
        case = make_case(
            work / f"renorm-{voxel:g}",
            "sphere",
            {
                "snowfall.stages": 1,
                "snowfall.depth": 0.1,
                "levelSet.voxelSize": voxel,
                "packages.minSlideRadius": slide_radius("sphere", 0.05, voxel),
            },
        )
        loop = stages.StageLoop(case, show_progress=False)
        scene = loop.scene
        fresh = eikonal_residual(scene, voxel, surface_points(scene, voxel, False), rng)
        fresh_check = scene.check_level_sets()
        start = time.perf_counter()
        entry = loop.run_stage(0, None)
        stage_seconds = time.perf_counter() - start
        log = scene.last_update_log()
        updates = len(log["renorm_seconds"])
        local = float(np.mean(log["renorm_seconds"]))
        write = float(np.mean(log["write_seconds"]))
        touched = int(np.mean(log["renormalized_voxels"])) if updates else 0
        full = float(np.median([scene.time_tracker_normalize(False) for _ in range(3)]))
        masked = float(
            np.median([scene.time_tracker_normalize(True, max(touched, 1)) for _ in range(3)])
        )
        snow = eikonal_residual(scene, voxel, surface_points(scene, voxel, True), rng)
        check = scene.check_level_sets()
        core = entry.seconds["core"]
        rows.append(
            {
                "voxelSize": voxel,
                "effective": round(5.0 / voxel),
                "voxels": int(scene.voxel_count()),
                "updates": updates,
                "localRenormMs": 1e3 * local,
                "localWriteMs": 1e3 * write,
                "localVoxelsPerUpdate": touched,
                "trackerFullMs": 1e3 * full,
                "trackerMaskedMs": 1e3 * masked,
                "speedupVsFull": full / max(local, 1e-12),
                "speedupVsMasked": masked / max(local, 1e-12),
                "coreSeconds": core,
                "stageSeconds": stage_seconds,
                # The same stage if every update also renormalised the whole grid once.
                "coreSecondsWithFull": core - updates * local + updates * full,
                "stageSpeedup": (core - updates * local + updates * full) / core,
                "eikonalSnow": snow,
                "eikonalFreshSolid": fresh,
                "checkLevelSets": check,
                "normGradFailures": norm_grad_failures(check),
                "normGradFailureShare": norm_grad_failures(check) / max(scene.voxel_count(), 1),
                "normGradFailuresFresh": norm_grad_failures(fresh_check),
            }
        )
        r = rows[-1]
        print(
            f"  sphere voxel {voxel}: {r['voxels']} voxels, {updates} updates, local "
            f"{r['localRenormMs']:.2f} ms ({touched} voxels) vs tracker full "
            f"{r['trackerFullMs']:.1f} ms, masked {r['trackerMaskedMs']:.1f} ms; eikonal "
            f"snow median {snow['median']:.3f} p95 {snow['p95']:.3f} (fresh solid "
            f"{fresh['median']:.3f} / {fresh['p95']:.3f}); NormGrad failures "
            f"{r['normGradFailures']} (fresh {r['normGradFailuresFresh']})",
            flush=True,
        )
        shutil.rmtree(case, ignore_errors=True)
    return {"rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse, 3 stages, 2 resolutions")
    args = parser.parse_args()
    work = work_dir("skip")
    try:
        result = {
            "remesh": remesh(args.quick, work),
            "noCfd": no_cfd(args.quick, work),
            "renormalise": renormalise(args.quick, work),
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("\nremesh tolerance (houses): speed-up against remeshTolerance 0 (always re-solve)")
    print(
        table(
            result["remesh"]["rows"],
            [
                ("remeshTolerance", "setting", ""),
                ("seconds", "seconds", ".1f"),
                ("cfd+mesh+sample s", "cfdSeconds", ".1f"),
                ("solves", "solves", "d"),
                ("stages", "stages", "d"),
                ("speed-up", "speedup", ".2f"),
                ("wind-phase speed-up", "cfdSpeedup", ".2f"),
                ("L1 err (2 m)", "error", ".4f"),
                ("L1 err raster", "errorRaster", ".4f"),
            ],
        )
    )
    if result["remesh"]["seedNoise"]:
        n = result["remesh"]["seedNoise"]
        print(f"seed-to-seed noise (remeshTolerance 0): {n['error']:.4f}")
    print("\nno CFD for a windless scene (sphere): speed-up against simpleFoam at 0.01 m/s")
    print(
        table(
            result["noCfd"]["rows"],
            [
                ("run", "setting", ""),
                ("seconds", "seconds", ".1f"),
                ("cfd+mesh+sample s", "cfdSeconds", ".1f"),
                ("cells", "cells", "d"),
                ("speed-up", "speedup", ".2f"),
                ("L1 err (0.2 m)", "error", ".4f"),
                ("L1 err raster", "errorRaster", ".4f"),
            ],
        )
    )
    n = result["noCfd"]["seedNoise"]
    print(f"seed-to-seed noise (solver none): {n['error']:.4f} (raster {n['errorRaster']:.4f})")
    print("\nrenormalise only what changed (sphere): per level-set update")
    print(
        table(
            result["renormalise"]["rows"],
            [
                ("voxel", "voxelSize", "g"),
                ("voxels", "voxels", "d"),
                ("updates", "updates", "d"),
                ("local ms", "localRenormMs", ".3f"),
                ("local voxels", "localVoxelsPerUpdate", "d"),
                ("tracker full ms", "trackerFullMs", ".1f"),
                ("tracker masked ms", "trackerMaskedMs", ".1f"),
                ("x vs full", "speedupVsFull", ".0f"),
                ("x vs masked", "speedupVsMasked", ".0f"),
                ("stage x", "stageSpeedup", ".2f"),
                ("NormGrad fail", "normGradFailureShare", ".2%"),
            ],
        )
    )
    for r in result["renormalise"]["rows"]:
        print(
            f"  voxel {r['voxelSize']}: eikonal residual on snow median "
            f"{r['eikonalSnow']['median']:.4f}, p95 {r['eikonalSnow']['p95']:.4f}; fresh solid "
            f"median {r['eikonalFreshSolid']['median']:.4f}, p95 "
            f"{r['eikonalFreshSolid']['p95']:.4f}; checkLevelSet: "
            f"{(r['checkLevelSets'] or 'ok').strip()}"
        )
    write_results("skip", result, args.quick)
    rem, nocfd = result["remesh"]["rows"], result["noCfd"]["rows"]
    ren = result["renormalise"]["rows"]
    plot_sweep(
        "skip",
        args.quick,
        [
            {
                "rows": [
                    {
                        "seconds": r["seconds"],
                        "error": r["error"],
                        "label": f"tol {r['setting']} ({r['solves']} solves)",
                    }
                    for r in rem
                ],
                "floor": (result["remesh"]["seedNoise"] or {}).get("error"),
                "ylabel": "L1 vs always re-solve (2 m cells)",
                "title": "houses: wind.remeshTolerance",
            },
            {
                "rows": [
                    {"seconds": r["seconds"], "error": r["error"], "label": r["setting"]}
                    for r in nocfd
                ],
                "floor": result["noCfd"]["seedNoise"]["error"],
                "ylabel": "L1 vs simpleFoam run (0.2 m cells)",
                "title": "sphere: skip the CFD without wind",
            },
        ],
        "Skip logic: what each skip saves and costs",
    )
    plot_renormalise(ren, args.quick)


def plot_renormalise(rows: list[dict], quick: bool) -> None:
    """Milliseconds per level-set update against the grid's voxel count."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.harness import RESULTS, ROOT

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    v = [r["voxels"] for r in rows]
    for key, label in (
        ("localRenormMs", "core: local renormalisation (changed voxels)"),
        ("trackerMaskedMs", "LevelSetTracker::normalize, mask of as many voxels"),
        ("trackerFullMs", "LevelSetTracker::normalize, whole grid"),
    ):
        ax.plot(v, [r[key] for r in rows], "o-", label=label)
    for r in rows:
        ax.annotate(
            f"voxel {r['voxelSize']:g}",
            (r["voxels"], r["trackerFullMs"]),
            textcoords="offset points",
            xytext=(4, -10),
            fontsize=7,
        )
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("active voxels of the scene")
    ax.set_ylabel("ms per level-set update")
    ax.set_title("sphere: renormalise what changed vs the whole grid", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = RESULTS / f"skip_renormalise{'_quick' if quick else ''}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
