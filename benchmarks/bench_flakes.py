"""Snowflake animation speed seconds per frame against the flake count, CFD excluded,
and pisoFoam seconds per frame of the transient wind on a small scene.

Target: 10k flakes x 300 frames in under 2 minutes on 2 cores, CFD excluded (the thesis took
45 min for 512 flakes x 300 frames in 2006). Writes ``benchmarks/results/flakes.json``
(``flakes_quick.json`` with --quick).

    python -m benchmarks.bench_flakes [--quick] [--no-cfd]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import snow_core as sc
from benchmarks.harness import RESULTS
from tests.helpers.meshes import box

FPS = 30.0


def flake_scene() -> sc.Scene:
    """20 m x 20 m ground with two houses, 5 cm voxels (the default scenes' scale)."""
    scene = sc.Scene(voxel_size=0.05, half_width=3)
    scene.add_object("ground", *box((-10, -10, -0.5), (10, 10, 0)), 0.8)
    scene.add_object("house_a", *box((-4, -2, -0.2), (0, 2, 3)), 0.5)
    scene.add_object("house_b", *box((3, -5, -0.2), (6, -1, 2)), 0.5)
    return scene


def swirl_wind(phase: float) -> sc.Wind:
    """A sampled 0.25 m grid: log-law-like shear plus a travelling vortex street (per frame)."""
    spacing = 0.25
    n = (81, 81, 33)
    x, y, z = np.meshgrid(
        *(np.arange(k) * spacing + o for k, o in zip(n, (-10, -10, 0), strict=True)), indexing="ij"
    )
    u = np.zeros((*n, 3), np.float32)
    u[..., 0] = 4.0 * np.log1p(z / 0.05) / np.log1p(10 / 0.05)
    u[..., 1] = 1.5 * np.sin(0.8 * x - phase) * np.exp(-z / 3)
    u[..., 2] = 0.5 * np.cos(0.8 * y + phase) * np.exp(-z / 3)
    return sc.Wind(speed=4.0, velocity=u, origin=(-10, -10, 0), spacing=spacing)


def params(threads: int) -> sc.FlakeParams:
    p = sc.FlakeParams()
    p.temperature = -3.0
    p.source_origin, p.source_u, p.source_v = (-10, -10, 8), (20, 0, 0), (0, 20, 0)
    p.threads = threads
    return p


def bench_flakes(counts: list[int], frames: int, threads: int) -> list[dict]:
    scene = flake_scene()
    winds = [swirl_wind(0.1 * k) for k in range(4)]  # a new wind each frame, cycled
    rows = []
    for count in counts:
        flakes = sc.FlakeSystem(scene, params(threads), count, 1)
        t0 = time.perf_counter()
        for k in range(frames):
            flakes.step_frame(winds[k % len(winds)], 1.0 / FPS)
        seconds = time.perf_counter() - t0
        c = flakes.counters
        rows.append(
            {
                "flakes": count,
                "threads": threads or os.cpu_count(),
                "frames": frames,
                "secondsPerFrame": seconds / frames,
                "stepsPerFlakeFrame": c["steps"] / (count * frames),
                "respawnedPerFrame": c["respawned"] / frames,
            }
        )
        print(
            f"  {count:>7} flakes, {rows[-1]['threads']} thread(s): "
            f"{seconds / frames * 1e3:8.2f} ms/frame "
            f"({rows[-1]['stepsPerFlakeFrame']:.2f} steps per flake and frame)",
            flush=True,
        )
    return rows


def bench_target(threads: int) -> dict:
    scene = flake_scene()
    winds = [swirl_wind(0.1 * k) for k in range(4)]
    flakes = sc.FlakeSystem(scene, params(threads), 10000, 1)
    t0 = time.perf_counter()
    for k in range(300):
        flakes.step_frame(winds[k % 4], 1.0 / FPS)
    seconds = time.perf_counter() - t0
    return {"flakes": 10000, "frames": 300, "seconds": seconds, "targetSeconds": 120.0}


def bench_pisofoam(quick: bool) -> dict:
    """pisoFoam on the built-in cube scene's snow-free surface, 3 frames at 30 fps."""
    from benchmarks.harness.cases import make_case
    from coupler.flakes.animate import run_flakes
    from tests.helpers.cases import fake_bare_stage

    level = [1, 1] if quick else [1, 2]
    with tempfile.TemporaryDirectory() as tmp:
        case = make_case(
            Path(tmp) / "cube",
            "cube",
            {
                "wind.cellSize": 0.5,
                "wind.surfaceLevel": level,
                "wind.sampleSpacing": 0.1,
                "levelSet.voxelSize": 0.04,
                "packages.radius": 0.08,
                "packages.minSlideRadius": 0.04,
            },
        )
        fake_bare_stage(case)
        frames = 3
        summary = run_flakes(case, frames=frames, fps=FPS, count=1000, show_progress=False)
        log = (case / "flakes" / "wind" / "log.pisoFoam").read_text()
        times = re.findall(r"ExecutionTime = ([0-9.eE+-]+) s", log)
        solver_seconds = float(times[-1]) if times else float("nan")
    w = summary["wind"]
    return {
        "scene": f"cube, cellSize 0.5, surfaceLevel {tuple(level)}",
        "cells": w["cells"],
        "deltaT": w["deltaT"],
        "stepsPerFrame": w["stepsPerFrame"],
        "frames": frames,
        "fps": FPS,
        "pisoFoamSecondsPerFrame": solver_seconds / frames,
        "windSecondsPerFrame": summary["secondsPerFrame"]["wind"],
        "meshSeconds": summary["seconds"]["cfdSetup"],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer frames, coarser CFD")
    parser.add_argument("--no-cfd", action="store_true", help="skip the pisoFoam part")
    args = parser.parse_args()
    frames = 10 if args.quick else 30
    print(f"flake simulation, {frames} frames at {FPS:g} fps, new wind grid each frame:")
    rows = bench_flakes([1000, 10000, 100000], frames, threads=0)
    rows += bench_flakes([10000], frames, threads=1)
    target = bench_target(threads=0)
    ok = target["seconds"] < target["targetSeconds"]
    print(
        f"10k flakes x 300 frames: {target['seconds']:.1f} s "
        f"(target < {target['targetSeconds']:.0f} s: {'met' if ok else 'MISSED'})"
    )
    result = {
        "cpus": os.cpu_count(),
        "loadAverage": os.getloadavg()[0],
        "simulation": rows,
        "target": target,
    }
    if not args.no_cfd:
        print("pisoFoam transient wind, cube scene:", flush=True)
        cfd = bench_pisofoam(args.quick)
        result["pisoFoam"] = cfd
        print(
            f"  {cfd['cells']} cells, {cfd['stepsPerFrame']} steps/frame: "
            f"{cfd['pisoFoamSecondsPerFrame']:.2f} s/frame pisoFoam, "
            f"{cfd['windSecondsPerFrame']:.2f} s/frame wind wall time (solve + sampling)"
        )
    print()
    print(f"{'flakes':>8} {'threads':>7} {'ms/frame':>9} {'s per 300 frames':>17}")
    for r in rows:
        ms = r["secondsPerFrame"] * 1e3
        print(f"{r['flakes']:>8} {r['threads']:>7} {ms:>9.2f} {ms * 0.3:>17.2f}")
    out = RESULTS / f"flakes{'_quick' if args.quick else ''}.json"  # quick never replaces full
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
