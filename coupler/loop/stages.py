"""The stage loop: mesh the snow surface, solve the wind when it moved, run the core, write.

Usage::

    from coupler.loop.stages import run_case
    stats = run_case(Path("mycase"), np=2, resume=False)

A stage is complete once it is listed in ``snow/stats.json``; its outputs were renamed into
place before that. ``resume=True`` reloads the last complete stage's ``snow.vdb`` and
``wind.vti`` and continues exactly as an uninterrupted run would (:mod:`coupler.loop.resume`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv
from tqdm import tqdm

import snow_core
from coupler.case import layout
from coupler.case.checks import check_objects_reach
from coupler.case.lock import case_lock
from coupler.config import SnowProperties, Wind, load_properties
from coupler.loop.core import (
    ERROR_CELL,
    Box,
    build_scene,
    check_source,
    core_wind,
    run_core,
    run_domain,
    source_box,
    stage_params,
    stage_target,
)
from coupler.loop.erosion import erode
from coupler.loop.pieces import PiecePlanner, piece_stream, surface_change
from coupler.loop.record import (
    ErosionRecord,
    ErrorRecord,
    PieceRecord,
    RunStats,
    StageRecord,
    Volumes,
)
from coupler.loop.resume import completed_stages, discard_incomplete, file_sha1, inputs_fingerprint
from coupler.loop.reuse import Decision
from coupler.loop.wind import StageWind
from coupler.output import loads as snow_loads
from coupler.output.depth_error import depth_error
from coupler.output.files import STATS_FILE, write_json, write_series
from coupler.output.stage import depth_raster, write_stage
from coupler.wind.friction import read_friction
from coupler.wind.sample import SampledWind

log = logging.getLogger("snowdrift")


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


class StageLoop:
    """One run of a case: owns the scene, the stage wind (:class:`StageWind`) and the stats."""

    def __init__(
        self, case_dir: Path, np_ranks: int = 1, trace: bool = False, show_progress: bool = True
    ) -> None:
        self.case_dir = Path(case_dir)
        self.props = load_properties(self.case_dir)
        self.np_ranks = np_ranks
        self.trace = trace
        self.show_progress = show_progress
        self.snow_dir = self.case_dir / layout.SNOW_DIR
        self.scene = build_scene(self.case_dir, self.props)
        self.loads = snow_loads.load_model(self.case_dir, self.props)
        self.stats = RunStats(self.case_dir.name, inputs_fingerprint(self.case_dir, self.props))
        lo, hi = (np.asarray(b, dtype=float) for b in self.scene.bounds())
        self.scene_box = Box(lo, hi)
        check_source(self.props, self.scene_box, source_box(self.props))
        check_objects_reach(self.case_dir, self.props)
        self.domain = run_domain(self.props, self.scene_box)
        self.wind = StageWind(self.case_dir, self.props, self.scene_box, self.domain, np_ranks)
        self.error: np.ndarray | None = None  # the depth's standard error so far [m]
        self.planner = PiecePlanner.from_props(self.props)

    def start_stage(self, resume: bool) -> int:
        """The first stage to run; on resume, reloads the last complete stage's snow and wind."""
        stats = completed_stages(self.case_dir, self.stats.inputs, resume)
        done = len(stats.stages) if stats else 0
        discard_incomplete(self.case_dir, done)
        if stats is None:
            return 0
        self.stats = stats
        last = stats.stages[-1]
        folder = layout.stage_dir(self.case_dir, last.stage)
        self.scene.load(str(folder / "snow.vdb"))
        self.error = previous_error(folder)
        self.wind.restore(last)
        if last.pieces:  # the planner goes on from the last piece's measured change
            self.planner.measured(last.pieces[-1].surfaceChange, last.pieces[-1].fraction)
        log.info("resuming after stage %d of %d", last.stage, self.props.snowfall.stages)
        return done

    def run_stage(self, stage: int, bar: tqdm | None) -> StageRecord:
        """Run the stage in one piece, or in several (``snowfall.maxStageChange``,
        :mod:`coupler.loop.pieces`), then write its folder and its ``stats.json`` entry."""
        timer = StageTimer()
        before = self.scene.snow_volume()
        left, pieces, runs = 1.0, [], []
        while left > 1e-12:
            fraction = self.planner.next_fraction(left)
            if self.planner.pieces_left(left) == 1:
                fraction = left  # the last piece takes the rounding too
            run = self.run_piece(stage, len(runs), fraction, timer, bar)
            runs.append(run)
            left -= fraction
            if self.planner.enabled:
                pieces.append(run.piece_record(fraction))
        if bar is not None:
            bar.set_postfix_str(f"stage {stage}: write outputs")
        last = runs[-1]
        with timer.phase("write"):
            folder = layout.stage_dir(self.case_dir, stage)
            raster = self.depth_raster()
            write_stage(folder, self.scene, raster, last.sampled, self.trace, loads=self.loads)
        first = runs[0].decision
        decision = Decision(
            any(r.decision.solve for r in runs), first.warm_start, first.reason, first.moved
        )
        record = StageRecord(
            stage=stage,
            volume=volumes([r.core for r in runs], self.scene.snow_volume() - before),
            **core_counts([r.core for r in runs]),
            **wind_fields(self.props.wind_for_stage(stage), decision),
            windStage=self.wind.wind_stage(stage),
            snowSha1=file_sha1(folder / "snow.vdb"),
            cells=self.wind.cells(last.decision),
            seconds={k: round(v, 3) for k, v in timer.seconds.items()},
            erosion=merge_erosion([r.erosion for r in runs]),
            error=error_record([r.core for r in runs], self.props),
            pieces=pieces,
        )
        self.stats.stages.append(record)
        write_json(self.snow_dir / STATS_FILE, self.stats.to_json())
        write_series(self.snow_dir, [s.stage for s in self.stats.stages])
        return record

    def run_piece(
        self, stage: int, piece: int, fraction: float, timer: StageTimer, bar: tqdm | None
    ) -> PieceRun:
        """One piece of a stage (all of it unless split): its wind, erosion and snowfall."""

        def phase(name: str) -> None:
            if bar is not None:
                part = f" piece {piece}" if self.planner.enabled else ""
                bar.set_postfix_str(f"stage {stage}{part}: {name}")

        depth_before = self.depth() if self.planner.enabled else None
        points = None
        if self.wind.case is not None:  # only the CFD needs the union surface
            phase("mesh snow surface")
            with timer.phase("mesh"):
                points = self.wind.write_cfd_surface(self.scene)
            phase(f"wind ({self.props.wind.solver})")
        sampled, decision = self.wind.for_stage(stage, timer, points, piece)
        params = stage_params(self.props, stage, self.domain)
        params.stage = piece_stream(stage, piece)
        params.volume *= fraction
        erosion = None
        if self.props.snowfall.erosion.enabled and sampled is not None:
            phase("erosion")
            with timer.phase("core"):
                assert self.wind.case is not None
                faces = read_friction(self.case_dir, self.wind.case.time_name(stage))
                offset = decision.faces_offset
                erosion = erode(self.scene, self.props, faces, params, offset, fraction)
        phase("snow packages")
        with timer.phase("core"):
            wind = core_wind(self.props.wind_for_stage(stage), sampled)
            core = run_core(self.scene, wind, params, stage, self.trace, bar)
        if erosion is not None:
            erosion.hops = int(core.hops)  # landings that did not settle: saltated on
        if self.props.packages.deposition == "flux":
            self.add_error()
        change = 0.0
        if depth_before is not None:
            depth, spacing = self.depth()
            tile = round(self.props.wind.surface_cell_size / spacing)
            change = surface_change(depth_before[0], depth, tile)
            self.planner.measured(change, fraction)
        return PieceRun(sampled, decision, core, erosion, change)

    def depth(self) -> tuple[np.ndarray, float]:
        """The snow's column depth (ny, nx) over the scene, as ``depth.vti``, and its
        spacing [m]: what the piece planner measures."""
        box = self.scene_box
        raster = depth_raster(self.scene, box.lo, box.hi, self.props.level_set.voxel_size)
        nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
        return np.asarray(raster.point_data["depth"]).reshape(ny, nx), float(raster.spacing[0])

    def add_error(self) -> None:
        """Add the last core run's standard error of the depth (flux deposition) in
        quadrature to the error so far: pieces and stages are independent samples."""
        box, props = self.scene_box, self.props
        raster = depth_raster(self.scene, box.lo, box.hi, props.level_set.voxel_size)
        kernel = props.packages.kernel_radius * props.level_set.voxel_size
        self.error = depth_error(self.scene.last_settles(), raster, kernel, self.error)

    def depth_raster(self) -> pv.ImageData:
        """The stage's depth raster; with the flux deposition also ``depthError``, the
        standard error of the depth after this stage (its pieces' and the earlier stages'
        added in quadrature)."""
        box, props = self.scene_box, self.props
        raster = depth_raster(self.scene, box.lo, box.hi, props.level_set.voxel_size)
        if self.error is not None:
            # Kept as written (float32), so a resumed run continues from the same values.
            error = self.error.astype(np.float32)
            raster.point_data["depthError"] = error
            self.error = error.astype(float)
        return raster

    def run(
        self, resume: bool = False, on_stage: Callable[[StageRecord], None] | None = None
    ) -> dict[str, Any]:
        first = self.start_stage(resume)
        stages = self.props.snowfall.stages
        with tqdm(
            total=stages, initial=first, desc="stages", unit="stage", disable=not self.show_progress
        ) as bar:
            for stage in range(first, stages):
                record = self.run_stage(stage, bar)
                bar.update(1)
                log.info(summary_line(record))
                if on_stage is not None:
                    on_stage(record)
        return self.stats.to_json()


