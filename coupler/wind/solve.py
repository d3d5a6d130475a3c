"""Solve the wind on a meshed working case: solver dictionaries, initial fields, the run.

Usage::

    edit_solver(work, wind)                       # simpleFoam or pisoFoam controls
    warm = initial_fields(work, case_dir, "2", wind, ground_z)   # mapFields, or the log law
    summary, latest = run_solver(work, wind, np=1)
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Protocol

import numpy as np
import pyvista as pv
from foamlib import FoamFieldFile, FoamFile

from coupler.case.layout import latest_time
from coupler.wind.abl import ProfileLike, initialise_log_law
from coupler.wind.foam_run import DivergenceWatch, FoamError, SolverSummary, run_app, solver_summary
from coupler.wind.roughness import SNOW_PATCH, RoughWind, face_roughness, write_wall_roughness


class SolverWind(ProfileLike, RoughWind, Protocol):
    """What the solve reads from ``coupler.config.Wind``."""

    solver: str
    iterations: int

    @property
    def finest_cell_size(self) -> float: ...


def courant_delta_t(wind: SolverWind) -> float:
    """pisoFoam's time step: Courant number about 0.5 on the finest cells at 1.5 Uref."""
    return 0.5 * wind.finest_cell_size / (1.5 * max(wind.speed, 1e-6))


def edit_solver(work: Path, wind: SolverWind, delta_t: float | None = None) -> None:
    """controlDict (and for pisoFoam fvSchemes, fvSolution) for ``wind.iterations`` steps."""
    control = FoamFile(work / "system" / "controlDict")
    if wind.solver == "simpleFoam":
        with control:
            control["application"] = "simpleFoam"
            control["deltaT"] = 1
            control["endTime"] = int(wind.iterations)
            control["writeInterval"] = int(wind.iterations)
        return
    dt = delta_t or courant_delta_t(wind)
    with control:
        control["application"] = "pisoFoam"
        control["deltaT"] = float(dt)
        control["endTime"] = float(dt * int(wind.iterations))
        control["writeInterval"] = int(wind.iterations)
    schemes = FoamFile(work / "system" / "fvSchemes")
    with schemes:
        schemes["ddtSchemes", "default"] = "Euler"
        # 'bounded' corrects steady-state continuity errors only; not for transient runs.
        for name in ("div(phi,U)", "div(phi,k)", "div(phi,epsilon)"):
            scheme = schemes["divSchemes", name]
            if isinstance(scheme, tuple) and scheme[0] == "bounded":
                schemes["divSchemes", name] = scheme[1:]
    solution = FoamFile(work / "system" / "fvSolution")
    with solution:
        # pisoFoam would apply them as under-relaxation of every time step.
        del solution["relaxationFactors"]


def edit_decomposition(work: Path, n: list[int]) -> None:
    """A hierarchical decomposition into ``n`` = (nx, ny, nz) subdomains."""
    decompose = FoamFile(work / "system" / "decomposeParDict")
    with decompose:
        decompose["numberOfSubdomains"] = n[0] * n[1] * n[2]
        decompose["method"] = "hierarchical"
        decompose["coeffs", "n"] = n


def initial_fields(
    work: Path,
    case_dir: Path,
    warm_time: str | None,
    wind: SolverWind,
    ground_z: float,
    objects: list[pv.PolyData] | None = None,
    tolerance: float = 0.0,
    ground_level: float = 0.0,
) -> None:
    """``work/0`` from ``0.orig``: the case root's ``warm_time`` mapped on (mapFields), or
    the inlet's log-law profile when there is none.

    Before that, the ``snow`` patch's rough-wall z0 is set per face
    (:mod:`coupler.wind.roughness`): ``wind.snowRoughness`` on ``objects`` (the solids rising
    above the ground's top ``ground_level``, seen within ``tolerance`` [m]), ``wind.roughness``
    elsewhere."""
    shutil.copytree(work / "0.orig", work / "0")
    zero = work / "0"
    run_app(work, "postProcess", ["-func", "writeCellCentres", "-time", "0"])
    centres = FoamFieldFile(zero / "C")
    if SNOW_PATCH in centres.boundary_field:
        faces = np.asarray(centres.boundary_field[SNOW_PATCH].value, dtype=float).reshape(-1, 3)
        z0 = face_roughness(faces, wind, objects or [], tolerance, ground_level)
        write_wall_roughness(zero / "nut", SNOW_PATCH, z0)
    cells = np.asarray(centres.internal_field, dtype=float)
    for name in ("C", "Cx", "Cy", "Cz"):
        (zero / name).unlink(missing_ok=True)
    if warm_time is not None:
        run_app(
            work,
            "mapFields",
            [str(Path(case_dir).resolve()), "-sourceTime", warm_time, "-consistent"],
        )
    else:
        initialise_log_law(work, wind, ground_z, cells)


def run_solver(work: Path, wind: SolverWind, np: int = 1) -> tuple[SolverSummary, str]:
    """Run the solver (decomposed on ``np`` ranks), stopping it if it diverges; returns its
    log summary and the time it wrote last."""
    solver = wind.solver
    watch = DivergenceWatch(u_limit=50.0 * max(wind.speed, 1.0))
    if np > 1:
        run_app(work, "decomposePar", ["-force"])
        run_app(work, solver, np=np, watch=watch)
        run_app(work, "reconstructPar", ["-latestTime"])
    else:
        run_app(work, solver, watch=watch)
    summary = solver_summary(work / f"log.{solver}")
    latest = latest_time(work)
    if latest is None:
        raise FoamError(solver, work, "wrote no time directory", work / f"log.{solver}")
    return summary, latest


def residuals_below_control(work: Path, residuals: dict[str, float]) -> bool:
    """True when every last initial residual is under fvSolution's SIMPLE residualControl
    (pisoFoam has no convergence test of its own)."""
    control = FoamFile(work / "system" / "fvSolution")["SIMPLE"]["residualControl"]
    limits = {"p": float(control["p"]), "U": float(control["U"])}
    eps = float(control['"(k|epsilon)"'])
    if not residuals:
        return False
    for name, value in residuals.items():
        limit = limits.get(name[0] if name.startswith("U") else name, eps)
        if value > limit:
            return False
    return True
