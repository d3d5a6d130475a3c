"""Wall-function roughness per wall face: the terrain's z0 on the ground, snow's on the objects.

Every wall uses ``nutkAtmRoughWallFunction`` (``0.orig/nut``), whose z0 is a field over the
patch's faces. The faces get:

- patch ``ground`` (the blockMesh floor: the bare ground, and snow on it thinner than the
  floor's offset, :data:`coupler.wind.domain.GROUND_OFFSET` surface cells): ``wind.roughness``,
  the ABL's z0, so the inlet profile stays horizontally homogeneous over the upwind ground;
- patch ``snow`` (what snappyHexMesh snapped to the snow surface) over an object rising above
  the ground (:func:`on_objects`: its roofs, walls and the snow on them): ``wind.snowRoughness``;
- every other face of ``snow`` (the snow lying on the ground, drifts beside a building
  included): ``wind.roughness``, the ground's, whether bare or snow-covered. For a snow-covered
  site, set ``wind.roughness`` to the snow's z0 as well.

Usage::

    z0 = face_roughness(centres, wind, objects, tolerance)      # (N,) [m]
    write_wall_roughness(work / "0" / "nut", "snow", z0)
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np
import pyvista as pv
from foamlib import FoamFieldFile

SNOW_PATCH = "snow"


class RoughWind(Protocol):
    """What the roughness reads from ``coupler.config.Wind``."""

    roughness: float
    snow_roughness: float


def on_objects(
    centres: np.ndarray, objects: list[pv.PolyData], tolerance: float, ground_z: float = 0.0
) -> np.ndarray:
    """True for each face centre whose vertical column, from the centre down to the ground's
    top ``ground_z``, passes within ``tolerance`` [m] of (or through) one of ``objects``
    (closed solids rising above the ground): snow on a roof, a roof, a wall within
    ``tolerance``. The column is sampled every ``tolerance``, so an object of any thickness
    is seen."""
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    hit = np.zeros(len(c), dtype=bool)
    if not objects or not len(c):
        return hit
    if not tolerance > 0.0:
        raise ValueError(f"on_objects: tolerance {tolerance} must be > 0 [m]")
    lo = np.min([o.bounds[0::2] for o in objects], axis=0) - tolerance
    hi = np.max([o.bounds[1::2] for o in objects], axis=0) + tolerance
    near = np.all((c[:, :2] >= lo[:2]) & (c[:, :2] <= hi[:2]), axis=1) & (c[:, 2] > ground_z)
    idx = np.flatnonzero(near)
    if idx.size == 0:
        return hit
    bottom = max(ground_z + 0.5 * tolerance, lo[2])
    top = np.minimum(c[idx, 2], hi[2])
    count = np.maximum(np.floor((top - bottom) / tolerance).astype(int) + 2, 2)
    owner = np.repeat(np.arange(idx.size), count)
    step = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
    z = np.minimum(bottom + step * tolerance, top[owner])  # the last sample is the top
    samples = np.column_stack([c[idx[owner], 0], c[idx[owner], 1], z])
    close = np.zeros(len(samples), dtype=bool)
    for solid in objects:  # each object only for the samples in its box
        box_lo = np.asarray(solid.bounds[0::2]) - tolerance
        box_hi = np.asarray(solid.bounds[1::2]) + tolerance
        mine = np.flatnonzero(np.all((samples >= box_lo) & (samples <= box_hi), axis=1))
        mine = mine[~close[mine]]
        if mine.size == 0:
            continue
        cloud = pv.PolyData(samples[mine])
        d = np.asarray(cloud.compute_implicit_distance(solid).point_data["implicit_distance"])
        inside = cloud.select_interior_points(solid, check_surface=False)["selected_points"]
        close[mine] = (np.abs(d) <= tolerance) | (np.asarray(inside) > 0)
    found = np.zeros(idx.size, dtype=bool)
    np.logical_or.at(found, owner, close)
    hit[idx] = found
    return hit


def face_roughness(
    centres: np.ndarray,
    wind: RoughWind,
    objects: list[pv.PolyData],
    tolerance: float,
    ground_z: float = 0.0,
) -> np.ndarray:
    """z0 [m] of the ``snow`` patch's faces: ``wind.snowRoughness`` on the objects
    (:func:`on_objects`), ``wind.roughness`` elsewhere."""
    on = on_objects(centres, objects, tolerance, ground_z)
    return np.where(on, float(wind.snow_roughness), float(wind.roughness))


def write_wall_roughness(nut: Path, patch: str, z0: np.ndarray) -> None:
    """Give ``patch`` of the field file ``nut`` its own rough-wall entry with a z0 per face.

    An entry named after the patch overrides the template's ``"snow.*"`` pattern. foamlib
    writes a field only under ``value``-like keywords, so z0 is spelled out as
    ``nonuniform List<scalar> (...)``; the file must be ASCII (``0.orig``'s, before
    ``mapFields`` rewrites it, which keeps the condition's z0)."""
    values = np.asarray(z0, dtype=float)
    with FoamFieldFile(nut) as field:
        field["boundaryField", patch] = {
            "type": "nutkAtmRoughWallFunction",
            "z0": ("nonuniform", "List<scalar>", values),
            "value": 0.0,
        }
