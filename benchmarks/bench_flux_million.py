"""10^6 packages in one stage on `flat`: the per-package deposition (each package writes its
f_c shape, Hinks 2006 §3.5) against the flux deposition (what settles in a sub-step grown as
one layer), the same packages, back to back in one process.

The per-package deposition takes no package smaller than half a voxel diagonal, so the scene
is sized by the count: packages of radius 0.9 voxel and a layer `--layer` voxels deep need a
source of side sqrt(count * 4/3 pi 0.9^3 / layer) voxels (552 voxels, 11 m at 2 cm, for
10^6 packages and 10 voxels). Both methods trace the same count (StageParams.package_count for
flux, the package size for per-package); the uniformity of the result (20-voxel cells over the
inner half of the source) and the volumes are reported beside the times.

    python -m benchmarks.bench_flux_million [--count 1000000] [--voxel 0.02] [--layer 10]
        [--methods flux,package]

Writes benchmarks/results/flux_million.json (flux_million_<count>.json for another count).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import snow_core as sc
from benchmarks.harness.results import table, write_results
from tests.helpers.meshes import box

CALM = sc.Wind(speed=0.0)


def run(method: str, count: int, voxel: float, layer: float) -> dict:
    radius = 0.9 * voxel
    volume = count * 4.0 / 3.0 * math.pi * radius**3
    side = math.sqrt(volume / (layer * voxel))
    h = 0.5 * side
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    scene.add_object("ground", *box((-h - 0.3, -h - 0.3, -0.2), (h + 0.3, h + 0.3, 0.0)), 0.5)
    p = sc.StageParams()
    p.temperature = -15.0
    p.volume = volume
    p.source_origin, p.source_u, p.source_v = (-h, -h, 0.6), (side, 0, 0), (0, side, 0)
    p.package_radius = radius
    p.min_slide_radius = radius
    p.deposition = method
    if method == "flux":
        p.package_count = count
    p.validate(voxel)
    before = scene.snow_volume()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    st = scene.run_stage(CALM, p)
    wall = time.perf_counter() - t0
    # Inner half of the source: 20-voxel cells against the snowfall's depth.
    n = int(0.5 * side / voxel) // 20 * 20
    d = np.asarray(scene.depth_raster((-0.25 * side, -0.25 * side), voxel, n, n))
    cells = d.reshape(n // 20, 20, n // 20, 20).mean(axis=(1, 3))
    brought = st.emitted - st.left - st.discarded
    return {
        "method": method,
        "count": count,
        "packages": st.packages,
        "side": side,
        "wall_seconds": wall,
        "update_seconds": st.updateSeconds,
        "updates": st.updates,
        "growth_passes": st.growthPasses,
        "load_before": load,
        "mean_depth_per_snowfall": float(d.mean()) / (layer * voxel),
        "cell_cv": float(cells.std() / cells.mean()),
        "bare": float((d <= 0).mean()),
        "gain_per_brought": (scene.snow_volume() - before) / brought,
        "voxels": scene.voxel_count(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=1_000_000)
    ap.add_argument("--voxel", type=float, default=0.02)
    ap.add_argument("--layer", type=float, default=10.0, help="snowfall depth [voxels]")
    ap.add_argument("--methods", default="flux,package")
    args = ap.parse_args()
    rows = []
    for m in args.methods.split(","):
        rows.append(run(m, args.count, args.voxel, args.layer))
        print(rows[-1], flush=True)
    print(table(rows, [("method", "method", ""), ("packages", "packages", "d"),
                       ("wall s", "wall_seconds", ".1f"), ("update s", "update_seconds", ".1f"),
                       ("load", "load_before", ".1f"), ("depth", "mean_depth_per_snowfall", ".4f"),
                       ("cell CV", "cell_cv", ".4f"), ("bare", "bare", ".3f"),
                       ("gain/brought", "gain_per_brought", ".4f")]))  # fmt: skip
    by = {r["method"]: r for r in rows}
    ratio = None
    if "flux" in by and "package" in by:
        ratio = by["package"]["wall_seconds"] / by["flux"]["wall_seconds"]
        print(f"per-package / flux wall time: {ratio:.2f}")
    name = "flux_million" if args.count == 1_000_000 else f"flux_million_{args.count}"
    write_results(name, {"voxel": args.voxel, "layer": args.layer, "runs": rows,
                         "ratio": ratio}, False)  # fmt: skip


if __name__ == "__main__":
    main()
