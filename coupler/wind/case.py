"""The wind case: blockMesh box from the scene, snappyHexMesh on the snow surface, ABL solve.

One :class:`WindCase` drives the OpenFOAM case at the root of a Snowdrift case directory
(see :mod:`coupler.case.layout`): the background box once (:meth:`WindCase.prepare`), then per
stage a working case in ``CASE/wind/stage_NNNN`` that is meshed (:mod:`coupler.wind.mesh`),
solved (:mod:`coupler.wind.solve`) and published as time ``k + 1`` of the case root with its
own polyMesh. Every dictionary edit goes through foamlib; the template lives in ``foam_case/``.

Usage::

    from coupler.config import Wind
    from coupler.wind.case import WindCase

    wc = WindCase(Path("mycase"), Wind(speed=5.0, cell_size=1.0), np=2)
    wc.prepare(scene_min=(-15, -12, -1), scene_max=(25, 12, 4.5))  # blockMesh once
    info = wc.solve(Path("mycase/constant/triSurface/snowSurface.stl"), stage=0)
    wind = wc.sample(0, origin=(-20, -15, 0), spacing=0.25, shape=(200, 120, 40))
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from coupler.case import layout
from coupler.errors import RunError
from coupler.wind import mesh
from coupler.wind.background import BackgroundCase, Point
from coupler.wind.foam_run import MeshReport, check_mesh, run_app
from coupler.wind.solve import (
    edit_decomposition,
    edit_solver,
    initial_fields,
    residuals_below_control,
    run_solver,
)
from coupler.wind.turbulence import set_turbulence_model

if TYPE_CHECKING:
    from coupler.wind.sample import SampledWind

MESH_FILES = ("points", "faces", "owner", "neighbour", "boundary")
FIELDS = ("U", "p", "k", "epsilon", "nut")
OPTIONAL_FIELDS = ("wallShearStress",)  # kinematic [m²/s²], for erosion (wind/friction.py)


@dataclass
class SolveInfo:
    """What one :meth:`WindCase.solve` did."""

    stage: int
    time: str  # the case-root time directory holding the result
    cells: int
    iterations: int
    converged: bool
    seconds_mesh: float
    seconds_cfd: float
    warm_start: str | None = None  # time the initial fields were mapped from
    mesh_warnings: list[str] = field(default_factory=list)
    residuals: dict[str, float] = field(default_factory=dict)


class WindCase(BackgroundCase):
    """Driver of the OpenFOAM wind at the root of a Snowdrift case.

    ``np > 1`` decomposes (hierarchical) and runs the solver under MPI, and snappyHexMesh too
    when ``parallel_mesh`` is set (off by default, see ``__init__``). ``location_in_mesh``,
    ``delta_t`` (pisoFoam) and ``padding`` may be set before :meth:`prepare` /
    :meth:`solve` to override the automatic choices.
    """

    def reuse(self, stage: int) -> str:
        """Publish the last solved wind again as stage ``stage``'s time (surface did not move).

        Hard links (copies where linking fails), so ParaView still sees one time per stage.
        Returns the time reused. Raises RuntimeError when no earlier stage was solved.
        """
        previous = self._previous_time(stage)
        if previous is None:
            raise RuntimeError(f"stage {stage}: no earlier wind to reuse; solve it first")
        with layout.atomic_path(self.case_dir / self.time_name(stage)) as tmp:
            shutil.copytree(self.case_dir / previous, tmp, copy_function=layout.link_or_copy)
        return previous

    # ------------------------------------------------------------------ solve
    def check_location(self, surface_stl: Path, location: Point, work: Path) -> None:
        """Raise FoamError when ``location`` is outside the box or inside a solid."""
        assert self.domain is not None
        mesh.check_location(surface_stl, location, self.domain, work)

    def mesh(self, surface_stl: Path, work: Path, parallel: bool) -> tuple[MeshReport, Point]:
        """A working case in ``work`` with the snow surface meshed by snappyHexMesh and
        checked; returns checkMesh's report and the locationInMesh used."""
        if self.domain is None:
            raise RuntimeError("WindCase: call prepare() first")
        surface_stl = Path(surface_stl)
        mesh.check_surface(surface_stl, work)
        location = self.location_in_mesh or self.default_location_in_mesh()
        self.check_location(surface_stl, location, work)
        mesh.make_work_case(self.case_dir, work, surface_stl)
        mesh.edit_snappy(work, self.wind, self.domain, location)
        edit_solver(work, self.wind, self.delta_t)
        set_turbulence_model(work, self.wind.turbulence_model)
        if self.np > 1:
            edit_decomposition(work, self.domain.decomposition(self.np))
        mesh.run_snappy(work, self.np, parallel)
        mesh.check_patches(work, location)
        return check_mesh(work), location

    def initial_fields(self, work: Path, warm_time: str | None) -> None:
        """``work/0``: the case root's ``warm_time`` mapped on, or the log law (None); the
        faces of :attr:`objects` get ``wind.snowRoughness`` (:mod:`coupler.wind.roughness`)."""
        assert self.domain is not None
        initial_fields(
            work,
            self.case_dir,
            warm_time,
            self.wind,
            self.domain.domain_min[2],
            objects=self.objects,
            tolerance=0.5 * self.surface_cell_size,
            ground_level=self.ground_level,
        )

    def solve(self, surface_stl: Path, stage: int, warm_start: bool = True) -> SolveInfo:
        """Mesh ``surface_stl`` with snappyHexMesh and solve the wind of stage ``stage``.

        The initial fields are the previous stage's wind mapped onto the new mesh (mapFields),
        or the inlet's log-law profile on the first stage and with ``warm_start=False`` (a
        wind of another direction or speed must not seed this one). The result is published
        as time ``stage + 1`` of the case root with its own polyMesh. Raises FoamError naming
        the failed step: a non-closed surface, locationInMesh inside a solid, a broken mesh,
        a fatal error, a crash or a diverging run.
        """
        if self.domain is None:
            raise RuntimeError("WindCase.solve: call prepare() first")
        work = layout.wind_work_dir(self.case_dir, stage)
        t0 = time.perf_counter()
        report, _ = self.mesh(surface_stl, work, parallel=self.parallel_mesh)
        seconds_mesh = time.perf_counter() - t0

        t0 = time.perf_counter()
        previous = self._previous_time(stage) if warm_start else None
        self.initial_fields(work, previous)
        summary, latest = run_solver(work, self.wind, self.np)
        run_app(work, "postProcess", ["-func", "writeCellCentres", "-time", latest])
        converged = summary.converged
        if self.wind.solver == "pisoFoam":
            converged = residuals_below_control(work, summary.residuals)
        publish(self.case_dir, work, latest, stage)
        seconds_cfd = time.perf_counter() - t0
        clean_work(work)
        return SolveInfo(
            stage=stage,
            time=self.time_name(stage),
            cells=report.cells,
            iterations=summary.iterations,
            converged=converged,
            seconds_mesh=seconds_mesh,
            seconds_cfd=seconds_cfd,
            warm_start=previous,
            mesh_warnings=report.warnings,
            residuals=summary.residuals,
        )

    def sample(
        self,
        stage: int,
        origin: Point,
        spacing: float | Point,
        shape: tuple[int, int, int],
    ) -> SampledWind:
        """Stage ``stage``'s wind on the grid nodes ``origin + spacing * (i, j, k)``.

        See :func:`coupler.wind.sample.sample_wind`.
        """
        from coupler.wind.sample import sample_wind

        try:
            return sample_wind(self.case_dir, self.time_name(stage), origin, spacing, shape)
        except RunError as error:
            raise RunError(f"stage {stage}, sampling the wind: {error}") from None


def publish(case_dir: Path, work: Path, latest: str, stage: int) -> None:
    """Copy the stage's mesh and fields into ``CASE/<stage+1>`` atomically."""
    with layout.atomic_path(case_dir / layout.time_name(stage)) as tmp:
        (tmp / "polyMesh").mkdir(parents=True)
        for name in MESH_FILES:
            shutil.copy2(work / "constant" / "polyMesh" / name, tmp / "polyMesh" / name)
        for name in (*FIELDS, "C"):
            shutil.copy2(work / latest / name, tmp / name)
        for name in OPTIONAL_FIELDS:  # written by function objects (controlDict)
            if (work / latest / name).is_file():
                shutil.copy2(work / latest / name, tmp / name)
    (case_dir / layout.FOAM_MARKER).touch()


def clean_work(work: Path) -> None:
    """Keep the logs and dictionaries of a successful stage, drop meshes and fields."""
    for entry in [*work.glob("processor*"), *layout.time_dirs(work)]:
        if entry.is_dir():
            shutil.rmtree(entry)
    shutil.rmtree(work / "constant" / "polyMesh", ignore_errors=True)
