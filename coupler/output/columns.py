"""The snow on each object over the depth raster's columns (point data ``objectDepth``).

The depth raster (``Scene.depth_raster``) measures each column's snow as its length inside the
snows' union minus its length inside the solids' union, piecewise linear between the voxel
centres, so a layer thinner than a voxel reads its thickness. This splits that same length by
the object the snow rests on: each piece of the column's snow goes to the solid surface right
below it, and that surface's object is the nearest one (:func:`nearest_object`). A column
through a roof overhang thus gives the roof its snow and the ground under it the ground's.

The loads table and the step profiles sum these columns. The snow-only mesh (``surface.vtp``)
cannot carry them: where a layer is thinner than about a voxel, no voxel centre lies inside
the snow-only level set and the mesh has a hole, which read 17 % of the weight of a 1.5-voxel
deposit as bare.

Usage::

    depths = object_depths(scene, raster, model)      # (n_points, n_objects) [m]
    raster.point_data[OBJECT_DEPTH] = depths           # component k: object k
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pyvista as pv

import snow_core

if TYPE_CHECKING:
    from coupler.output.loads import LoadModel

OBJECT_DEPTH = "objectDepth"
CHUNK = 1 << 21  # samples per core call: bounds the memory of a fine raster


def inside_lengths(phi: np.ndarray, dz: float) -> np.ndarray:
    """Length [m] of each segment between successive samples (along the last axis) where the
    linear interpolant of ``phi`` is negative: the core's column integral, segment by segment."""
    prev, cur = phi[..., :-1], phi[..., 1:]
    both = (prev < 0.0) & (cur < 0.0)
    one = (prev < 0.0) ^ (cur < 0.0)
    span = np.abs(prev) + np.abs(cur)
    part = np.divide(np.maximum(-prev, -cur), span, out=np.zeros_like(span), where=span > 0)
    return np.where(both, dz, np.where(one, dz * part, 0.0))


def _columns(raster: pv.ImageData) -> np.ndarray:
    nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
    ox, oy, _ = raster.origin
    s = raster.spacing[0]
    return np.column_stack(
        [np.tile(ox + s * np.arange(nx), ny), np.repeat(oy + s * np.arange(ny), nx)]
    )


def _levels(scene: snow_core.Scene, model: LoadModel, top: float) -> np.ndarray:
    """Voxel-centre heights from just inside the ground's top (no snow lies lower) to ``top``:
    the samples the core's column integral takes there."""
    h = scene.voxel_size
    lo = float(np.asarray(scene.bounds()[0])[2])
    if model.ground is not None:
        lo = max(lo, float(model.solids[model.index(model.ground)].bounds[5]) - 2 * h)
    return np.arange(int(np.floor(lo / h)) - 1, int(np.ceil(top / h)) + 2) * h


def solid_tops(scene: snow_core.Scene, raster: pv.ImageData, model: LoadModel) -> np.ndarray:
    """Per raster column, the object of its only solid top surface (where the column leaves
    the solids going up), −1 where it has none and −2 where it has several (an overhang).
    The solids do not change during a run, so this is computed once per raster."""
    key = (tuple(raster.origin), tuple(raster.spacing), tuple(raster.dimensions))
    cached = model.tops.get(key)
    if cached is not None:
        return cached
    h = scene.voxel_size
    xy = _columns(raster)
    z = _levels(scene, model, float(np.asarray(scene.bounds()[1])[2]) + 2 * h)
    out = np.full(len(xy), -1, dtype=np.int64)
    per = max(CHUNK // len(z), 1)
    for start in range(0, len(xy), per):
        cols = xy[start : start + per]
        solid = _sample(scene.sample_solid_phi, cols, z)
        leaves = (solid[:, :-1] < 0.0) & (solid[:, 1:] >= 0.0)
        count = leaves.sum(axis=1)
        one = np.flatnonzero(count == 1)
        j = np.argmax(leaves[one], axis=1)
        frac = -solid[one, j] / (np.abs(solid[one, j]) + np.abs(solid[one, j + 1]))
        base = np.column_stack([cols[one], z[j] + h * frac])
        block = out[start : start + per]
        block[count > 1] = -2
        if one.size:
            from coupler.output.loads import nearest_object

            block[one] = nearest_object(base, model, h)
    model.tops[key] = out
    return out


def _sample(field: Callable[[np.ndarray], Any], cols: np.ndarray, z: np.ndarray) -> np.ndarray:
    pts = np.empty((len(cols), len(z), 3))
    pts[..., :2] = cols[:, None, :]
    pts[..., 2] = z[None, :]
    return np.asarray(field(np.ascontiguousarray(pts.reshape(-1, 3)))).reshape(len(cols), len(z))


def object_depths(scene: snow_core.Scene, raster: pv.ImageData, model: LoadModel) -> np.ndarray:
    """Snow depth [m] per raster point (VTK order) and object: (n_points, n_objects).

    A column with one solid top gives the raster's depth to that top's object; only the
    columns with several (overhangs) are split piece by piece along the column."""
    from coupler.output.loads import nearest_object

    h = scene.voxel_size
    depth = np.asarray(raster.point_data["depth"], dtype=float)
    tops = solid_tops(scene, raster, model)
    out = np.zeros((len(depth), len(model.names)))
    single = np.flatnonzero(tops >= 0)
    out[single, tops[single]] = depth[single]
    several = np.flatnonzero((tops == -2) & (depth > 0))
    if several.size == 0:
        return out
    xy = _columns(raster)[several]
    top = float(np.asarray(scene.bounds()[1])[2]) + float(depth.max()) + 2 * h
    z = _levels(scene, model, top)
    per = max(CHUNK // len(z), 1)
    for start in range(0, len(xy), per):
        cols = xy[start : start + per]
        snow = _sample(scene.sample_phi, cols, z)
        solid = _sample(scene.sample_solid_phi, cols, z)
        piece = inside_lengths(snow, h) - inside_lengths(solid, h)  # (cols, segments)
        # The solid surfaces: where the column leaves a solid going up; each segment's snow
        # rests on the last of them at or below it.
        leaves = (solid[:, :-1] < 0.0) & (solid[:, 1:] >= 0.0)
        c, j = np.nonzero(leaves)
        frac = -solid[c, j] / (np.abs(solid[c, j]) + np.abs(solid[c, j + 1]))
        owner = nearest_object(np.column_stack([cols[c], z[j] + h * frac]), model, h)
        label = np.full(leaves.shape, -1)
        label[c, j] = np.arange(c.size)
        label = np.maximum.accumulate(label, axis=1)  # the last surface below (or -1: none)
        rests = label >= 0
        rows = several[start : start + per]
        block = np.zeros((len(cols), len(model.names)))
        np.add.at(block, (np.nonzero(rests)[0], owner[label[rests]]), piece[rests])
        out[rows] = np.maximum(block, 0.0)
    return out
