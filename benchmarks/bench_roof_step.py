"""Leeward roof-step drift against ASCE 7-16 §7.7 and EN 1991-1-3 §5.3.6.

The `roof-step` scene (a 6 m building upwind of a 3 m one, 12 m deep, h = 3 m step) for three
upper-roof lengths l_u (ASCE 7's l_u, EN 1991-1-3's b1), wind 5 m/s at 10 m, z0 = 0.03 m,
0.3 m of fresh snow in one day (three 8 h stages), erosion on with the defaults (u*t 0.2 m/s,
A 7e-4 s/m, bed density 150 kg/m³). The flakes are released at 7 m, 1 m above the upper roof,
over a rectangle that starts ~50 m upwind (flakes from 7 m drift 20–50 m in this wind), so
the ground upwind, both roofs and the ground behind them receive snow.

Measured on the last stage's depth raster, averaged across the wind over |y| < 4 m (the
buildings are 12 m wide), in 0.5 m bins along the wind:

- ``groundDepth`` h_g: the ground depth upwind (x in [-15, -8]), for information;
- ``balanced`` h_b: the lower roof's depth far from the step (the last 3 m before its end);
- ``peak``: the highest bin within 2h = 6 m of the step; ``surcharge`` = peak − h_b, the drift
  height as both codes define it (above the balanced roof snow).

Code values from the same snowfall, with the ground snow load p_g = s_k = ρ_bed·g·h_s from
the snowfall depth h_s (0.3 m), the snow on open ground without wind: the ground upwind is
no such reference, as u* > u*t there (0.24–0.28 m/s) scours it bare up to the windward drift
of the building:

- ASCE 7-16 eq. 7.7-1: h_d = 0.43·l_u^(1/3)·(p_g + 10)^(1/4) − 1.5 [ft; l_u in ft (≥ 25 ft),
  p_g in psf], h_d ≤ the clear height above the balanced snow;
- EN 1991-1-3 §5.3.6 (eq. 5.8): μ_w = (b1 + b2)/(2h) ≤ γh/s_k (γ = 2 kN/m³), 0.8 ≤ μ_w ≤ 4;
  μ_s = 0 (flat upper roof); μ_2 = μ_s + μ_w at the step, μ_1 = 0.8 beyond l_s = 2h
  (5 ≤ l_s ≤ 15 m). As depths in the bed density: peak = μ_2·h_s, surcharge = (μ_2 − μ_1)·h_s.

Writes benchmarks/results/roof_step.json and roof_step.png. Usage (from the checkout root)::

    python -m benchmarks.bench_roof_step [--lengths 10 20 30] [--work DIR] [--analyse-only]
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

from benchmarks.harness import RESULTS
from benchmarks.harness.cases import make_case
from benchmarks.harness.record import read_depth
from benchmarks.harness.runner import run_in_child

FT = 0.3048  # m
PSF = 47.880258  # Pa
G = 9.81
STEP_H = 3.0  # height difference h [m]
UPPER_H = 6.0
LOWER_LENGTH = 12.0  # b2 [m]
EN_GAMMA = 2.0  # kN/m³, EN 1991-1-3 §5.3.6 (3)
RELEASE = 7.0  # m
BASE: dict[str, Any] = {
    "snowfall.depth": 0.3,
    "snowfall.duration": 24.0,
    "snowfall.stages": 3,
    "snowfall.erosion.enabled": True,
    "levelSet.voxelSize": 0.1,
    "packages.radius": 0.2,
    "packages.minSlideRadius": 0.1,
    # 1 m cells at the surface (0.5 m at the step's edges): the 3 m step spans 3-6 cells.
    "wind.cellSize": 2.0,
    "wind.surfaceLevel": [1, 2],
    "wind.iterations": 200,
    "wind.sampleSpacing": 0.5,
}


def source(upper_length: float) -> dict[str, Any]:
    x0 = -65.0
    x1 = upper_length - 3.0
    return {
        "snowfall.source.origin": [x0, -8.0, RELEASE],
        "snowfall.source.u": [x1 - x0, 0.0, 0.0],
        "snowfall.source.v": [0.0, 16.0, 0.0],
    }


def run(case: Path) -> float:
    """Wall seconds of one run in a fresh process, its start-up included."""
    start = time.perf_counter()
    run_in_child(case)
    return time.perf_counter() - start


def asce_hd(upper_length: float, p_g_pa: float) -> float:
    """ASCE 7-16 eq. 7.7-1 leeward drift height [m] for l_u [m] and p_g [Pa]."""
    lu_ft = max(upper_length / FT, 25.0)
    pg_psf = p_g_pa / PSF
    return max(0.43 * lu_ft ** (1 / 3) * (pg_psf + 10.0) ** 0.25 - 1.5, 0.0) * FT


def en_mu(upper_length: float, s_k_kn: float) -> dict[str, float]:
    """EN 1991-1-3 §5.3.6 coefficients for a flat upper roof (μ_s = 0)."""
    mu_w = (upper_length + LOWER_LENGTH) / (2 * STEP_H)
    mu_w = min(mu_w, EN_GAMMA * STEP_H / s_k_kn)
    mu_w = float(np.clip(mu_w, 0.8, 4.0))
    return {"muW": mu_w, "mu2": mu_w, "mu1": 0.8, "ls": float(np.clip(2 * STEP_H, 5.0, 15.0))}


def profile(case: Path, upper_length: float) -> dict[str, Any]:
    stats = json.loads((case / "snow" / "stats.json").read_text())
    last = stats["stages"][-1]["stage"]
    depth, origin, spacing = read_depth(case / "snow" / f"stage_{last:04d}" / "depth.vti")
    x = origin[0] + spacing * np.arange(depth.shape[0])
    y = origin[1] + spacing * np.arange(depth.shape[1])
    across = np.abs(y) < 4.0
    column = depth[:, across].mean(axis=1)  # across-wind mean per x
    up = (x >= -15.0) & (x <= -8.0)
    h_g = float(column[up].mean())
    edges = np.arange(upper_length, upper_length + LOWER_LENGTH + 1e-9, 0.5)
    centres = 0.5 * (edges[:-1] + edges[1:])
    bins = np.array(
        [column[(x >= a) & (x < b)].mean() for a, b in zip(edges[:-1], edges[1:], strict=True)]
    )
    distance = centres - upper_length
    far = distance >= LOWER_LENGTH - 3.0
    h_b = float(bins[far].mean())
    near = distance <= 2 * STEP_H
    k = int(np.argmax(np.where(near, bins, -np.inf)))
    upper = (x >= 1.0) & (x <= upper_length - 1.0)
    return {
        "groundDepth": h_g,
        "upperRoofDepth": float(column[upper].mean()),
        "balanced": h_b,
        "peak": float(bins[k]),
        "peakAt": float(distance[k]),
        "surcharge": float(bins[k] - h_b),
        "profile": {"distance": distance.tolist(), "depth": bins.tolist()},
        "seconds": {
            k: round(sum(st["seconds"][k] for st in stats["stages"]), 1)
            for k in stats["stages"][0]["seconds"]
        },
        "stages": [
            {
                "stage": s["stage"],
                "windReason": s["windReason"],
                "cells": s["cells"],
                "packages": s["packages"],
                "volume": s["volume"],
                "erosion": s.get("erosion"),
                "seconds": s["seconds"],
            }
            for s in stats["stages"]
        ],
    }


def compare(upper_length: float, measured: dict[str, Any], bed_density: float) -> dict[str, Any]:
    h_s = BASE["snowfall.depth"]  # the codes' ground snow: what fell, before the wind moved it
    p_g = bed_density * G * h_s  # Pa
    h_d = asce_hd(upper_length, p_g)
    h_c = STEP_H - measured["balanced"]
    en = en_mu(upper_length, p_g / 1000.0)
    return {
        "pgPa": p_g,
        "pgPsf": p_g / PSF,
        "asce": {
            "hd": min(h_d, h_c),
            "hdUncapped": h_d,
            "width": 4 * min(h_d, h_c),
            "ratio": measured["surcharge"] / min(h_d, h_c),
        },
        "en": {
            **en,
            "peak": en["mu2"] * h_s,
            "surcharge": (en["mu2"] - en["mu1"]) * h_s,
            "ratioPeak": measured["peak"] / (en["mu2"] * h_s),
            "ratioSurcharge": measured["surcharge"] / ((en["mu2"] - en["mu1"]) * h_s),
            "simMu2": measured["peak"] / h_s,
        },
    }


def plot(results: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = results["runs"]
    fig, axes = plt.subplots(1, len(rows), figsize=(5 * len(rows), 4), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, r in zip(axes, rows, strict=True):
        m, c = r["measured"], r["codes"]
        d = np.asarray(m["profile"]["distance"])
        ax.plot(d, m["profile"]["depth"], "k.-", label="Snowdrift (|y| < 4 m mean)")
        hb = m["balanced"]
        hd, w = c["asce"]["hd"], c["asce"]["width"]
        ax.plot([0, w, LOWER_LENGTH], [hb + hd, hb, hb], "C0--", label="ASCE 7-16 (on h_b)")
        en = c["en"]
        hg = BASE["snowfall.depth"]
        ls = en["ls"]
        ax.plot(
            [0, ls, LOWER_LENGTH],
            [en["mu2"] * hg, en["mu1"] * hg, en["mu1"] * hg],
            "C3-.",
            label="EN 1991-1-3 (μ·h_s)",
        )
        ax.axhline(hg, color="0.6", lw=0.8, label="snowfall h_s")
        ax.set_title(f"l_u = {r['upperLength']:g} m")
        ax.set_xlabel("distance from the step on the lower roof [m]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("snow depth [m]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lengths", type=float, nargs="+", default=[10.0, 20.0, 30.0])
    parser.add_argument("--work", type=Path, default=None, help="keep the cases here")
    parser.add_argument("--analyse-only", action="store_true")
    parser.add_argument(
        "--no-erosion",
        action="store_true",
        help="deposition only (writes roof_step_no_erosion.json/png)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="skip: no short version of these CFD runs is meaningful (snowdrift bench --quick)",
    )
    parser.add_argument(
        "--dispersion",
        action="store_true",
        help="wind.turbulentDispersion on (writes roof_step_dispersion.json/png)",
    )
    parser.add_argument(
        "--deposition",
        choices=("threshold", "tominaga"),
        default=None,
        help="snowfall.erosion.deposition (writes roof_step_<law>.json/png)",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed (default: the scene's; writes *_seedN)"
    )
    parser.add_argument(
        "--stages", type=int, default=None, help="snowfall.stages (default 3; writes *_stagesN)"
    )
    args = parser.parse_args()
    if args.quick:
        print("bench_roof_step.py: skipped with --quick (about 45 min on 2 loaded cores)")
        return
    base = {**BASE, "snowfall.erosion.enabled": not args.no_erosion}
    name = "roof_step_no_erosion" if args.no_erosion else "roof_step"
    if args.dispersion:
        base["wind.turbulentDispersion"] = True
        name += "_dispersion"
    if args.deposition is not None:
        base["snowfall.erosion.deposition"] = args.deposition
        name += f"_{args.deposition}"
    if args.seed is not None:
        base["seed"] = args.seed
        name += f"_seed{args.seed}"
    if args.stages is not None:
        base["snowfall.stages"] = args.stages
        name += f"_stages{args.stages}"
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_roof_step_"))
    work.mkdir(parents=True, exist_ok=True)
    from coupler.config import load_properties

    rows = []
    for lu in args.lengths:
        case = work / f"roof-step-lu{lu:g}"
        wall = None
        if not args.analyse_only:
            make_case(
                case,
                "roof-step",
                {**base, **source(lu)},
                upper_length=lu,
                lower_length=LOWER_LENGTH,
            )
            wall = run(case)
            print(f"l_u = {lu:g} m: {wall:.0f} s wall", flush=True)
        bed = load_properties(case).snowfall.erosion.bed_density
        measured = profile(case, lu)
        rows.append(
            {
                "upperLength": lu,
                "wall": wall,
                "measured": measured,
                "codes": compare(lu, measured, bed),
            }
        )
    results = {
        "scene": "roof-step",
        "overrides": base,
        "releaseHeight": RELEASE,
        "lowerLength": LOWER_LENGTH,
        "stepHeight": STEP_H,
        "machine": {"cpus": os.cpu_count(), "loadAverage": list(os.getloadavg())},
        "runs": rows,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(results, indent=1))
    plot(results, RESULTS / f"{name}.png")
    print("l_u [m]  h_g    h_b    peak   surcharge  ASCE h_d  ratio  EN μ2·h_s  ratio  sim μ2")
    for r in rows:
        m, c = r["measured"], r["codes"]
        print(
            f"{r['upperLength']:6.0f}  {m['groundDepth']:.3f}  {m['balanced']:.3f}  "
            f"{m['peak']:.3f}  {m['surcharge']:9.3f}  {c['asce']['hd']:8.3f}  "
            f"{c['asce']['ratio']:5.2f}  {c['en']['peak']:9.3f}  {c['en']['ratioPeak']:5.2f}  "
            f"{c['en']['simMu2']:6.2f}"
        )


if __name__ == "__main__":
    main()
