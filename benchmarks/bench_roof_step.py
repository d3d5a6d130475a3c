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

Several seeds (``--seeds 1 2 3 4 5``) give each l_u's seed spread: the mean, standard
deviation and coefficient of variation of the surcharge and of both codes' ratios.

``--shared-wind`` solves each l_u's wind once, on the bare roofs, and uses it for every stage
of every seed: ``wind.remeshTolerance`` is raised so that no stage re-solves, and a seed's
stage-0 solve is copied from the first seed's case when it would be the same computation (the
same inputs but the seed, the same snow-surface file; one-rank OpenFOAM is deterministic).
This removes the drift's feedback through the wind solved on the snow, by design.

Writes benchmarks/results/roof_step[...].json and .png. Usage (from the checkout root)::

    python -m benchmarks.bench_roof_step [--lengths 10 20 30] [--speed 9] [--seeds 1 2 3]
        [--package-deposition flux] [--shared-wind] [--work DIR] [--analyse-only]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.harness import RESULTS, ROOT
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


FROZEN_WIND = 1e6  # wind.remeshTolerance [surface cells] that no snow surface reaches


def run(case: Path, donor: Path | None = None) -> float:
    """Wall seconds of one run in a fresh process, its start-up included; with ``donor``
    the winds that would be the donor's solves are copied from it (:func:`shared_solve`)."""
    start = time.perf_counter()
    if donor is None:
        run_in_child(case)
    else:
        cmd = [sys.executable, "-m", "benchmarks.bench_roof_step", "--child", str(case)]
        proc = subprocess.run(
            [*cmd, "--donor", str(donor)], cwd=ROOT, capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise RuntimeError(f"{case}: run failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return time.perf_counter() - start


OVERRIDES_FILE = "bench_overrides.json"  # in a case: the settings the benchmark made it with


def complete(case: Path, overrides: dict[str, Any]) -> bool:
    """True when ``case`` was made with ``overrides`` and ran every stage (kept from before)."""
    made, stats = case / OVERRIDES_FILE, case / "snow" / "stats.json"
    if not made.is_file() or not stats.is_file():
        return False
    if json.loads(made.read_text()) != json.loads(json.dumps(overrides)):
        return False
    from coupler.config import load_properties

    done = len(json.loads(stats.read_text())["stages"])
    return done == load_properties(case).snowfall.stages


def same_but_seed(case: Path, donor: Path) -> bool:
    """True when two cases' snowProperties differ at most in the seed."""
    from coupler.config import load_properties

    a, b = load_properties(case), load_properties(donor)
    return dataclasses.replace(a, seed=b.seed) == b


def shared_solve(donor: Path) -> None:
    """Make :meth:`WindCase.solve` copy the donor case's solve of the same stage when it is
    the same computation: inputs equal but the seed, and the snow surface it meshes equal to
    the byte. Any other solve runs OpenFOAM as usual."""
    from coupler.case import layout
    from coupler.wind.case import SolveInfo, WindCase

    real = WindCase.solve

    def solve(self: WindCase, surface_stl: Path, stage: int, warm_start: bool = True) -> Any:
        time_dir = donor / layout.time_name(stage)
        work = layout.wind_work_dir(donor, stage)
        seen = work / "constant" / "triSurface" / layout.SURFACE_NAME
        same = (
            time_dir.is_dir()
            and seen.is_file()
            and seen.read_bytes() == Path(surface_stl).read_bytes()
            and same_but_seed(self.case_dir, donor)
        )
        if not same:
            return real(self, surface_stl, stage, warm_start)
        with layout.atomic_path(self.case_dir / layout.time_name(stage)) as tmp:
            shutil.copytree(time_dir, tmp, copy_function=layout.link_or_copy)
        shutil.copytree(work, layout.wind_work_dir(self.case_dir, stage), dirs_exist_ok=True)
        (self.case_dir / layout.FOAM_MARKER).touch()
        record = json.loads((donor / "snow" / "stats.json").read_text())["stages"][stage]
        print(f"stage {stage}: wind copied from {donor}", flush=True)
        return SolveInfo(stage, layout.time_name(stage), record["cells"], 0, True, 0.0, 0.0)

    WindCase.solve = solve  # type: ignore[method-assign]


def child_main(case: Path, donor: Path) -> None:
    from coupler.loop.stages import run_case

    shared_solve(donor)
    run_case(case, show_progress=False)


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
    # The drift's volume per metre of step: the lower roof's snow above h_b.
    on_lower = (x >= upper_length) & (x <= upper_length + LOWER_LENGTH)
    excess = float(np.sum(np.maximum(column[on_lower] - h_b, 0.0)) * spacing)
    loads = {}
    table = case / "snow" / f"stage_{last:04d}" / "loads.csv"
    if table.is_file():
        from coupler.output.load_table import read_loads_csv

        low = {r["object"]: r for r in read_loads_csv(table)}.get("low", {})
        loads = {k: float(v) for k, v in low.items() if k != "object" and v != ""}
    return {
        "groundDepth": h_g,
        "upperRoofDepth": float(column[upper].mean()),
        "balanced": h_b,
        "peak": float(bins[k]),
        "peakAt": float(distance[k]),
        "surcharge": float(bins[k] - h_b),
        "driftVolumePerMetre": excess,
        "lowerRoofLoads": loads,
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

    lengths = sorted({r["upperLength"] for r in results["runs"]})
    fig, axes = plt.subplots(1, len(lengths), figsize=(5 * len(lengths), 4), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, lu in zip(axes, lengths, strict=True):
        rows = [r for r in results["runs"] if r["upperLength"] == lu]
        for k, r in enumerate(rows):
            m = r["measured"]
            d = np.asarray(m["profile"]["distance"])
            label = f"Snowdrift, seed {r['seed']} (|y| < 4 m mean)"
            ax.plot(
                d,
                m["profile"]["depth"],
                ".-",
                color=f"{0.1 + 0.6 * k / len(rows):.2f}",
                label=label,
            )
        m, c = rows[0]["measured"], rows[0]["codes"]
        hb = float(np.mean([r["measured"]["balanced"] for r in rows]))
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
        ax.set_title(f"l_u = {lu:g} m")
        ax.set_xlabel("distance from the step on the lower roof [m]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("snow depth [m]")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def spread(values: list[float]) -> dict[str, float]:
    """Mean, sample standard deviation and coefficient of variation over the seeds."""
    v = np.asarray(values, dtype=float)
    std = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    mean = float(v.mean())
    return {"mean": mean, "std": std, "cv": std / mean if mean else float("nan"), "n": len(v)}


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per l_u: the seed spread of the surcharge and of both codes' ratios."""
    out = []
    for lu in sorted({r["upperLength"] for r in rows}):
        runs = [r for r in rows if r["upperLength"] == lu]
        out.append(
            {
                "upperLength": lu,
                "seeds": [r["seed"] for r in runs],
                "surcharge": spread([r["measured"]["surcharge"] for r in runs]),
                "peak": spread([r["measured"]["peak"] for r in runs]),
                "peakAt": spread([r["measured"]["peakAt"] for r in runs]),
                "balanced": spread([r["measured"]["balanced"] for r in runs]),
                "driftVolumePerMetre": spread([r["measured"]["driftVolumePerMetre"] for r in runs]),
                "asceRatio": spread([r["codes"]["asce"]["ratio"] for r in runs]),
                "enRatioPeak": spread([r["codes"]["en"]["ratioPeak"] for r in runs]),
                "enRatioSurcharge": spread([r["codes"]["en"]["ratioSurcharge"] for r in runs]),
            }
        )
    return out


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
        "--package-deposition",
        choices=("package", "flux"),
        default=None,
        help="packages.deposition (writes *_<method>)",
    )
    parser.add_argument(
        "--speed", type=float, default=None, help="wind.speed at 10 m (default 5; writes *_Nms)"
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed (default: the scene's; writes *_seedN)"
    )
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="several seeds (writes *_seedsN)"
    )
    parser.add_argument(
        "--shared-wind",
        action="store_true",
        help="one wind per l_u on the bare roofs for every stage and seed (writes *_sharedwind)",
    )
    parser.add_argument(
        "--stages", type=int, default=None, help="snowfall.stages (default 3; writes *_stagesN)"
    )
    parser.add_argument(
        "--keep-done",
        action="store_true",
        help="keep the cases in --work that finished every stage with these settings",
    )
    parser.add_argument("--child", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--donor", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child_main(args.child, args.donor)
        return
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
    if args.package_deposition is not None:
        base["packages.deposition"] = args.package_deposition
        name += f"_{args.package_deposition}"
    if args.speed is not None:
        base["wind.speed"] = args.speed
        name += f"_{args.speed:g}ms"
    seeds: list[int | None] = [args.seed]
    if args.seeds is not None:
        seeds = list(args.seeds)
        name += f"_seeds{len(seeds)}"
    elif args.seed is not None:
        name += f"_seed{args.seed}"
    if args.shared_wind:
        base["wind.remeshTolerance"] = FROZEN_WIND
        name += "_sharedwind"
    if args.stages is not None:
        base["snowfall.stages"] = args.stages
        name += f"_stages{args.stages}"
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_roof_step_"))
    work.mkdir(parents=True, exist_ok=True)
    from coupler.config import load_properties

    rows = []
    for lu in args.lengths:
        donor = None
        for seed in seeds:
            overrides = {**base, **source(lu)}
            suffix = ""
            if seed is not None:
                overrides["seed"] = seed
                suffix = f"-seed{seed}" if args.seeds is not None else ""
            case = work / f"roof-step-lu{lu:g}{suffix}"
            wall = None
            if args.keep_done and complete(case, overrides):
                print(f"l_u = {lu:g} m, seed {seed}: kept from {case}", flush=True)
            elif not args.analyse_only:
                make_case(case, "roof-step", overrides, upper_length=lu, lower_length=LOWER_LENGTH)
                (case / OVERRIDES_FILE).write_text(json.dumps(overrides))
                load = os.getloadavg()
                wall = run(case, donor)
                print(
                    f"l_u = {lu:g} m, seed {seed}: {wall:.0f} s wall (load {load[0]:.1f})",
                    flush=True,
                )
            if args.shared_wind and donor is None:
                donor = case
            props = load_properties(case)
            measured = profile(case, lu)
            rows.append(
                {
                    "upperLength": lu,
                    "seed": props.seed,
                    "wall": wall,
                    "measured": measured,
                    "codes": compare(lu, measured, props.snowfall.erosion.bed_density),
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
        "spread": summary(rows),
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(results, indent=1))
    plot(results, RESULTS / f"{name}.png")
    print(
        "l_u [m]  seed  h_g    h_b    peak   surcharge  ASCE h_d  ratio  EN μ2·h_s  ratio  sim μ2"
    )
    for r in rows:
        m, c = r["measured"], r["codes"]
        print(
            f"{r['upperLength']:6.0f}  {r['seed']:4d}  {m['groundDepth']:.3f}  "
            f"{m['balanced']:.3f}  {m['peak']:.3f}  {m['surcharge']:9.3f}  {c['asce']['hd']:8.3f}  "
            f"{c['asce']['ratio']:5.2f}  {c['en']['peak']:9.3f}  {c['en']['ratioPeak']:5.2f}  "
            f"{c['en']['simMu2']:6.2f}"
        )
    for sp in results["spread"]:
        sur, asce, en = sp["surcharge"], sp["asceRatio"], sp["enRatioPeak"]
        print(
            f"l_u {sp['upperLength']:g} m, {sur['n']} seeds: surcharge {sur['mean']:.3f} ± "
            f"{sur['std']:.3f} m (CV {sur['cv']:.1%}); "
            f"ASCE {asce['mean']:.2f} ± {asce['std']:.2f}; EN {en['mean']:.2f} ± {en['std']:.2f}"
        )


if __name__ == "__main__":
    main()
