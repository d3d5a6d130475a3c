"""The stage loop: mesh the snow surface, solve the wind when it moved, run the core, write.

Usage::

    from coupler.stages import run_case
    stats = run_case(Path("mycase"), np=2, resume=False)

A stage is complete once it is listed in ``snow/stats.json``; its outputs were renamed into
place before that. ``resume=True`` reloads the last complete stage's ``snow.vdb`` and
``wind.vti`` and continues exactly as an uninterrupted run would.
"""

from __future__ import annotations

import hashlib
import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv
from tqdm import tqdm

import snow_core
from coupler.case import SNOW_DIR, SNOW_SURFACE, stage_dir
from coupler.config import PROPERTIES_FILE, SnowProperties, Wind, load_properties
from coupler.errors import RunError
from coupler.friction import eroded_depth, read_friction
from coupler.outputs import (
    STATS_FILE,
    atomic_path,
    column_depth_at,
    depth_image,
    read_stats,
    surface_mesh,
    write_json,
    write_mesh,
    write_series,
)
from coupler.remesh import surface_moved
from coupler.surfaces import TRI_SURFACE_DIR, load_closed_surface
from coupler.wind_case import WindCase
from coupler.wind_sample import SampledWind, read_wind_vti, write_wind_vti

log = logging.getLogger("snowdrift")

HOURS = 3600.0


@dataclass
class Box:
    lo: np.ndarray
    hi: np.ndarray

    def union(self, other: Box) -> Box:
        return Box(np.minimum(self.lo, other.lo), np.maximum(self.hi, other.hi))

    def intersect(self, other: Box) -> Box:
        return Box(np.maximum(self.lo, other.lo), np.minimum(self.hi, other.hi))


@dataclass
class StageTimer:
    seconds: dict[str, float] = field(
        default_factory=lambda: dict.fromkeys(("mesh", "cfd", "sample", "core", "write"), 0.0)
    )

    def phase(self, name: str) -> _Phase:
        return _Phase(self, name)


class _Phase:
    def __init__(self, timer: StageTimer, name: str) -> None:
        self.timer, self.name = timer, name

    def __enter__(self) -> None:
        self.start = time.perf_counter()

    def __exit__(self, *exc: object) -> None:
        self.timer.seconds[self.name] += time.perf_counter() - self.start


def source_box(props: SnowProperties) -> Box:
    s = props.snowfall.source
    corners = np.array([s.origin]) + np.array([[0, 0], [1, 0], [0, 1], [1, 1]]) @ np.array(
        [s.u, s.v]
    )
    return Box(corners.min(axis=0), corners.max(axis=0))


def file_sha1(path: Path) -> str:
    digest = hashlib.sha1()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def inputs_fingerprint(case_dir: Path, props: SnowProperties) -> str:
    """SHA-1 of what a run depends on: snowProperties and every object surface."""
    digest = hashlib.sha1((Path(case_dir) / PROPERTIES_FILE).read_bytes())
    for obj in props.objects.values():
        digest.update(file_sha1(Path(case_dir) / TRI_SURFACE_DIR / obj.surface).encode())
    return digest.hexdigest()


def check_source(props: SnowProperties, scene: Box, source: Box) -> None:
    """Reject a spawn rectangle from which no package can reach the scene."""
    where = f"{PROPERTIES_FILE}: snowfall.source"
    if source.lo[2] < scene.lo[2]:
        raise RunError(
            f"{where} lies below the bottom of the scene (z = {scene.lo[2]:g}): raise it"
        )
    overlap = np.all(source.lo[:2] <= scene.hi[:2]) and np.all(source.hi[:2] >= scene.lo[:2])
    windy = any(props.wind_for_stage(k).speed > 0 for k in range(props.snowfall.stages))
    if not overlap and not windy:
        raise RunError(
            f"{where} (x {source.lo[0]:g}…{source.hi[0]:g}, y {source.lo[1]:g}…{source.hi[1]:g}) "
            f"lies outside the scene (x {scene.lo[0]:g}…{scene.hi[0]:g}, "
            f"y {scene.lo[1]:g}…{scene.hi[1]:g}) and there is no wind: no package could land. "
            "Move the rectangle over the objects"
        )


