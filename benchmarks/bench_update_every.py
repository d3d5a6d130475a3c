"""``packages.updateEvery``: valid collisions buffered per level-set update (§3.5.3).

Fewer updates are cheaper, but packages then collide with a surface that lags the snow
already put down. Sweep on ``sphere`` (thesis §4.1, no wind); error = L1 of depth.vti
against the run with the most frequent updates, relative to its mean depth, both averaged
on 0.2 m cells (``errorRaster``: on the raster itself); the same finest settings with
another seed give the seed-to-seed noise floor. ``flat`` RMS against the analytic depth is
reported alongside (error that needs no reference). Writes
benchmarks/results/update_every.json and update_every.png (``_quick`` with --quick).

    python3 -m benchmarks.bench_update_every [--quick]
"""

from __future__ import annotations

import argparse
import shutil

from benchmarks.harness.cases import slide_radius, work_dir
from benchmarks.harness.metrics import flat_rms
from benchmarks.harness.plots import plot_sweep
from benchmarks.harness.results import table, write_results
from benchmarks.harness.sweeps import SWEEP_COLUMNS, seed_noise, sweep

CELL = 0.2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 settings, 1 stage, coarse")
    args = parser.parse_args()
    if args.quick:
        values = [1600, 400, 100, 25]
        sphere_base = {"snowfall.stages": 1, "snowfall.depth": 0.1, "levelSet.voxelSize": 0.035}
        flat_base = {
            "snowfall.stages": 1,
            "snowfall.depth": 0.1,
            "levelSet.voxelSize": 0.025,
            "packages.radius": 0.05,
        }
        flat_depth, flat_values = 0.1, [1600, 100, 25]
    else:
        values = [3200, 1600, 800, 400, 200, 100, 50, 25, 10]
        sphere_base = {}  # shipped: 3 stages, 0.3 m, voxel 0.025, radius 0.05, updateEvery 100
        flat_base = {
            "snowfall.stages": 2,
            "snowfall.depth": 0.1,
            "levelSet.voxelSize": 0.015,
            "packages.radius": 0.03,
        }
        flat_depth, flat_values = 0.1, [3200, 800, 200, 50, 10]
    flat_base["packages.minSlideRadius"] = slide_radius(
        "flat", flat_base["packages.radius"], flat_base["levelSet.voxelSize"]
    )
    if sphere_base:
        sphere_base["packages.minSlideRadius"] = slide_radius(
            "sphere", 0.05, sphere_base["levelSet.voxelSize"]
        )
    work = work_dir("update_every")
    try:
        rows, runs = sweep(
            "sphere",
            sphere_base,
            "updateEvery",
            [(str(v), {"packages.updateEvery": v}) for v in values],
            work,
            cell=CELL,
        )
        noise, _ = seed_noise(runs[-1], work, CELL)

        def flat_error(run, _runs):
            e = flat_rms(run, 0.35)
            return {"error": e["rms"], **{f"flat_{k}": v for k, v in e.items()}}

        flat_rows, _ = sweep(
            "flat",
            flat_base,
            "updateEvery",
            [(str(v), {"packages.updateEvery": v}) for v in flat_values],
            work,
            flat_error,
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"\nsphere: updateEvery sweep (error: L1 vs updateEvery {values[-1]}, {CELL} m cells)")
    print(table(rows, SWEEP_COLUMNS + [("updates", "updates", "d")]))
    print(f"seed-to-seed noise: {noise['error']:.4f} (raster {noise['errorRaster']:.4f})")
    print(f"\nflat: updateEvery sweep (error: RMS depth vs analytic {flat_depth} m)")
    print(
        table(
            flat_rows,
            SWEEP_COLUMNS[:3]
            + [("bias", "flat_bias", "+.4f")]
            + SWEEP_COLUMNS[4:]
            + [("updates", "updates", "d")],
        )
    )
    write_results(
        "update_every",
        {
            "sphere": {"base": sphere_base, "rows": rows, "seedNoise": noise},
            "flat": {"base": flat_base, "analyticDepth": flat_depth, "rows": flat_rows},
        },
        args.quick,
    )
    plot_sweep(
        "update_every",
        args.quick,
        [
            {
                "rows": [
                    {"seconds": r["seconds"], "error": r["error"], "label": r["setting"]}
                    for r in rows
                ],
                "floor": noise["error"],
                "ylabel": "L1 vs finest / mean depth",
                "title": "sphere: updateEvery",
            },
            {
                "rows": [
                    {"seconds": r["seconds"], "error": r["error"], "label": r["setting"]}
                    for r in flat_rows
                ],
                "ylabel": "RMS depth error [m]",
                "title": f"flat: updateEvery (analytic {flat_depth} m)",
            },
        ],
        "updateEvery: collisions per level-set update",
    )


if __name__ == "__main__":
    main()
