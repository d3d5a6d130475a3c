"""Level-set voxel size and package radius: run time against error.

- ``flat`` (bare 3 m x 3 m ground, no wind): error = RMS of depth.vti against the analytic
  snowfall depth on raster points at least 0.35 m inside the source rectangle (which lies
  inside the ground; snow near its edges is thinner by design); bias and standard deviation
  reported apart;
- ``sphere`` (thesis §4.1, no wind): error = L1 of the depth.vti difference against the
  finest run of the same sweep, relative to its mean depth; the same finest settings with
  another seed give the seed-to-seed noise floor.

Each sweep varies one knob (voxel size at a fixed package radius, package radius at a fixed
voxel size); minSlideRadius keeps the scene's ratio to the radius, clamped to
[voxelSize, radius] (the config requires it). Writes benchmarks/results/levelset.json and
levelset.png (``_quick`` suffix with --quick).

    python3 -m benchmarks.bench_levelset [--quick]
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from benchmarks.harness.cases import slide_radius, work_dir
from benchmarks.harness.metrics import flat_rms
from benchmarks.harness.plots import plot_sweep
from benchmarks.harness.results import table, write_results
from benchmarks.harness.sweeps import SWEEP_COLUMNS, seed_noise, sweep

FLAT_MARGIN = 0.35  # [m] inside the source rectangle (lift circles spread its edges)
SPHERE_CELL = 0.2  # [m] common grid the sphere's depth maps are averaged on before L1


def knobs(scene: str, voxel: float, radius: float) -> dict:
    return {
        "levelSet.voxelSize": voxel,
        "packages.radius": radius,
        "packages.minSlideRadius": slide_radius(scene, radius, voxel),
    }


def plan(quick: bool) -> dict:
    if quick:
        return {
            "flat": {
                "base": {"snowfall.stages": 1, "snowfall.depth": 0.1},
                "depth": 0.1,
                "voxel": (0.05, [0.04, 0.025, 0.0175]),  # (fixed radius, voxel sizes)
                "radius": (0.025, [0.1, 0.07, 0.05]),  # (fixed voxel, radii)
            },
            "sphere": {
                "base": {"snowfall.stages": 1, "snowfall.depth": 0.1},
                "voxel": (0.05, [0.05, 0.035, 0.025]),
                "radius": (0.035, [0.1, 0.07, 0.05]),
            },
        }
    return {
        "flat": {  # 2 stages, 0.1 m of snow (as shipped)
            "base": {"snowfall.stages": 2, "snowfall.depth": 0.1},
            "depth": 0.1,
            "voxel": (0.04, [0.04, 0.03, 0.02, 0.015, 0.01]),
            "radius": (0.01, [0.1, 0.07, 0.05, 0.035, 0.025, 0.02]),
        },
        "sphere": {  # the shipped 3 stages, 0.3 m of snow
            "base": {},
            "voxel": (0.05, [0.05, 0.035, 0.025, 0.0175, 0.0125]),
            "radius": (0.025, [0.14, 0.1, 0.07, 0.05, 0.035]),
        },
    }


def flat_sweeps(cfg: dict, work: Path) -> dict:
    def error(run, _runs):
        e = flat_rms(run, FLAT_MARGIN)
        return {"error": e["rms"], **{f"flat_{k}": v for k, v in e.items()}}

    out = {}
    radius, voxels = cfg["voxel"]
    rows, _ = sweep(
        "flat",
        cfg["base"],
        "voxelSize",
        [(f"{v:g}", knobs("flat", v, radius)) for v in voxels],
        work,
        error,
    )
    out["voxelSize"] = {"fixed": {"packages.radius": radius}, "rows": rows}
    voxel, radii = cfg["radius"]
    rows, _ = sweep(
        "flat",
        cfg["base"],
        "radius",
        [(f"{r:g}", knobs("flat", voxel, r)) for r in radii],
        work,
        error,
    )
    out["radius"] = {"fixed": {"levelSet.voxelSize": voxel}, "rows": rows}
    return out


def sphere_sweeps(cfg: dict, work: Path) -> dict:
    out = {}
    radius, voxels = cfg["voxel"]
    rows, runs = sweep(
        "sphere",
        cfg["base"],
        "voxelSize",
        [(f"{v:g}", knobs("sphere", v, radius)) for v in voxels],
        work,
        cell=SPHERE_CELL,
    )
    noise, _ = seed_noise(runs[-1], work, SPHERE_CELL)
    out["voxelSize"] = {"fixed": {"packages.radius": radius}, "rows": rows, "seedNoise": noise}
    voxel, radii = cfg["radius"]
    rows, runs = sweep(
        "sphere",
        cfg["base"],
        "radius",
        [(f"{r:g}", knobs("sphere", voxel, r)) for r in radii],
        work,
        cell=SPHERE_CELL,
    )
    noise, _ = seed_noise(runs[-1], work, SPHERE_CELL)
    out["radius"] = {"fixed": {"levelSet.voxelSize": voxel}, "rows": rows, "seedNoise": noise}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 points per sweep, 1 stage")
    args = parser.parse_args()
    cfg = plan(args.quick)
    work = work_dir("levelset")
    try:
        result = {
            "flat": flat_sweeps(cfg["flat"], work),
            "sphere": sphere_sweeps(cfg["sphere"], work),
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    result["errors"] = {
        "flat": f"RMS depth [m] against the analytic {cfg['flat']['depth']} m, "
        f"{FLAT_MARGIN} m inside the edges",
        "sphere": f"L1 of depth.vti against the sweep's finest run / its mean depth, both "
        f"averaged on {SPHERE_CELL} m cells first (errorRaster: on the raster itself)",
    }
    panels = []
    for scene, unit in (("flat", "RMS depth error [m]"), ("sphere", "L1 vs finest / mean depth")):
        for knob, data in result[scene].items():
            fixed = ", ".join(f"{k.split('.')[-1]} {v:g}" for k, v in data["fixed"].items())
            print(f"\n{scene}: {knob} sweep ({fixed})")
            columns = SWEEP_COLUMNS
            if scene == "flat":
                columns = (
                    SWEEP_COLUMNS[:3]
                    + [
                        ("bias", "flat_bias", "+.4f"),
                        ("std", "flat_std", ".4f"),
                        ("rms 0.2m", "flat_rmsCell", ".4f"),
                    ]
                    + SWEEP_COLUMNS[4:]
                )
            print(table(data["rows"], columns))
            if "seedNoise" in data:
                n = data["seedNoise"]
                print(
                    f"seed-to-seed noise at the finest setting: {n['error']:.4f}"
                    f" (raster {n['errorRaster']:.4f})"
                )
            panels.append(
                {
                    "rows": [
                        {"seconds": r["seconds"], "error": r["error"], "label": r["setting"]}
                        for r in data["rows"]
                    ],
                    "floor": data["seedNoise"]["error"] if "seedNoise" in data else None,
                    "ylabel": unit,
                    "title": f"{scene}: {knob} ({fixed})",
                }
            )
    write_results("levelset", result, args.quick)
    plot_sweep("levelset", args.quick, panels, "Level set: voxel size and package radius")


if __name__ == "__main__":
    main()