def build_scene(case_dir: Path, props: SnowProperties) -> snow_core.Scene:
    """Solid and snow level sets for every object (snow starts equal to the solid)."""
    scene = snow_core.Scene(
        voxel_size=props.level_set.voxel_size, half_width=props.level_set.half_width
    )
    for name, obj in props.objects.items():
        points, triangles = load_closed_surface(Path(case_dir) / TRI_SURFACE_DIR / obj.surface)
        scene.add_object(name, points, triangles, obj.smoothness)
    return scene


def objects_box(
    case_dir: Path, props: SnowProperties, ground_level: float = 0.0
) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """Bounds of the objects rising above the ground (what ``wind.nearCellSize`` wraps);
    None when nothing does (bare ground)."""
    lows, highs = [], []
    for obj in props.objects.values():
        points, _ = load_closed_surface(Path(case_dir) / TRI_SURFACE_DIR / obj.surface)
        points = np.asarray(points, dtype=float)
        if points[:, 2].max() > ground_level + 1e-3:  # the ground's top is z = ground_level
            lows.append(points.min(axis=0))
            highs.append(points.max(axis=0))
    if not lows:
        return None
    return tuple(np.min(lows, axis=0).tolist()), tuple(np.max(highs, axis=0).tolist())


def stage_params(props: SnowProperties, stage: int, domain: Box) -> snow_core.StageParams:
    params = snow_core.StageParams()
    params.temperature = props.temperature
    params.gravity = props.gravity
    params.air_density = props.air_density
    params.seed = props.seed
    params.stage = stage
    params.volume = props.snowfall.volume / props.snowfall.stages
    source = props.snowfall.source
    params.source_origin, params.source_u, params.source_v = source.origin, source.u, source.v
    p = props.packages
    params.package_radius = p.radius
    params.min_slide_radius = p.min_slide_radius
    params.slide_split = p.slide_split
    params.update_every = p.update_every
    params.slide_acceleration = p.slide_acceleration
    params.turbulent_dispersion = props.wind.turbulent_dispersion
    params.domain_min, params.domain_max = tuple(domain.lo), tuple(domain.hi)
    return params


def core_wind(wind: Wind, sampled: SampledWind | None) -> snow_core.Wind:
    common = dict(
        speed=wind.speed if wind.solver != "none" else 0.0,
        direction=wind.direction,
        roughness=wind.roughness,
        reference_height=wind.reference_height,
    )
    if sampled is None:
        return snow_core.Wind(**common)
    return snow_core.Wind(
        **common,
        velocity=sampled.velocity,
        origin=sampled.origin,
        spacing=float(sampled.spacing[0]),
        fluid_mask=sampled.fluid_mask,
        k=sampled.k,
    )


