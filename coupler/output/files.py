"""Stage outputs under ``CASE/snow/``, every file written atomically (temporary name, then rename).

A killed run therefore leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv

from coupler.case.layout import STATS_FILE, atomic_path, stage_name

SERIES_FILE = "snow.pvd"


def write_json(path: Path, data: Any) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n")


def read_stats(snow_dir: Path) -> dict[str, Any] | None:
    path = Path(snow_dir) / STATS_FILE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error}); remove it to start over") from error


def surface_mesh(points: np.ndarray, triangles: np.ndarray) -> pv.PolyData:
    faces = np.column_stack([np.full(len(triangles), 3), triangles]).astype(np.int64)
    return pv.PolyData(np.asarray(points, dtype=np.float32), faces.ravel())


def column_depth_at(points: np.ndarray, raster: pv.ImageData) -> np.ndarray:
    """Bilinear interpolation of a horizontal depth raster at the (x, y) of ``points``.

    Points outside the raster take the value of its nearest edge. Coordinates are taken in
    float64 and the cell index is clamped as an integer: clamping float32 coordinates to
    just below the last node rounds back onto it and indexes past the end.
    """
    nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
    depth = np.asarray(raster.point_data["depth"]).reshape(ny, nx)
    ox, oy, _ = raster.origin
    sx, sy, _ = raster.spacing
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    i, tx = _cell_and_weight((xy[:, 0] - ox) / sx, nx)
    j, ty = _cell_and_weight((xy[:, 1] - oy) / sy, ny)
    i1, j1 = np.minimum(i + 1, nx - 1), np.minimum(j + 1, ny - 1)
    return (
        depth[j, i] * (1 - tx) * (1 - ty)
        + depth[j, i1] * tx * (1 - ty)
        + depth[j1, i] * (1 - tx) * ty
        + depth[j1, i1] * tx * ty
    )


def _cell_and_weight(f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower node index in [0, n - 2] (0 if n == 1) and weight in [0, 1] of fractional
    node coordinates ``f`` along an axis of ``n`` nodes."""
    f = np.clip(f, 0.0, n - 1.0)
    i = np.clip(np.floor(f).astype(np.int64), 0, max(n - 2, 0))
    return i, np.clip(f - i, 0.0, 1.0)


def depth_image(
    depth: np.ndarray, origin_xy: tuple[float, float], spacing: float, z: float
) -> pv.ImageData:
    """A one-layer ImageData with point data ``depth`` [m] from a (nx, ny) raster."""
    nx, ny = depth.shape
    image = pv.ImageData(dimensions=(nx, ny, 1), spacing=(spacing, spacing, 1.0))
    image.origin = (origin_xy[0], origin_xy[1], z)
    image.point_data["depth"] = np.asarray(depth, dtype=np.float32).ravel(order="F")
    return image


def write_mesh(mesh: pv.DataSet, path: Path) -> None:
    """Write a VTK XML or PLY file atomically (the suffix picks the format)."""
    with atomic_path(path) as tmp:
        mesh.save(tmp.with_suffix(path.suffix), binary=True)
        tmp.with_suffix(path.suffix).replace(tmp)


def write_series(snow_dir: Path, stages: list[int], dataset: str = "surface.vtp") -> None:
    """``snow.pvd``: ParaView time series of the stages' surfaces, one time per stage."""
    root = ET.Element("VTKFile", type="Collection", version="0.1")
    collection = ET.SubElement(root, "Collection")
    for stage in stages:
        ET.SubElement(
            collection,
            "DataSet",
            timestep=str(stage + 1),
            part="0",
            file=f"{stage_name(stage)}/{dataset}",
        )
    ET.indent(root)
    with atomic_path(Path(snow_dir) / SERIES_FILE) as tmp:
        ET.ElementTree(root).write(tmp, xml_declaration=True, encoding="utf-8")
