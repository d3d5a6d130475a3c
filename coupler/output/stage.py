"""One stage's output folder, ``CASE/snow/stage_NNNN/``, written atomically as a whole.

=================  ==================================================================
``snow.vdb``       the snow level sets (OpenVDB), what a resumed run reloads
``depth.vti``      snow depth on a horizontal raster (point data ``depth`` [m]; with the
                   flux deposition also ``depthError`` [m], its Monte-Carlo standard error;
                   with a load model ``objectDepth`` [m], the depth split by the object the
                   snow rests on, one component per object)
``surface.vtp``    the snow surface with point data ``depth``; ``surface.ply`` the same
``wind.vti``       the sampled wind the core used (windy stages only)
``packages.vtp``   with ``--trace``: where packages settled
=================  ==================================================================

With a load model (:mod:`coupler.output.loads`) ``surface.vtp`` also carries ``load`` [kPa],
``mu``, ``loadDepth`` [m] and ``object``, and ``loads.csv`` holds the loads per object.

Usage::

    raster = depth_raster(scene, scene_lo, scene_hi, voxel)
    write_stage(stage_dir(case, 3), scene, raster, sampled, trace=False)
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pyvista as pv

import snow_core
from coupler.case.layout import atomic_path
from coupler.output.columns import OBJECT_DEPTH, object_depths
from coupler.output.files import column_depth_at, depth_image, surface_mesh, write_mesh
from coupler.output.load_table import LOADS_FILE, loads_table, write_loads_csv
from coupler.output.loads import LoadModel, add_loads
from coupler.wind.sample import SampledWind, write_wind_vti


def depth_raster(
    scene: snow_core.Scene, lo: np.ndarray, hi: np.ndarray, voxel: float
) -> pv.ImageData:
    """Snow depth over the scene's footprint, at the voxel size or 1/1000 of the footprint."""
    spacing = max(voxel, float(max(hi[:2] - lo[:2])) / 1000.0)
    nx, ny = (int(n) for n in np.floor((hi[:2] - lo[:2]) / spacing) + 1)
    depth = scene.depth_raster((float(lo[0]), float(lo[1])), spacing, nx, ny)
    return depth_image(np.asarray(depth), (float(lo[0]), float(lo[1])), spacing, float(hi[2]))


def trace_mesh(scene: snow_core.Scene) -> pv.PolyData:
    """The last stage's deposits as points (``kind`` 0)."""
    trace = scene.last_trace()
    deposits = np.asarray(trace.get("deposits", np.zeros((0, 3))), dtype=np.float32).reshape(-1, 3)
    cloud = pv.PolyData(deposits)
    cloud.point_data["kind"] = np.zeros(len(deposits), dtype=np.uint8)
    return cloud


def verify_vdb(scene: snow_core.Scene, path: Path) -> None:
    """Read back a just-saved ``snow.vdb`` into ``scene``: OpenVDB's writer does not report a
    failed write (a full disk), its reader does. The run then continues from exactly what a
    resumed run would load."""
    try:
        scene.load(str(path))
    except OSError as error:
        vfs = os.statvfs(path.parent)
        full = vfs.f_bavail * vfs.f_frsize < 1 << 20
        raise OSError(
            errno.ENOSPC if full else errno.EIO,
            f"{os.strerror(errno.ENOSPC) if full else 'incomplete write'}: "
            f"{path.name} was not written completely ({error})",
            str(path),
        ) from error


def write_stage(
    final: Path,
    scene: snow_core.Scene,
    raster: pv.ImageData,
    sampled: SampledWind | None,
    trace: bool = False,
    loads: LoadModel | None = None,
) -> None:
    """Write the stage folder ``final`` (see the module docstring); ``raster`` is the stage's
    :func:`depth_raster`, with whatever point data the loop added to it."""
    final.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(final) as tmp:
        tmp.mkdir()
        scene.save(str(tmp / "snow.vdb"))
        verify_vdb(scene, tmp / "snow.vdb")
        if loads is not None:
            raster.point_data[OBJECT_DEPTH] = object_depths(scene, raster, loads)
        write_mesh(raster, tmp / "depth.vti")
        points, triangles = scene.mesh_snow()
        surface = surface_mesh(points, triangles)
        if surface.n_points:
            surface.point_data["depth"] = column_depth_at(np.asarray(points), raster).astype(
                np.float32
            )
        if loads is not None:
            add_loads(surface, scene, loads)
            write_loads_csv(tmp / LOADS_FILE, loads_table(raster, loads))
        write_mesh(surface, tmp / "surface.vtp")
        write_mesh(surface, tmp / "surface.ply")
        if sampled is not None:
            write_wind_vti(sampled, tmp / "wind.vti")
        if trace:
            write_mesh(trace_mesh(scene), tmp / "packages.vtp")