class StageLoop:
    """One run of a case: owns the scene, the wind case and the stats."""

    def __init__(
        self, case_dir: Path, np_ranks: int = 1, trace: bool = False, show_progress: bool = True
    ) -> None:
        self.case_dir = Path(case_dir)
        self.props = load_properties(self.case_dir)
        self.np_ranks = np_ranks
        self.trace = trace
        self.show_progress = show_progress
        self.snow_dir = self.case_dir / SNOW_DIR
        self.scene = build_scene(self.case_dir, self.props)
        self.wind_case = None
        self.last_wind: SampledWind | None = None
        self.last_wind_stage = 0  # the stage whose CFD solve produced last_wind
        self.last_cells = 0  # cells of the CFD mesh last_wind came from
        self.last_solve_points: np.ndarray | None = None
        self.last_solve_wind: Wind | None = None
        self.stats: dict[str, Any] = {
            "case": self.case_dir.name,
            "inputs": inputs_fingerprint(self.case_dir, self.props),
            "stages": [],
        }
        lo, hi = (np.asarray(b, dtype=float) for b in self.scene.bounds())
        self.scene_box = Box(lo, hi)
        source = source_box(self.props)
        check_source(self.props, self.scene_box, source)
        # Upstream of the scene packages may still drift in; below its bottom nothing is left
        # to land on.
        reach = self.scene_box.union(source)
        self.domain = Box(reach.lo.copy(), reach.hi + np.array([0.0, 0.0, 5.0]))
        enabled = [w for w in self._stage_winds() if w.enabled]
        if enabled:
            # A windSchedule may change the wind between stages: the box and inlet are made
            # for the first windy stage here and re-made for each new wind (_wind_for).
            self.wind_case = WindCase(self.case_dir, enabled[0], np=np_ranks)
            # Convention of every scene: the ground's top face is z = 0.
            near = objects_box(self.case_dir, self.props) if enabled[0].near_level else None
            self.wind_case.prepare(tuple(lo), tuple(hi), ground_level=0.0, objects_box=near)

    def _stage_winds(self) -> list[Wind]:
        return [self.props.wind_for_stage(k) for k in range(self.props.snowfall.stages)]

    # --- resume -------------------------------------------------------------------------

    def start_stage(self, resume: bool) -> int:
        stats = read_stats(self.snow_dir)
        done = len(stats["stages"]) if stats else 0
        if done and not resume:
            raise RunError(
                f"{self.snow_dir / STATS_FILE} already lists {done} complete stage(s). "
                f"Continue with `snowdrift run {self.case_dir} --resume`, or start over after "
                f"`snowdrift clean {self.case_dir}`"
            )
        self._discard_incomplete(done)
        if done:
            self._check_resumable(stats)
            self.stats = stats
            last = done - 1
            self.scene.load(str(stage_dir(self.case_dir, last) / "snow.vdb"))
            solved_at = stats["stages"][last]["windStage"]
            wind_file = stage_dir(self.case_dir, last) / "wind.vti"
            if wind_file.is_file():
                self.last_wind = read_wind_vti(wind_file)
                self.last_wind_stage = solved_at
                self.last_cells = stats["stages"][last]["cells"]
                self.last_solve_wind = self.props.wind_for_stage(solved_at)
                self.last_solve_points = self._surface_before(solved_at)
            log.info("resuming after stage %d of %d", last, self.props.snowfall.stages)
        return done

    def _check_resumable(self, stats: dict[str, Any]) -> None:
        """The saved stages must come from these inputs, and their snow from this run."""
        if stats.get("inputs") != self.stats["inputs"]:
            raise RunError(
                f"{self.snow_dir / STATS_FILE}: the case inputs (snowProperties or a surface) "
                "changed since those stages were run, so they cannot be continued. "
                f"Start over with `snowdrift clean {self.case_dir}`"
            )
        last = stats["stages"][-1]
        vdb = stage_dir(self.case_dir, last["stage"]) / "snow.vdb"
        if not vdb.is_file() or file_sha1(vdb) != last.get("snowSha1"):
            raise RunError(
                f"{vdb}: missing or not the file this run wrote (checksum differs), e.g. a "
                f".vdb copied from another case. Restore it, or start over with "
                f"`snowdrift clean {self.case_dir}`"
            )

    def _surface_before(self, stage: int) -> np.ndarray:
        """Surface points the CFD saw at ``stage``: the snow after stage - 1 (or the solids)."""
        scene = build_scene(self.case_dir, self.props)
        if stage > 0:
            scene.load(str(stage_dir(self.case_dir, stage - 1) / "snow.vdb"))
        points, _ = scene.mesh_surface(self._cfd_voxel())
        return points

    def _discard_incomplete(self, done: int) -> None:
        """Remove what a killed run left beyond its last complete stage."""
        if self.snow_dir.is_dir():
            for entry in self.snow_dir.iterdir():
                if entry.name.startswith("."):
                    shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
                elif entry.name.startswith("stage_") and int(entry.name[6:]) >= done:
                    shutil.rmtree(entry)
        # OpenFOAM times are stage + 1; a killed solve leaves only its work folder.
        for entry in self.case_dir.iterdir():
            name = entry.name
            stale_time = name.isdigit() and int(name) > done
            stale_tmp = name.startswith(".") and name.endswith(".tmp")
            if entry.is_dir() and (stale_time or stale_tmp):
                shutil.rmtree(entry)
        work = self.case_dir / "wind"
        if work.is_dir():
            for entry in work.glob("stage_*"):
                if int(entry.name[6:]) >= done:
                    shutil.rmtree(entry)

    # --- one stage ----------------------------------------------------------------------

    def _cfd_voxel(self) -> float:
        # snappyHexMesh needs the surface at CFD scale, not at level-set scale (and at the
        # near box's scale where that is finer).
        wind = self.props.wind
        cell = wind.surface_cell_size
        if wind.near_cell_size > 0.0:
            cell = min(cell, wind.near_cell_size)
        return max(self.props.level_set.voxel_size, cell / 2)

    def _sample_grid(self) -> tuple[tuple[float, float, float], float, tuple[int, int, int]]:
        """The region packages can reach, clipped to the CFD box, at ``wind.sampleSpacing``."""
        spacing = self.props.wind.sample_spacing
        region = self.domain
        if self.wind_case is not None:
            region = region.intersect(
                Box(np.asarray(self.wind_case.domain_min), np.asarray(self.wind_case.domain_max))
            )
        shape = tuple(int(n) for n in np.ceil((region.hi - region.lo) / spacing).astype(int) + 1)
        return tuple(float(x) for x in region.lo), spacing, shape

    def _wind_for(
        self, stage: int, timer: StageTimer, points: np.ndarray
    ) -> tuple[SampledWind | None, dict]:
        wind = self.props.wind_for_stage(stage)
        info: dict[str, Any] = {"remeshed": False, "reason": "no wind", "surfaceMoved": 0.0}
        if not wind.enabled:
            return None, info
        warm_start = True
        if self.last_wind is None or self.last_solve_points is None:
            reason = "first solve"
        elif wind != self.last_solve_wind:
            # Never reuse (nor warm-start from) a wind solved for another direction or speed.
            reason = f"wind changed: {describe_wind(self.last_solve_wind)} → {describe_wind(wind)}"
            warm_start = False
        else:
            moved = surface_moved(self.last_solve_points, points)
            info["surfaceMoved"] = moved
            limit = wind.remesh_tolerance * wind.surface_cell_size
            reason = f"surface moved {moved:.3g} m > {limit:.3g} m" if moved > limit else ""
            if not reason:
                info["reason"] = f"surface moved {moved:.3g} m ≤ {limit:.3g} m: wind reused"
                self.wind_case.reuse(stage)  # ParaView still sees one time per stage
                return self.last_wind, info
        with timer.phase("cfd"):
            changed = self.wind_case.retarget(wind)
            if changed:
                reason += f" (new {changed})"
            solve = self.wind_case.solve(self.case_dir / SNOW_SURFACE, stage, warm_start)
        timer.seconds["mesh"] += solve.seconds_mesh
        timer.seconds["cfd"] -= solve.seconds_mesh
        with timer.phase("sample"):
            origin, spacing, shape = self._sample_grid()
            self.last_wind = self.wind_case.sample(stage, origin, spacing, shape)
        self.last_wind_stage = stage
        self.last_solve_points = points
        self.last_solve_wind = wind
        self.last_cells = solve.cells
        info.update(remeshed=True, reason=reason, cells=solve.cells, iterations=solve.iterations)
        return self.last_wind, info

    def run_stage(self, stage: int, bar: tqdm | None) -> dict[str, Any]:
        timer = StageTimer()

        def phase(name: str) -> None:
            if bar is not None:
                bar.set_postfix_str(f"stage {stage}: {name}")

        before = self.scene.snow_volume()
        points = None
        if self.wind_case is not None:  # only the CFD needs the union surface
            phase("mesh snow surface")
            with timer.phase("mesh"):
                points, triangles = self.scene.mesh_surface(self._cfd_voxel())
                path = self.case_dir / SNOW_SURFACE
                path.parent.mkdir(parents=True, exist_ok=True)
                write_mesh(surface_mesh(points, triangles), path)
            phase(f"wind ({self.props.wind.solver})")
        sampled, wind_info = self._wind_for(stage, timer, points)
        wind = self.props.wind_for_stage(stage)
        params = stage_params(self.props, stage, self.domain)
        erosion_info = None
        if self.props.snowfall.erosion.enabled and sampled is not None:
            phase("erosion")
            with timer.phase("core"):
                # A reused wind's faces lie up to surfaceMoved from the snow surface now.
                moved = 0.0 if wind_info["remeshed"] else wind_info.get("surfaceMoved", 0.0)
                erosion_info = self._erode(stage, params, moved)

        phase("snow packages")
        with (
            tqdm(
                desc=f"stage {stage} packages",
                unit="pkg",
                leave=False,
                position=1,
                disable=bar is None or bar.disable,
            ) as packages,
            timer.phase("core"),
        ):

            def progress(p: dict[str, Any]) -> None:
                packages.total = p.get("packages_total", packages.total)
                packages.n = p.get("packages", packages.n)  # emitted so far
                packages.set_postfix(
                    {k: p[k] for k in ("collisions", "slide_packages", "updates") if k in p},
                    refresh=True,
                )

            core = self.scene.run_stage(
                core_wind(wind, sampled),
                params,
                progress=progress,
                trace=self.trace,
            )
        phase("write outputs")
        with timer.phase("write"):
            self._write_stage(stage, sampled)
        entry = self._stage_entry(stage, core, wind_info, timer, before)
        if erosion_info is not None:
            erosion_info["hops"] = int(core.hops)  # landings that did not settle: saltated on
            entry["erosion"] = erosion_info
        self.stats["stages"].append(entry)
        write_json(self.snow_dir / STATS_FILE, self.stats)
        write_series(self.snow_dir, [s["stage"] for s in self.stats["stages"]])
        return entry

    def _erode(
        self, stage: int, params: snow_core.StageParams, moved: float = 0.0
    ) -> dict[str, Any]:
        """Erode the snow where u* > u*t (Naaim law, coupler/friction.py); the eroded volume
        becomes this stage's entrained packages (``params.entrain_*``). The same faces set how
        much of what lands settles (``params.scour_*``, ``snowfall.erosion.deposition``)."""
        props = self.props
        faces = read_friction(self.case_dir, self.wind_case.time_name(stage))
        seconds = props.snowfall.duration * HOURS / props.snowfall.stages
        depth = eroded_depth(faces.u_star, props.snowfall.erosion, props.air_density, seconds)
        info: dict[str, Any] = {
            "faces": int(len(depth)),
            "erodingFaces": int(np.count_nonzero(depth > 0)),
            "maxUStar": float(faces.u_star.max()),
            "maxDepth": float(depth.max()),
            "volume": 0.0,
            "packages": 0,
        }
        params.scour_points = [tuple(p) for p in faces.centres.tolist()]
        params.scour_sizes = (np.sqrt(faces.areas) + moved).tolist()
        params.scour_u_star = faces.u_star.tolist()
        params.scour_threshold = props.snowfall.erosion.u_star_threshold
        params.scour_law = props.snowfall.erosion.deposition
        if not np.any(depth > 0):
            return info  # nothing above the threshold: nothing to erode
        voxel, radius = props.level_set.voxel_size, props.packages.radius
        result = self.scene.erode(
            np.ascontiguousarray(faces.centres),
            np.ascontiguousarray(depth),
            radius=float(np.sqrt(np.median(faces.areas))),
            release_height=max((props.level_set.half_width + 1) * voxel, 2 * radius),
            package_volume=4.0 / 3.0 * np.pi * radius**3,
        )
        params.entrain_positions = [tuple(p) for p in np.asarray(result["positions"]).tolist()]
        params.entrain_volumes = np.asarray(result["volumes"]).tolist()
        info.update(volume=float(result["volume"]), packages=len(params.entrain_volumes))
        return info

    def _stage_entry(
        self,
        stage: int,
        core: snow_core.StageStats,
        wind_info: dict,
        timer: StageTimer,
        before: float,
    ) -> dict:
        wind = self.props.wind_for_stage(stage)
        volume = {
            "emitted": core.emitted,
            "eroded": core.eroded,
            "deposited": core.deposited,
            "levelSet": self.scene.snow_volume() - before,
            "inFlight": core.inFlight,
            "sliding": core.sliding,
            "left": core.left,
            "discarded": core.discarded,
            "packed": core.packed,
            "avalanched": core.avalanched,
        }
        return {
            "stage": stage,
            "volume": volume,
            "maxSlopeDeg": core.maxSlopeDeg,
            "thetaAORDeg": core.thetaAORDeg,
            "packages": core.packages,
            "collisions": core.collisions,
            "updates": core.updates,
            "remeshed": wind_info["remeshed"],
            "windReason": wind_info["reason"],
            "windSpeed": wind.speed if wind.enabled else 0.0,
            "windDirection": list(wind.direction),
            "windStage": self.last_wind_stage if self.last_wind is not None else stage,
            "snowSha1": file_sha1(stage_dir(self.case_dir, stage) / "snow.vdb"),
            "cells": self.last_cells if wind_info["reason"] != "no wind" else 0,
            "voxels": core.voxels,
            "seconds": {k: round(v, 3) for k, v in timer.seconds.items()},
        }

    def _write_stage(self, stage: int, sampled: SampledWind | None) -> None:
        final = stage_dir(self.case_dir, stage)
        final.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(final) as tmp:
            tmp.mkdir()
            self.scene.save(str(tmp / "snow.vdb"))
            raster = self._depth_raster()
            write_mesh(raster, tmp / "depth.vti")
            points, triangles = self.scene.mesh_snow()
            surface = surface_mesh(points, triangles)
            if surface.n_points:
                surface.point_data["depth"] = column_depth_at(np.asarray(points), raster).astype(
                    np.float32
                )
            write_mesh(surface, tmp / "surface.vtp")
            write_mesh(surface, tmp / "surface.ply")
            if sampled is not None:
                write_wind_vti(sampled, tmp / "wind.vti")
            if self.trace:
                write_mesh(self._trace_mesh(), tmp / "packages.vtp")

    def _depth_raster(self) -> pv.ImageData:
        voxel = self.props.level_set.voxel_size
        lo, hi = self.scene_box.lo, self.scene_box.hi
        spacing = max(voxel, float(max(hi[:2] - lo[:2])) / 1000.0)
        nx, ny = (int(n) for n in np.floor((hi[:2] - lo[:2]) / spacing) + 1)
        depth = self.scene.depth_raster((float(lo[0]), float(lo[1])), spacing, nx, ny)
        return depth_image(np.asarray(depth), (float(lo[0]), float(lo[1])), spacing, float(hi[2]))

    def _trace_mesh(self) -> pv.PolyData:
        trace = self.scene.last_trace()
        deposits = np.asarray(trace.get("deposits", np.zeros((0, 3))), dtype=np.float32).reshape(
            -1, 3
        )
        cloud = pv.PolyData(deposits)
        cloud.point_data["kind"] = np.zeros(len(deposits), dtype=np.uint8)
        return cloud

    def run(
        self, resume: bool = False, on_stage: Callable[[dict], None] | None = None
    ) -> dict[str, Any]:
        first = self.start_stage(resume)
        stages = self.props.snowfall.stages
        with tqdm(
            total=stages, initial=first, desc="stages", unit="stage", disable=not self.show_progress
        ) as bar:
            for stage in range(first, stages):
                entry = self.run_stage(stage, bar)
                bar.update(1)
                log.info(summary_line(entry))
                if on_stage is not None:
                    on_stage(entry)
        return self.stats


