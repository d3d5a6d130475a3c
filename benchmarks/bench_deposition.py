"""Run time against depth error of the two depositions: per package (the thesis' f_c shapes)
and accumulated flux (one smoothed layer per sub-step), on core scenes with a known answer.

For each method and package count, several seeds run the same stage. A method's error is the
RMS over snow-covered 10 cm cells of (depth - that method's mean over all seeds at its largest
count) / mean depth: the noise a user sees. The bias between the methods is the RMS difference
of their two reference means, reported on its own.

    python -m benchmarks.bench_deposition [--quick] [--seeds 6] [--scenes flat,sphere]

Writes benchmarks/results/deposition.json and deposition.png.
"""

from __future__ import annotations

import argparse
import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import snow_core as sc  # noqa: E402
from benchmarks.harness import RESULTS  # noqa: E402
from benchmarks.harness.results import table, write_results  # noqa: E402
from tests.helpers.meshes import box, icosphere  # noqa: E402

CALM = sc.Wind(speed=0.0)
CELL = 0.1  # [m] the error cells


def scene_of(name: str) -> tuple[sc.Scene, dict]:
    """A core scene and its stage: `flat` (a uniform 5-voxel layer) or `sphere` (thesis 4.1)."""
    if name == "flat":
        scene = sc.Scene(voxel_size=0.02, half_width=3)
        scene.add_object("ground", *box((-1.5, -1.5, -0.2), (1.5, 1.5, 0.0)), 0.5)
        stage = dict(volume=0.1 * 4.0, source=((-1.0, -1.0, 0.8), (2, 0, 0), (0, 2, 0)),
                     window=((-0.7, -0.7), (1.4, 1.4)), temperature=-15.0)  # fmt: skip
    else:
        scene = sc.Scene(voxel_size=0.02, half_width=3)
        scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
        scene.add_object("sphere", *icosphere((0, 0, 0.4), 0.4, 3), 0.5)
        stage = dict(volume=0.1, source=((-0.5, -0.5, 1.2), (1, 0, 0), (0, 1, 0)),
                     window=((-0.5, -0.5), (1.0, 1.0)), temperature=-8.0)  # fmt: skip
    return scene, stage


def run(name: str, method: str, count: int, seed: int) -> dict:
    scene, stage = scene_of(name)
    p = sc.StageParams()
    p.temperature = stage["temperature"]
    p.volume = stage["volume"]
    p.source_origin, p.source_u, p.source_v = stage["source"]
    p.seed = seed
    p.deposition = method
    if method == "package":  # the count is set by the package size
        p.package_radius = (3.0 * p.volume / (4.0 * math.pi * count)) ** (1.0 / 3.0)
    else:
        p.package_radius, p.package_count, p.target_error = 0.03, count, 0.0
    p.min_slide_radius = max(0.6 * p.package_radius, 0.9 * 0.02)
    p.validate(0.02)
    start = time.perf_counter()
    stats = scene.run_stage(CALM, p)
    seconds = time.perf_counter() - start
    (x0, y0), (w, _) = stage["window"]
    n = int(round(w / CELL))
    per = 5  # raster points a cell side (2 cm)
    depth = np.asarray(scene.depth_raster((x0, y0), CELL / per, n * per, n * per))
    cells = depth.reshape(n, per, n, per).mean(axis=(1, 3))
    return {"seconds": seconds, "cells": cells, "packages": stats.packages,
            "relative_error": stats.relativeError}  # fmt: skip


def rms_relative(cells: np.ndarray, ref: np.ndarray) -> float:
    covered = ref > 0.1 * ref.mean()
    return float(np.sqrt(np.mean((cells[covered] - ref[covered]) ** 2)) / ref[covered].mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="two counts, three seeds")
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--scenes", default="flat,sphere")
    args = ap.parse_args()
    seeds = range(1, (3 if args.quick else args.seeds) + 1)
    counts = {
        "package": [500, 2000] if args.quick else [500, 2000, 8000, 32000],
        "flux": [2000, 20000] if args.quick else [2000, 8000, 32000, 128000, 512000],
    }
    rows, out = [], {}
    for name in args.scenes.split(","):
        runs = {m: {c: [run(name, m, c, s) for s in seeds] for c in counts[m]} for m in counts}
        refs = {m: np.mean([r["cells"] for r in runs[m][counts[m][-1]]], axis=0) for m in runs}
        bias = rms_relative(refs["flux"], refs["package"])
        out[name] = {"bias": bias, "points": []}
        for m, by_count in runs.items():
            for c, rs in by_count.items():
                errors = [rms_relative(r["cells"], refs[m]) for r in rs]
                packages = int(np.mean([r["packages"] for r in rs]))
                row = {"scene": name, "method": m, "packages": packages,
                       "count": c, "seconds": float(np.mean([r["seconds"] for r in rs])),
                       "error": float(np.mean(errors)), "errorSpread": float(np.std(errors)),
                       "reported": float(np.mean([r["relative_error"] for r in rs]))}  # fmt: skip
                rows.append(row)
                out[name]["points"].append(row)
        print(f"{name}: bias between the methods' many-seed means {bias:.3%}")
    print(table(rows, [("scene", "scene", ""), ("method", "method", ""),
                       ("packages", "packages", "d"), ("s", "seconds", ".2f"),
                       ("error", "error", ".4f"), ("±", "errorSpread", ".4f"),
                       ("reported 1 m", "reported", ".4f")]))  # fmt: skip
    write_results("deposition", {"cell": CELL, "seeds": len(seeds), "scenes": out}, args.quick)
    fig, axes = plt.subplots(1, len(out), figsize=(5 * len(out), 4), squeeze=False)
    for ax, (name, data) in zip(axes[0], out.items(), strict=True):
        for m in counts:
            pts = [p for p in data["points"] if p["method"] == m]
            ax.loglog([p["seconds"] for p in pts], [p["error"] for p in pts], "o-", label=m)
        ax.set(title=f"{name} (bias {data['bias']:.1%})", xlabel="wall time a stage [s]",
               ylabel="RMS depth error of 10 cm cells / mean")  # fmt: skip
        ax.legend()
    fig.tight_layout()
    path = RESULTS / f"deposition{'_quick' if args.quick else ''}.png"
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
