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

from typing import TYPE_CHECKING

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


def object_depths(scene: snow_core.Scene, raster: pv.ImageData, model: LoadModel) -> np.ndarray:
    """Snow depth [m] per raster point (VTK order) and object: (n_points, n_objects)."""
    from coupler.output.loads import nearest_object

    h = scene.voxel_size
    nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
    ox, oy, _ = raster.origin
    s = raster.spacing[0]
    xy = np.column_stack(
        [np.tile(ox + s * np.arange(nx), ny), np.repeat(oy + s * np.arange(ny), nx)]
    )
    lo, hi = (np.asarray(b, dtype=float) for b in scene.bounds())
    depth = np.asarray(raster.point_data["depth"], dtype=float)
    top = hi[2] + max(float(depth.max(initial=0.0)), 0.0) + 2 * h
    k = np.arange(int(np.floor(lo[2] / h)) - 1, int(np.ceil(top / h)) + 2)
    z = k * h  # voxel centres: the samples the core's column integral takes
    out = np.zeros((len(xy), len(model.names)))
    per = max(CHUNK // len(z), 1)
    for start in range(0, len(xy), per):
        cols = xy[start : start + per]
        pts = np.empty((len(cols), len(z), 3))
        pts[..., :2] = cols[:, None, :]
        pts[..., 2] = z[None, :]
        flat = np.ascontiguousarray(pts.reshape(-1, 3))
        snow = np.asarray(scene.sample_phi(flat)).reshape(len(cols), len(z))
        solid = np.asarray(scene.sample_solid_phi(flat)).reshape(len(cols), len(z))
        piece = inside_lengths(snow, h) - inside_lengths(solid, h)  # (cols, segments)
        # The solid surfaces: where the column leaves a solid going up; each segment's snow
        # rests on the last of them at or below it.
        leaves = (solid[:, :-1] < 0.0) & (solid[:, 1:] >= 0.0)
        c, j = np.nonzero(leaves)
        if c.size == 0:
            continue
        frac = -solid[c, j] / (np.abs(solid[c, j]) + np.abs(solid[c, j + 1]))
        base = np.column_stack([cols[c], z[j] + h * frac])
        owner = nearest_object(base, model, h)
        label = np.full(leaves.shape, -1)
        label[c, j] = np.arange(c.size)
        label = np.maximum.accumulate(label, axis=1)  # the last surface below (or -1: none)
        rests = label >= 0
        np.add.at(
            out[start : start + per],
            (np.nonzero(rests)[0], owner[label[rests]]),
            piece[rests],
        )
    return np.maximum(out, 0.0)
