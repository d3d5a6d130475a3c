"""Mesh the snow surface: the working case of one solve, snappyHexMesh on it, and its checks.

Each check raises :class:`~coupler.wind.foam_run.FoamError` naming the step: a surface that
is not closed, a ``locationInMesh`` outside the box or inside a solid, a mesh that kept the
inside of a solid instead of the air.

Usage::

    make_work_case(case_dir, work, surface_stl)
    edit_snappy(work, wind, domain, location)
    run_snappy(work, np=1, parallel=False)
    check_patches(work, location)
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyvista as pv
from foamlib import FoamFile

from coupler.case.layout import FOAM_MARKER, SURFACE_NAME
from coupler.case.surfaces import SurfaceError, load_closed_surface
from coupler.wind.domain import Domain, DomainWind
from coupler.wind.foam_run import FoamError, run_app


def check_surface(surface_stl: Path, work: Path) -> None:
    """snappyHexMesh needs one closed surface to tell air from solid."""
    try:
        load_closed_surface(surface_stl)
    except SurfaceError as error:
        raise FoamError(
            "surface check",
            work,
            f"{error}. snappyHexMesh needs one closed surface to tell air from solid",
        ) from error


def check_location(
    surface_stl: Path, location: tuple[float, float, float], domain: Domain, work: Path
) -> None:
    """``location`` must lie inside the box and in the air, not inside the snow surface."""
    point = np.asarray(location, dtype=float)
    if np.any(point <= domain.domain_min) or np.any(point >= domain.domain_max):
        raise FoamError(
            "locationInMesh check",
            work,
            f"locationInMesh {tuple(point)} is outside the domain "
            f"{domain.domain_min} .. {domain.domain_max}",
        )
    # Orient outward first: the signed distance's sign follows the triangles' order.
    surface = pv.read(surface_stl).compute_normals(auto_orient_normals=True, point_normals=False)
    probe = pv.PolyData(point.reshape(1, 3))
    inside = probe.select_interior_points(surface, check_surface=False)
    if int(inside["selected_points"][0]):
        raise FoamError(
            "locationInMesh check",
            work,
            f"locationInMesh {tuple(point)} lies inside the snow surface, so snappyHexMesh "
            "would mesh the solid; choose a point in the air",
        )


def make_work_case(case_dir: Path, work: Path, surface_stl: Path) -> None:
    """A fresh OpenFOAM case in ``work``: the root's dictionaries, its background mesh and
    the snow surface (foamlib's ``FoamCase.clone`` would copy the whole root, stages and all)."""
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    shutil.copytree(case_dir / "system", work / "system")
    shutil.copytree(case_dir / "0.orig", work / "0.orig")
    constant = work / "constant"
    (constant / "triSurface").mkdir(parents=True)
    for name in ("transportProperties", "turbulenceProperties"):
        shutil.copy2(case_dir / "constant" / name, constant / name)
    shutil.copytree(case_dir / "constant" / "polyMesh", constant / "polyMesh")
    shutil.copy2(surface_stl, constant / "triSurface" / SURFACE_NAME)
    (work / FOAM_MARKER).touch()


def edit_snappy(
    work: Path, wind: DomainWind, domain: Domain, location: tuple[float, float, float]
) -> None:
    """Surface levels, the refinement and near boxes and locationInMesh of snappyHexMeshDict."""
    lo_level, hi_level = (int(v) for v in wind.surface_level)
    box_lo, box_hi = domain.refinement_box
    snappy = FoamFile(work / "system" / "snappyHexMeshDict")
    with snappy:
        snappy["geometry", "refinementBox", "min"] = [float(v) for v in box_lo]
        snappy["geometry", "refinementBox", "max"] = [float(v) for v in box_hi]
        cmc = "castellatedMeshControls"
        snappy[cmc, "features"] = [{"file": '"snowSurface.eMesh"', "level": lo_level}]
        snappy[cmc, "refinementSurfaces", "snow", "level"] = [lo_level, hi_level]
        box_level = max(0, lo_level - 1)
        snappy[cmc, "refinementRegions", "refinementBox", "levels"] = [[1e15, box_level]]
        if domain.near_box is not None:
            near_lo, near_hi = domain.near_box
            snappy["geometry", "nearBox"] = {
                "type": "searchableBox",
                "min": [float(v) for v in near_lo],
                "max": [float(v) for v in near_hi],
            }
            snappy[cmc, "refinementRegions", "nearBox"] = {
                "mode": "inside",
                "levels": [[1e15, int(wind.near_level)]],
            }
        snappy[cmc, "locationInMesh"] = [float(v) for v in location]


def run_snappy(work: Path, np: int = 1, parallel: bool = False) -> None:
    """surfaceFeatureExtract and snappyHexMesh (on ``np`` ranks when ``parallel``)."""
    run_app(work, "surfaceFeatureExtract")
    if np > 1 and parallel:
        run_app(work, "decomposePar", ["-force"], log_name="log.decomposePar.mesh")
        run_app(work, "snappyHexMesh", ["-overwrite"], np=np)
        run_app(work, "reconstructParMesh", ["-constant", "-mergeTol", "1e-6"])
    else:
        run_app(work, "snappyHexMesh", ["-overwrite"])
    mesh_dir = work / "constant" / "polyMesh"
    for leftover in mesh_dir.glob("*Level*"):
        leftover.unlink()  # as the tutorials do: stale refinement data confuses mapping
    (mesh_dir / "surfaceIndex").unlink(missing_ok=True)


def check_patches(work: Path, location: tuple[float, float, float]) -> None:
    """A mesh without inlet/outlet/top faces is the inside of a solid (or nothing)."""
    boundary = FoamFile(work / "constant" / "polyMesh" / "boundary")
    faces = {name: int(entry["nFaces"]) for name, entry in boundary[None]}
    missing = [p for p in ("inlet", "outlet", "top") if faces.get(p, 0) == 0]
    if missing:
        raise FoamError(
            "snappyHexMesh",
            work,
            f"the mesh has no {', '.join(missing)} faces: the region kept around "
            f"locationInMesh {tuple(location)} is not the open air (is the point inside "
            "a solid, or does the surface leak?)",
            work / "log.snappyHexMesh",
        )
