"""Checks of a case's inputs against each other, made before any work is done.

Each failure is a RunError naming the file or snowProperties key and what to change. The
surface files' own defects are checked where they are read (coupler.case.surfaces).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from coupler.config import PROPERTIES_FILE, SnowProperties
from coupler.errors import RunError

# A model this much larger than the snowfall rectangle, or spanning fewer voxels than this,
# is almost always in the wrong unit (millimetres read as metres, or the reverse).
SCALE_RATIO = 100.0
MIN_VOXELS = 2.0
# Version of what a run writes under CASE/snow/ (stats.json "caseFormat"). Raise it when
# a change makes older code misread newer outputs.
CASE_FORMAT = 1
HOSTFILE_VARIABLES = ("OMPI_MCA_orte_default_hostfile", "OMPI_MCA_rmaps_base_hostfile")


def source_rectangle(props: SnowProperties) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) in x, y of the snowfall rectangle."""
    s = props.snowfall.source
    corners = np.array([s.origin]) + np.array([[0, 0], [1, 0], [0, 1], [1, 1]]) @ np.array(
        [s.u, s.v]
    )
    return corners[:, :2].min(axis=0), corners[:, :2].max(axis=0)


def check_object_scale(name: str, surface: str, points: np.ndarray, props: SnowProperties) -> None:
    """Refuse an object 100x the snowfall rectangle or narrower than two voxels."""
    extent = float(np.ptp(points, axis=0).max())
    lo, hi = source_rectangle(props)
    source = float((hi - lo).max())
    voxel = props.level_set.voxel_size
    key = f"{PROPERTIES_FILE}: objects.{name} ({surface})"
    if extent > SCALE_RATIO * source:
        raise RunError(
            f"{key} is {extent:.4g} m across, {extent / source:.0f}x the snowfall source "
            f"rectangle ({source:.4g} m). Was it exported in millimetres? Scale it by 0.001 "
            "(or the source's snowfall.source u and v up) so both are in metres"
        )
    if extent < MIN_VOXELS * voxel:
        raise RunError(
            f"{key} is {extent:.4g} m across, less than {MIN_VOXELS:g} voxels "
            f"(levelSet.voxelSize {voxel:g} m). Was it exported in metres and read as "
            "millimetres? Scale it by 1000, or lower levelSet.voxelSize"
        )


def check_objects_reach(case_dir: Path, props: SnowProperties) -> None:
    """:func:`check_object_reach` for every object of the case (surfaces already checked)."""
    import pyvista as pv

    from coupler.case.layout import TRI_SURFACE_DIR

    for name, obj in props.objects.items():
        bounds = pv.read(Path(case_dir) / TRI_SURFACE_DIR / obj.surface).bounds
        corners = np.array([bounds[0::2], bounds[1::2]], dtype=float)
        check_object_reach(name, obj.surface, corners, props)


def check_object_reach(name: str, surface: str, points: np.ndarray, props: SnowProperties) -> None:
    """Without wind, packages fall straight down: an object wholly outside the snowfall
    rectangle in x or y can receive no snow."""
    windy = any(props.wind_for_stage(k).enabled for k in range(props.snowfall.stages))
    if windy:
        return  # drift carries packages beyond the rectangle
    lo, hi = source_rectangle(props)
    olo, ohi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    if np.all(olo <= hi) and np.all(ohi >= lo):
        return
    raise RunError(
        f"{PROPERTIES_FILE}: objects.{name} ({surface}, x {olo[0]:.4g}…{ohi[0]:.4g}, "
        f"y {olo[1]:.4g}…{ohi[1]:.4g}) lies outside snowfall.source (x {lo[0]:.4g}…{hi[0]:.4g}, "
        f"y {lo[1]:.4g}…{hi[1]:.4g}) and there is no wind: no snow can reach it. Move or "
        "enlarge snowfall.source (origin, u, v) over it, or remove the object"
    )


def check_case_format(stats: dict, where: str) -> None:
    """Refuse outputs written by a newer Snowdrift, which this one may misread."""
    written = int(stats.get("caseFormat", 1))
    if written > CASE_FORMAT:
        raise RunError(
            f"{where}: written by a newer Snowdrift (case format {written}; this one reads up "
            f"to {CASE_FORMAT}). Upgrade snowdrift to continue this case, or start over with "
            "`snowdrift clean CASE`"
        )


def check_ranks(np_ranks: int, option: str = "--np") -> None:
    """More MPI ranks than cores only with a hostfile naming the other machines."""
    cores = os.cpu_count() or 1
    if np_ranks <= cores or any(os.environ.get(v) for v in HOSTFILE_VARIABLES):
        return
    raise RunError(
        f"{option} {np_ranks} is more than this machine's {cores} cores and no MPI hostfile "
        f"is set: the ranks would share cores and run slower than {option} {cores}. Use "
        f"{option} {cores} or fewer, or name the machines to use in a hostfile "
        f"(export {HOSTFILE_VARIABLES[0]}=FILE)"
    )