@dataclass
class PieceRun:
    """What one piece of a stage ran (:meth:`StageLoop.run_piece`)."""

    sampled: SampledWind | None
    decision: Decision
    core: snow_core.StageStats
    erosion: ErosionRecord | None
    change: float  # [m] largest column depth change over the piece (0 when not measured)

    def piece_record(self, fraction: float) -> PieceRecord:
        return PieceRecord(
            fraction=fraction,
            surfaceChange=self.change,
            emitted=self.core.emitted,
            remeshed=self.decision.solve,
            windReason=self.decision.reason,
        )


def volumes(cores: list[snow_core.StageStats], level_set: float) -> Volumes:
    """The stage's volumes from its pieces' core stats (same names), summed; ``level_set``
    the level sets' change over the whole stage."""
    names = [f.name for f in fields(Volumes) if f.name != "levelSet"]
    named = {name: sum(getattr(core, name) for core in cores) for name in names}
    return Volumes(levelSet=level_set, **named)


SUMMED_COUNTS = ("packages", "collisions", "updates")


def core_counts(cores: list[snow_core.StageStats]) -> dict[str, Any]:
    """The record's fields that are the core's counters (same names; summed over the pieces)
    and slope bounds (the steepest; the angle of repose and the voxels are the last piece's)."""
    counts = {name: sum(getattr(core, name) for core in cores) for name in SUMMED_COUNTS}
    last = cores[-1]
    return {
        "maxSlopeDeg": max(core.maxSlopeDeg for core in cores),
        "thetaAORDeg": last.thetaAORDeg,
        **counts,
        "voxels": last.voxels,
    }