def describe_wind(wind: Wind | None) -> str:
    """``3 m/s (1 0 0)``: a stage's wind as windReason names it."""
    if wind is None:
        return "none"
    return f"{wind.speed:g} m/s ({' '.join(f'{c:g}' for c in wind.direction)})"


def summary_line(entry: dict[str, Any]) -> str:
    v = entry["volume"]
    s = entry["seconds"]
    wind = "remeshed" if entry["remeshed"] else entry["windReason"]
    erosion = entry.get("erosion")
    scour = f"eroded {v['eroded']:.3g} m³, {erosion['hops']} hops; " if erosion is not None else ""
    return (
        f"stage {entry['stage']}: emitted {v['emitted']:.4g} m³, deposited {v['deposited']:.4g}, "
        f"left {v['left']:.4g}, discarded {v['discarded']:.3g} (packed {v['packed']:.3g}); "
        f"max slope {entry['maxSlopeDeg']:.1f}° "
        f"(bound {90 - entry['thetaAORDeg']:.1f}°); {entry['packages']} packages, "
        f"{entry['updates']} updates; {scour}wind: {wind}; "
        + " ".join(f"{k} {t:.1f}s" for k, t in s.items())
    )


def run_case(
    case_dir: Path,
    np: int = 1,
    resume: bool = False,
    trace: bool = False,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Run every remaining stage of a case; returns the stats written to ``snow/stats.json``."""
    return StageLoop(case_dir, np, trace, show_progress).run(resume)
