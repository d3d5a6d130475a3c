"""The background case: the OpenFOAM case at the root of a Snowdrift case, before any stage.

It holds the blockMesh box sized for the scene and the wind (:mod:`coupler.wind.domain`), the
ABL inlet (:mod:`coupler.wind.abl`) and the stage times published in the root. A new wind of a
``snowfall.windSchedule`` re-sizes the box or rewrites the inlet (:meth:`BackgroundCase.retarget`).

Usage::

    bg = BackgroundCase(Path("mycase"), Wind(speed=5.0), np=1)
    bg.prepare(scene_min=(-15, -12, -1), scene_max=(25, 12, 4.5))   # blockMesh once
    bg.published_times()                                            # [1, 2, ...]
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import pyvista as pv

from coupler.case import layout
from coupler.wind.abl import horizontal_direction, write_abl
from coupler.wind.domain import Domain, DomainWind, Padding, size_domain, write_block_mesh
from coupler.wind.foam_run import run_app
from coupler.wind.solve import SolverWind

Point = tuple[float, float, float]


class WindLike(SolverWind, DomainWind, Protocol):
    """What the wind case reads from ``coupler.config.Wind``."""

    turbulence_model: str


class BackgroundCase:
    """The OpenFOAM case at the root of a Snowdrift case: its blockMesh box and ABL inlet,
    sized for the scene and the wind (:meth:`prepare`, :meth:`retarget`), and the stage times
    published in it. :class:`coupler.wind.case.WindCase` meshes and solves on it."""

    def __init__(self, case_dir: Path, wind: WindLike, np: int = 1) -> None:
        if wind.solver not in ("simpleFoam", "pisoFoam"):
            raise ValueError(
                f"wind.solver {wind.solver!r}: a WindCase runs simpleFoam or pisoFoam "
                "(with 'none' no CFD runs at all)"
            )
        if np < 1:
            raise ValueError(f"np = {np}: need at least one MPI rank")
        self.case_dir = Path(case_dir)
        self.wind = wind
        self.np = int(np)
        self.padding = Padding()
        self.location_in_mesh: Point | None = None
        self.delta_t: float | None = None
        # v1912's snappyHexMesh -parallel keeps growing the refinement buffer around curved
        # surfaces in the shell-refinement loop (measured: 5454 cells serial, 10641 on two
        # ranks for the same dictionary), so by default the mesh is made serially, which keeps
        # it independent of np; the solver still runs on np ranks.
        self.parallel_mesh = False
        self.ground_level = 0.0
        # The solids rising above the ground: their faces get wind.snowRoughness
        # (coupler.wind.roughness); none by default, so every wall has the terrain's z0.
        self.objects: list[pv.PolyData] = []
        self.domain: Domain | None = None
        self._scene: tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]] | None = None
        self._prepared_for: tuple[float, tuple[float, ...]] | None = None  # (speed, direction)

    # ------------------------------------------------------------------ geometry
    @property
    def surface_cell_size(self) -> float:
        """Cell size at the snow surface: cellSize / 2**surfaceLevel[0]."""
        return self.wind.cell_size / 2 ** self.wind.surface_level[0]

    @property
    def domain_min(self) -> Point | None:
        return None if self.domain is None else self.domain.domain_min

    @property
    def domain_max(self) -> Point | None:
        return None if self.domain is None else self.domain.domain_max

    def prepare(
        self,
        scene_min: Point,
        scene_max: Point,
        ground_level: float = 0.0,
        objects_box: tuple[Point, Point] | None = None,
    ) -> None:
        """Size the blockMesh box from the scene's bounding box, fill in the ABL, run blockMesh.

        ``objects_box`` (min, max) bounds the solids rising above the ground, around which
        ``wind.nearCellSize`` refines (default: the whole scene). H = ``scene_max[2] -
        ground_level``; the box and its inlet follow the wind (:mod:`coupler.wind.domain`).
        Result in ``domain_min`` / ``domain_max``.
        """
        if not (self.case_dir / "system" / "controlDict").is_file():
            layout.install_template(self.case_dir)
        (self.case_dir / layout.FOAM_MARKER).touch()
        lo = np.asarray(scene_min, dtype=float)
        hi = np.asarray(scene_max, dtype=float)
        objects = (lo.copy(), hi.copy()) if objects_box is None else objects_box
        objects = (np.asarray(objects[0], dtype=float), np.asarray(objects[1], dtype=float))
        self._scene = (lo.copy(), hi.copy(), objects)
        self.ground_level = float(ground_level)
        self.domain = size_domain(self.wind, lo, hi, self.ground_level, objects, self.padding)
        write_block_mesh(self.case_dir / "system" / "blockMeshDict", self.domain)
        self._write_abl()
        run_app(self.case_dir, "blockMesh")
        d = horizontal_direction(self.wind.direction)
        self._prepared_for = (float(self.wind.speed), tuple(float(c) for c in d))

    def retarget(self, wind: WindLike) -> str | None:
        """Switch to another wind (a ``snowfall.windSchedule`` stage) before :meth:`solve`.

        A new horizontal direction re-sizes and re-orients the blockMesh box (inlet, outlet
        and sides follow the wind, see :meth:`prepare`) and runs blockMesh again; a new speed
        only rewrites the ABL inlet (``0.orig/include``). Returns what changed (``None`` when
        the box and inlet already fit ``wind``). Usage::

            wc.retarget(props.wind_for_stage(1))
            wc.solve(surface, stage=1, warm_start=False)
        """
        if self._scene is None or self._prepared_for is None:
            raise RuntimeError("WindCase.retarget: call prepare() first")
        speed, direction = self._prepared_for
        new_direction = tuple(float(c) for c in horizontal_direction(wind.direction))
        self.wind = wind
        if np.allclose(new_direction, direction, atol=1e-9):
            if float(wind.speed) == speed:
                return None
            self._write_abl()
            self._prepared_for = (float(wind.speed), direction)
            return "inlet speed"
        lo, hi, (obj_lo, obj_hi) = self._scene
        objects = (tuple(obj_lo), tuple(obj_hi))
        self.prepare(tuple(lo), tuple(hi), ground_level=self.ground_level, objects_box=objects)
        return "domain box and inlet direction"

    def _write_abl(self) -> None:
        assert self.domain is not None
        write_abl(self.case_dir / "0.orig" / "include", self.wind, self.domain.domain_min[2])

    def default_location_in_mesh(self) -> Point:
        """A point in the air of the background box (:meth:`Domain.default_location_in_mesh`)."""
        assert self.domain is not None
        return self.domain.default_location_in_mesh()

    # ------------------------------------------------------------------ times
    def time_name(self, stage: int) -> str:
        """Time directory of stage ``stage``'s wind in the case root: ``str(stage + 1)``."""
        return layout.time_name(stage)

    def published_times(self) -> list[int]:
        """Stage times present in the case root (each with its mesh and U)."""
        return layout.published_stages(self.case_dir)

    def _previous_time(self, stage: int) -> str | None:
        earlier = [t for t in self.published_times() if t <= stage]
        return str(earlier[-1]) if earlier else None
