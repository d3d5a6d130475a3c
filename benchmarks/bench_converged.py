"""Converged snow on the shipped scenes: how far one run's drift map is from the physics'
answer, and whether the error it reports says so.

The wind of `houses` is solved once (one run through the stage loop, as shipped); its stages
then run in the core for ten seeds with that wind (a shipped run reuses it too: the snow moves
less than ``wind.remeshTolerance``). Measured, with the targets:

- open ground upwind of the houses (x -14..-9 m, |y| < 10 m): bare raster points (<= 2 %) and
  the coefficient of variation of 1 m block means (<= 5 %), each seed;
- each house's windward drift, its 2 m upwind band: volume and peak depth, CV over the seeds
  (<= 3 %); the peak is the drift's, the highest point of its cross-section (the band's depth
  averaged along the wall), and the band's single highest raster point is given beside it;
- honest error bars on `flat`, `sphere` and `houses`: the median over snow-covered 1 m cells of
  (the reported standard error) / (the standard deviation over the seeds), in [0.67, 1.5];
- a shadow's edge: windless, vertical fall (no lift) from a source ending at x = 0 onto flat
  ground; the 10-90 % rise of the depth across it against the kernel + 2 voxels;
- the windward bands' and the lee bands' mean depths against the mean of several seeds of the
  per-package deposition (10 %).

    python -m benchmarks.bench_converged [--quick] [--seeds 10] [--package-seeds 4]
    python -m benchmarks.bench_converged --measure CASE   # one finished houses case's figures
    python -m benchmarks.bench_converged --keep DIR       # keep the cases (DIR/houses: render it)
    python -m benchmarks.bench_converged --only houses --set snowfall.targetError=0.04

Writes benchmarks/results/converged[_KEY=VALUE][_quick].json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv

from benchmarks.harness import RESULTS
from benchmarks.harness.results import write_results
from coupler.case.scenes import houses_scene, write_scene
from coupler.config import edit_properties, load_properties
from coupler.loop.core import ERROR_CELL, Box, build_scene, core_wind, run_domain, stage_params
from coupler.loop.pieces import piece_stream
from coupler.loop.stages import run_case
from coupler.output.depth_error import batch_depths
from coupler.output.stage import depth_raster
from coupler.wind.sample import SampledWind, read_wind_vti
from tests.helpers.edges import PLATEAU, rise_width, shadow_edge

OPEN_GROUND = ((-14.0, -10.0), (-9.0, 10.0))  # x, y of the open ground upwind of the houses
BAND = 2.0  # [m] windward and lee bands of a house
BARE = 1e-4  # [m] a raster point with less snow is bare
FLUX = {"packages.deposition": "flux"}  # what the seeds run (the scenes may ship `package`)


def house_footprints() -> list[tuple[float, float, float, float]]:
    """(x0, y0, x1, y1) of each house of the shipped scene."""
    out = []
    for shape in houses_scene().objects["houses"]:
        (x0, y0, _), (sx, sy, _) = shape.at, shape.size
        out.append((x0, y0, x0 + sx, y0 + sy))
    return out


@dataclass
class Raster:
    """A depth raster (nx, ny) [m] and its grid."""

    depth: np.ndarray
    origin: tuple[float, float]
    spacing: float

    @classmethod
    def of(cls, image: pv.ImageData) -> Raster:
        nx, ny = int(image.dimensions[0]), int(image.dimensions[1])
        depth = np.asarray(image.point_data["depth"], dtype=float).reshape(ny, nx).T
        return cls(depth, (float(image.origin[0]), float(image.origin[1])), float(image.spacing[0]))

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        nx, ny = self.depth.shape
        return (
            self.origin[0] + self.spacing * np.arange(nx),
            self.origin[1] + self.spacing * np.arange(ny),
        )

    def window(self, x: tuple[float, float], y: tuple[float, float]) -> np.ndarray:
        """The points with x0 <= x < x1 and y0 <= y < y1."""
        ax, ay = self.axes()
        eps = 1e-9 * self.spacing
        ix = (ax >= x[0] - eps) & (ax < x[1] - eps)
        iy = (ay >= y[0] - eps) & (ay < y[1] - eps)
        return self.depth[np.ix_(ix, iy)]

    def cells(self, cell: float = ERROR_CELL) -> np.ndarray:
        """Mean depth over cell × cell blocks from the raster's origin (whole blocks only)."""
        per = int(round(cell / self.spacing))
        nx, ny = (n // per for n in self.depth.shape)
        d = self.depth[: nx * per, : ny * per]
        return d.reshape(nx, per, ny, per).mean(axis=(1, 3))


def ground_window(r: Raster) -> np.ndarray:
    """The raster points of the open ground upwind of the houses."""
    (x0, y0), (x1, y1) = OPEN_GROUND
    return r.window((x0, x1), (y0, y1))


def ground_blocks(r: Raster, d: np.ndarray | None = None) -> np.ndarray:
    """Mean depth of the 1 m blocks of the open ground upwind of the houses, (x, y); ``d`` is
    its window of ``r`` when already cut."""
    d = ground_window(r) if d is None else d
    per = int(round(1.0 / r.spacing))
    nx, ny = (n // per for n in d.shape)
    return d[: nx * per, : ny * per].reshape(nx, per, ny, per).mean(axis=(1, 3))


def open_ground(r: Raster) -> dict[str, Any]:
    """Bare points and the 1 m block CV on the open ground upwind of the houses. The deposit
    has a trend across the strip (less snow towards the houses), which no package count
    removes; ``blockCVDetrended`` is the CV of the blocks less their row and column means."""
    d = ground_window(r)
    blocks = ground_blocks(r, d)
    rest = blocks - blocks.mean(axis=1, keepdims=True) - blocks.mean(axis=0, keepdims=True)
    rest += blocks.mean()
    return {
        "bare": float((d < BARE).mean()),
        "blockCV": float(blocks.std() / blocks.mean()),
        "blockCVDetrended": float(rest.std() / blocks.mean()),
        "rowMeans": [round(float(v), 4) for v in blocks.mean(axis=1)],
        "mean": float(d.mean()),
        "blocks": int(blocks.size),
    }


def block_seed_spread(runs: list[SeedRun]) -> dict[str, float]:
    """The open ground's 1 m blocks over the seeds: the median of each block's standard
    deviation over the seeds / its mean (the noise a single run carries at 1 m), and the
    blocks' CV of the seeds' mean depth (what is left of the trend and the noise)."""
    blocks = np.array([ground_blocks(r.raster) for r in runs])
    mean, std = blocks.mean(axis=0), blocks.std(axis=0, ddof=1)
    return {
        "seedCVMedian": float(np.median(std / mean)),
        "meanBlockCV": float(mean.std() / mean.mean()),
    }


def cells_over_seeds(runs: list[SeedRun]) -> tuple[np.ndarray, np.ndarray]:
    """Each 1 m cell's mean depth over the seeds and its standard deviation [m]."""
    cells = np.array([r.raster.cells() for r in runs])
    return cells.mean(axis=0), cells.std(axis=0, ddof=1)


def cell_noise(runs: list[SeedRun]) -> float:
    """Median over snow-covered 1 m cells of the standard deviation of the cell's depth over
    the seeds / its mean: one run's error against its method's many-seed mean."""
    mean, std = cells_over_seeds(runs)
    covered = mean > 0.1 * mean.mean()
    return float(np.median(std[covered] / mean[covered]))


def house_bands(r: Raster) -> list[dict[str, float]]:
    """Each house's windward band (2 m upwind of its wall) and lee band (2 m downwind):
    volume [m³], mean depth, the peak of the drift's cross-section (the depth averaged along
    the wall, highest over the distance from it) and the highest raster point [m]."""
    out = []
    area = r.spacing**2
    for x0, y0, x1, y1 in house_footprints():
        wind = r.window((x0 - BAND, x0), (y0, y1))
        lee = r.window((x1, x1 + BAND), (y0, y1))
        out.append({
            "volume": float(wind.sum() * area), "peak": float(wind.mean(axis=1).max()),
            "peakPoint": float(wind.max()),
            "mean": float(wind.mean()), "leeMean": float(lee.mean()),
        })  # fmt: skip
    return out


def measure_case(case: Path) -> dict[str, Any]:
    """The figures of a finished `houses` case: its last stage's raster, and its stats."""
    stats = json.loads((case / "snow" / "stats.json").read_text())
    last = stats["stages"][-1]["stage"]
    r = Raster.of(pv.read(case / "snow" / f"stage_{last:04d}" / "depth.vti"))
    seconds = {k: round(sum(s["seconds"][k] for s in stats["stages"]), 1) for k in
               stats["stages"][0]["seconds"]}  # fmt: skip
    return {
        "openGround": open_ground(r),
        "houses": house_bands(r),
        "seconds": seconds,
        "packages": [s["packages"] for s in stats["stages"]],
        "error": [s.get("error") for s in stats["stages"]],
        "remeshed": [s["remeshed"] for s in stats["stages"]],
        "slope": [[s["maxSlopeDeg"], 90.0 - s["thetaAORDeg"]] for s in stats["stages"]],
    }


# -- seeds in the core with a fixed wind ------------------------------------------------------


@dataclass
class SeedRun:
    raster: Raster
    se_cells: np.ndarray | None  # reported standard error of each 1 m cell [m] (flux only)
    seconds: float
    packages: int
    closes: float  # |level set − (emitted − left − discarded − eroded)| / emitted, worst stage


def cell_errors(settles: dict[str, Any], r: Raster, kernel: float) -> np.ndarray:
    """The stage's standard error [m] of each 1 m cell's mean depth, from its batches."""
    nx, ny = r.depth.shape
    layers = batch_depths(settles, r.origin, r.spacing, (nx, ny), kernel)[:-1]
    per = int(round(ERROR_CELL / r.spacing))
    cx, cy = nx // per, ny // per
    cells = layers[:, : cx * per, : cy * per].reshape(-1, cx, per, cy, per).mean(axis=(2, 4))
    return math.sqrt(len(cells)) * cells.std(axis=0, ddof=1)


def run_seeds_core(
    case: Path, seed: int, sampled: SampledWind | None, overrides: dict[str, Any]
) -> SeedRun:
    """Every stage of ``case`` in the core alone, with ``sampled`` as each stage's wind."""
    edit_properties(case, {"seed": seed, **overrides})
    props = load_properties(case)
    scene = build_scene(case, props)
    lo, hi = (np.asarray(b, dtype=float) for b in scene.bounds())
    scene_box = Box(lo, hi)
    domain = run_domain(props, scene_box)
    voxel = props.level_set.voxel_size
    kernel = props.packages.kernel_radius * voxel
    flux = props.packages.deposition == "flux"
    var, packages, closes, seconds = None, 0, 0.0, 0.0
    for stage in range(props.snowfall.stages):
        params = stage_params(props, stage, domain)
        params.stage = piece_stream(stage, 0)
        wind = core_wind(props.wind_for_stage(stage), sampled)
        before = scene.snow_volume()
        start = time.perf_counter()
        st = scene.run_stage(wind, params)
        seconds += time.perf_counter() - start
        packages += st.packages
        brought = st.emitted - st.left - st.discarded - st.eroded
        closes = max(closes, abs(scene.snow_volume() - before - brought) / st.emitted)
        if flux:
            r = Raster.of(depth_raster(scene, lo, hi, voxel))
            se = cell_errors(scene.last_settles(), r, kernel)
            var = se**2 if var is None else var + se**2
    raster = Raster.of(depth_raster(scene, lo, hi, voxel))
    se_cells = None if var is None else np.sqrt(var)
    return SeedRun(raster, se_cells, seconds, packages, closes)


def honesty(runs: list[SeedRun]) -> dict[str, float]:
    """Median over snow-covered 1 m cells of the reported standard error (RMS over the seeds)
    / the standard deviation of the cell's depth over the seeds."""
    mean, std = cells_over_seeds(runs)
    reported = np.sqrt(np.mean([r.se_cells**2 for r in runs], axis=0))
    nx, ny = (min(a, b) for a, b in zip(mean.shape, reported.shape, strict=True))
    mean, std, reported = mean[:nx, :ny], std[:nx, :ny], reported[:nx, :ny]
    covered = (mean > 0.1 * mean.mean()) & (std > 0)
    ratio = reported[covered] / std[covered]
    return {
        "ratio": float(np.median(ratio)),
        "ratioQuartiles": [float(np.quantile(ratio, 0.25)), float(np.quantile(ratio, 0.75))],
        "cells": int(covered.sum()),
        "relativeStd": float(np.median(std[covered] / mean[covered])),
        "relativeReported": float(np.median(reported[covered] / mean[covered])),
    }


def cv(values: list[float]) -> float:
    a = np.asarray(values, dtype=float)
    return float(a.std(ddof=1) / a.mean())


# -- a shadow's edge --------------------------------------------------------------------------


def edge_width(method: str, voxel: float, kernel_radius: float, seeds: int) -> dict[str, Any]:
    """10-90 % rise of the depth across a shadow's edge (tests/helpers/edges.py), each seed's
    and that of the seeds' mean (the per-package deposition writes f_c shapes two voxels
    wide, the flux one spreads over its kernel)."""
    depth, widths, seconds = 0.0, [], 0.0
    for seed in range(1, seeds + 1):
        start = time.perf_counter()
        profile, step, x0, _ = shadow_edge(method, voxel, kernel_radius, seed)
        seconds += time.perf_counter() - start
        depth = depth + profile
        widths.append(rise_width(profile, step, x0, PLATEAU))
    mean = depth / seeds
    x = x0 + step * np.arange(len(mean))
    return {
        "method": method,
        "width": rise_width(mean, step, x0, PLATEAU),
        "widthEachSeed": widths,
        "bound": (kernel_radius + 2) * voxel,
        "voxel": voxel,
        "seconds": seconds / seeds,
        "profile": [[round(float(a), 4), float(b)] for a, b in zip(x, mean, strict=True)],
    }


# -- the scenes -------------------------------------------------------------------------------


def windless(name: str, seeds: int, overrides: dict[str, Any], work: Path) -> dict[str, Any]:
    case = work / name
    write_scene(case, name)
    runs = [run_seeds_core(case, s, None, {**overrides, **FLUX}) for s in range(1, seeds + 1)]
    return {
        "honesty": honesty(runs),
        "seconds": float(np.mean([r.seconds for r in runs])),
        "packages": int(np.mean([r.packages for r in runs])),
        "closes": max(r.closes for r in runs),
    }


def houses(seeds: int, package_seeds: int, overrides: dict[str, Any], work: Path, np_ranks: int):
    case = work / "houses"
    write_scene(case, "houses")
    edit_properties(case, overrides)
    start = time.perf_counter()
    run_case(case, np=np_ranks, show_progress=False)
    shipped = {**measure_case(case), "wall": round(time.perf_counter() - start, 1)}
    print("houses as shipped:", json.dumps(shipped["openGround"]), shipped["seconds"])
    sampled = read_wind_vti(case / "snow" / "stage_0000" / "wind.vti")
    core = work / "houses_core"
    shutil.copytree(case / "constant", core / "constant")
    flux = [run_seeds_core(core, s, sampled, {**overrides, **FLUX}) for s in range(1, seeds + 1)]
    print(f"houses: {seeds} seeds, {np.mean([r.seconds for r in flux]):.1f} s each")
    package = [
        run_seeds_core(core, s, sampled, {**overrides, "packages.deposition": "package"})
        for s in range(1, package_seeds + 1)
    ]
    print(
        f"houses per package: {package_seeds} seeds, {np.mean([r.seconds for r in package]):.1f} s"
    )
    grounds = [open_ground(r.raster) for r in flux]
    bands = [house_bands(r.raster) for r in flux]
    pbands = [house_bands(r.raster) for r in package]
    per_house = []
    for h in range(len(house_footprints())):

        def mean_of(rows, key, h=h):
            return float(np.mean([b[h][key] for b in rows]))

        per_house.append({
            "volumeCV": cv([b[h]["volume"] for b in bands]),
            "peakCV": cv([b[h]["peak"] for b in bands]),
            "peakPointCV": cv([b[h]["peakPoint"] for b in bands]),
            "volume": mean_of(bands, "volume"), "peak": mean_of(bands, "peak"),
            "peakPoint": mean_of(bands, "peakPoint"),
            "windwardMean": mean_of(bands, "mean"), "windwardMeanPackage": mean_of(pbands, "mean"),
            "leeMean": mean_of(bands, "leeMean"), "leeMeanPackage": mean_of(pbands, "leeMean"),
        })  # fmt: skip
    return {
        "shipped": shipped,
        "openGround": {
            "bareMax": max(g["bare"] for g in grounds),
            "blockCVMax": max(g["blockCV"] for g in grounds),
            "blockCVDetrendedMax": max(g["blockCVDetrended"] for g in grounds),
            "overSeeds": block_seed_spread(flux),
            "overSeedsPackage": block_seed_spread(package),
            "seeds": grounds,
            "package": [open_ground(r.raster) for r in package],
        },
        # One run's 1 m-cell error against its own method's mean, and its cost: the
        # per-package run would need (noise / flux noise)² × its time for the flux's error.
        "cellNoise": cell_noise(flux),
        "cellNoisePackage": cell_noise(package),
        "houses": per_house,
        "honesty": honesty(flux),
        "seconds": float(np.mean([r.seconds for r in flux])),
        "secondsPackage": float(np.mean([r.seconds for r in package])),
        "packages": int(np.mean([r.packages for r in flux])),
        "packagesPackage": int(np.mean([r.packages for r in package])),
        "closes": max(r.closes for r in flux),
    }


def parse_setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with a JSON value (a number, true, a list), else the word itself."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise SystemExit(f"--set {text!r}: write it as KEY=VALUE, e.g. snowfall.targetError=0.04")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer seeds, one stage on flat/sphere")
    ap.add_argument("--seeds", type=int, help="seeds a scene (10; --quick 5)")
    ap.add_argument("--package-seeds", type=int, default=4)
    ap.add_argument("--np", type=int, default=2, help="MPI ranks of the one wind solve")
    ap.add_argument("--only", help="comma-separated parts: houses,flat,sphere,edge")
    ap.add_argument("--measure", type=Path, help="print the figures of a finished houses case")
    ap.add_argument("--keep", type=Path, help="run in this folder and keep it (else a temp one)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a snowProperties key for the houses runs (results in converged_KEY=VALUE.json)",
    )
    args = ap.parse_args()
    settings = dict(parse_setting(a) for a in args.set)
    if args.measure:
        print(json.dumps(measure_case(args.measure), indent=1))
        return
    parts = (args.only or "edge,flat,sphere,houses").split(",")
    seeds = args.seeds or (5 if args.quick else 10)
    short = {"snowfall.stages": 1} if args.quick else {}
    out: dict[str, Any] = {"seeds": seeds, "load": os.getloadavg()}
    work = args.keep or Path(tempfile.mkdtemp(prefix="bench_converged_"))
    work.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    try:
        if "edge" in parts:
            out["edge"] = [
                edge_width(m, 0.02, 2.0, 3 if args.quick else 4) for m in ("flux", "package")
            ]
            print("edge:", [(e["method"], round(e["width"], 4), e["bound"]) for e in out["edge"]])
        for name in ("flat", "sphere"):
            if name in parts:
                out[name] = windless(name, seeds, short, work)
                print(name, json.dumps(out[name]))
        if "houses" in parts:
            out["houses"] = houses(
                seeds, 2 if args.quick else args.package_seeds, settings, work, args.np
            )
            print("houses", json.dumps({k: v for k, v in out["houses"].items() if k != "shipped"}))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    out["wall"] = round(time.perf_counter() - start, 1)
    out["loadAfter"] = os.getloadavg()
    name = "_".join(["converged", *args.set])
    if args.only:  # keep the other parts of an earlier run
        path = RESULTS / f"{name}{'_quick' if args.quick else ''}.json"
        earlier = json.loads(path.read_text()) if path.is_file() else {}
        run = {k: out[k] for k in ("seeds", "load", "loadAfter", "wall")}
        parts_out = {k: v for k, v in out.items() if k in parts}
        out = {**earlier, **parts_out, f"run_{'_'.join(parts)}": run}
        for k in ("quick", "machine"):
            out.pop(k, None)
    write_results(name, out, args.quick)


if __name__ == "__main__":
    main()
