"""The stage loop's wind: the snow surface the CFD meshes, and each stage's wind solved or reused.

:class:`StageWind` remembers the last solve (its wind, its surface, its mesh size) so that the
reuse policy (:func:`coupler.loop.reuse.decide`) can compare the next stage with it, and so
that a resumed run decides as an uninterrupted one would.

Usage::

    winds = StageWind(case_dir, props, domain, np_ranks=1)
    points = winds.write_cfd_surface(scene)
    sampled, decision = winds.for_stage(stage, timer, points)
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import pyvista as pv

import snow_core
from coupler.case import layout
from coupler.config import SnowProperties, Wind
from coupler.errors import RunError
from coupler.loop.core import Box, objects_box, raised_objects
from coupler.loop.record import StageRecord
from coupler.loop.reuse import Decision, decide
from coupler.output.files import surface_mesh, write_mesh
from coupler.wind.case import WindCase
from coupler.wind.sample import SampledWind, read_wind_vti

NO_WIND = Decision(solve=False, warm_start=False, reason="no wind")


class Timer(Protocol):
    seconds: dict[str, float]

    def phase(self, name: str) -> object: ...


def solved_surface(case_dir: Path, stage: int) -> np.ndarray:
    """The points of the snow surface the last wind solve of ``stage`` meshed: the copy its
    working case keeps (``wind/stage_NNNN/constant/triSurface``). A later piece of a split
    stage solves on the snow its earlier pieces left, which no stage folder holds, so a resumed
    run compares the next surface with this file, as the uninterrupted run compared it with the
    surface in memory."""
    path = layout.wind_work_dir(case_dir, stage) / "constant" / "triSurface" / layout.SURFACE_NAME
    if not path.is_file():
        raise RunError(
            f"{path}: missing, the snow surface stage {stage}'s wind was solved on, which a "
            f"resumed run needs to decide whether to solve again. Restore it, or start over "
            f"with `snowdrift clean {case_dir}`"
        )
    return np.asarray(pv.read(path).points)


class StageWind:
    """The wind case of a run (None without any windy stage) and its last solve."""

    def __init__(
        self, case_dir: Path, props: SnowProperties, scene_box: Box, domain: Box, np_ranks: int
    ) -> None:
        self.case_dir = Path(case_dir)
        self.props = props
        self.domain = domain
        self.case: WindCase | None = None
        self.last_wind: SampledWind | None = None
        self.last_wind_stage = 0  # the stage whose CFD solve produced last_wind
        self.last_cells = 0  # cells of the CFD mesh last_wind came from
        self.last_solve_points: np.ndarray | None = None
        self.last_solve_wind: Wind | None = None
        stage_winds = [props.wind_for_stage(k) for k in range(props.snowfall.stages)]
        enabled = [w for w in stage_winds if w.enabled]
        if enabled:
            # A windSchedule may change the wind between stages: the box and inlet are made
            # for the first windy stage here and re-made for each new wind (for_stage).
            self.case = WindCase(self.case_dir, enabled[0], np=np_ranks)
            self.case.objects = raised_objects(self.case_dir, props)  # wind.snowRoughness
            # Convention of every scene: the ground's top face is z = 0.
            near = objects_box(self.case_dir, props) if enabled[0].near_level else None
            lo, hi = tuple(scene_box.lo), tuple(scene_box.hi)
            self.case.prepare(lo, hi, ground_level=0.0, objects_box=near)

    def restore(self, last: StageRecord) -> None:
        """After a resume: the wind the last complete stage used, and the surface it saw."""
        wind_file = layout.stage_dir(self.case_dir, last.stage) / "wind.vti"
        if not wind_file.is_file():
            return
        self.last_wind = read_wind_vti(wind_file)
        self.last_wind_stage = last.windStage
        self.last_cells = last.cells
        self.last_solve_wind = self.props.wind_for_stage(last.windStage)
        self.last_solve_points = solved_surface(self.case_dir, last.windStage)

    def cfd_voxel(self) -> float:
        """Voxel size of the surface snappyHexMesh meshes: at CFD scale, not at level-set
        scale (and at the near box's scale where that is finer)."""
        wind = self.props.wind
        cell = wind.surface_cell_size
        if wind.near_cell_size > 0.0:
            cell = min(cell, wind.near_cell_size)
        return max(self.props.level_set.voxel_size, cell / 2)

    def write_cfd_surface(self, scene: snow_core.Scene) -> np.ndarray:
        """Mesh the snow surface for the CFD into ``constant/triSurface``; returns its points."""
        points, triangles = scene.mesh_surface(self.cfd_voxel())
        path = self.case_dir / layout.SNOW_SURFACE
        path.parent.mkdir(parents=True, exist_ok=True)
        write_mesh(surface_mesh(points, triangles), path)
        return points

    def sample_grid(self) -> tuple[tuple[float, float, float], float, tuple[int, int, int]]:
        """The region packages can reach, clipped to the CFD box, at ``wind.sampleSpacing``."""
        spacing = self.props.wind.sample_spacing
        region = self.domain
        if self.case is not None:
            region = region.intersect(
                Box(np.asarray(self.case.domain_min), np.asarray(self.case.domain_max))
            )
        shape = tuple(int(n) for n in np.ceil((region.hi - region.lo) / spacing).astype(int) + 1)
        return tuple(float(x) for x in region.lo), spacing, shape

    def for_stage(
        self, stage: int, timer: Timer, points: np.ndarray | None, piece: int = 0
    ) -> tuple[SampledWind | None, Decision]:
        """The stage's wind on the sample grid, solved or reused (:func:`decide`). A later
        ``piece`` of a split stage (:mod:`coupler.loop.pieces`) that re-solves replaces the
        stage's time; one that reuses keeps it."""
        wind = self.props.wind_for_stage(stage)
        if not wind.enabled or self.case is None or points is None:
            return None, NO_WIND
        decision = decide(wind, self.last_solve_wind, self.last_solve_points, points)
        if not decision.solve:
            if piece == 0:
                self.case.reuse(stage)  # ParaView still sees one time per stage
            return self.last_wind, decision
        with timer.phase("cfd"):
            changed = self.case.retarget(wind)
            if changed:
                decision = Decision(True, decision.warm_start, f"{decision.reason} (new {changed})")
            surface = self.case_dir / layout.SNOW_SURFACE
            solve = self.case.solve(surface, stage, decision.warm_start)
        timer.seconds["mesh"] += solve.seconds_mesh
        timer.seconds["cfd"] -= solve.seconds_mesh
        with timer.phase("sample"):
            origin, spacing, shape = self.sample_grid()
            self.last_wind = self.case.sample(stage, origin, spacing, shape)
        self.last_wind_stage = stage
        # As read back from the file, so that a resumed run compares with the same points.
        self.last_solve_points = solved_surface(self.case_dir, stage)
        self.last_solve_wind = wind
        self.last_cells = solve.cells
        return self.last_wind, decision

    def wind_stage(self, stage: int) -> int:
        """The stage whose solve produced the wind ``stage`` used (itself without wind)."""
        return self.last_wind_stage if self.last_wind is not None else stage

    def cells(self, decision: Decision) -> int:
        """Cells of the CFD mesh the stage's wind came from (0 without wind)."""
        return self.last_cells if decision is not NO_WIND else 0