def merge_erosion(records: list[ErosionRecord | None]) -> ErosionRecord | None:
    """The stage's erosion from its pieces': volumes and counts summed, maxima kept."""
    done = [r for r in records if r is not None]
    if len(done) <= 1:
        return done[0] if done else None
    return ErosionRecord(
        faces=done[-1].faces,
        erodingFaces=max(r.erodingFaces for r in done),
        maxUStar=max(r.maxUStar for r in done),
        maxDepth=max(r.maxDepth for r in done),
        volume=sum(r.volume for r in done),
        packages=sum(r.packages for r in done),
        hops=sum(r.hops for r in done),
    )


def error_record(cores: list[snow_core.StageStats], props: SnowProperties) -> ErrorRecord | None:
    """The stage's Monte-Carlo error (flux deposition only). Of a stage run in pieces, the
    relative error is the largest piece's (each piece carries its share of the snow)."""
    if props.packages.deposition != "flux":
        return None
    worst = max(cores, key=lambda c: c.relativeError)
    return ErrorRecord(
        relative=worst.relativeError,
        cells=worst.errorCells,
        cell=ERROR_CELL,
        batches=props.packages.batches,
        target=props.snowfall.target_error,
        stageTarget=stage_target(props.snowfall),
        packagesNeeded=max(c.packagesNeeded for c in cores),
        subSteps=sum(c.subSteps for c in cores),
    )


def previous_error(folder: Path) -> np.ndarray | None:
    """The depth's standard error a complete stage wrote (None without one)."""
    path = folder / "depth.vti"
    if not path.exists():
        return None
    raster = pv.read(path)
    if "depthError" not in raster.point_data:
        return None
    return np.asarray(raster.point_data["depthError"], dtype=float)


def wind_fields(wind: Wind, decision: Decision) -> dict[str, Any]:
    """The record's fields that say which wind the stage had and why."""
    return {
        "remeshed": decision.solve,
        "windReason": decision.reason,
        "windSpeed": wind.speed if wind.enabled else 0.0,
        "windDirection": list(wind.direction),
    }


def summary_line(record: StageRecord) -> str:
    v = record.volume
    wind = "remeshed" if record.remeshed else record.windReason
    erosion = record.erosion
    scour = f"eroded {v.eroded:.3g} m³, {erosion.hops} hops; " if erosion is not None else ""
    error = record.error
    if error is not None:
        scour += (
            f"depth error {error.relative:.1%} over {error.cells} cells of {error.cell:g} m "
            f"({error.batches} batches, {error.subSteps} sub-steps); "
        )
        if error.packagesNeeded:
            scour += (
                f"the stage's target {error.stageTarget:.1%} needed {error.packagesNeeded} "
                "packages, capped at packages.maxCount; "
            )
    return (
        f"stage {record.stage}: emitted {v.emitted:.4g} m³, deposited {v.deposited:.4g}, "
        f"left {v.left:.4g}, discarded {v.discarded:.3g} (packed {v.packed:.3g}); "
        f"max slope {record.maxSlopeDeg:.1f}° "
        f"(bound {90 - record.thetaAORDeg:.1f}°); {record.packages} packages, "
        f"{record.updates} updates; {scour}wind: {wind}; "
        + " ".join(f"{k} {t:.1f}s" for k, t in record.seconds.items())
    )


def run_case(
    case_dir: Path,
    np: int = 1,
    resume: bool = False,
    trace: bool = False,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Run every remaining stage of a case; returns the stats written to ``snow/stats.json``.

    Holds the case's lock (coupler.case.lock) throughout: a second run refuses at once."""
    with case_lock(Path(case_dir), "run"):
        return StageLoop(case_dir, np, trace, show_progress).run(resume)
