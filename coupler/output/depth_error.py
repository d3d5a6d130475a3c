"""The Monte-Carlo error of a stage's snow depth, from its independent package batches.

The flux deposition traces a stage's packages in K interleaved batches: separate random
streams and separately shifted spawn sequences, so each batch is an independent sample of the
same deposit carrying 1/K of the packages. Binned on the depth raster and spread with the
deposition kernel, batch k settles B_k; the stage deposits T = sum_k B_k + C, where C is what
belongs to no batch (snow the angle-of-repose relaxation moved). The standard error of T is
sqrt(K) times the batches' sample standard deviation.

Usage::

    layers = batch_depths(scene.last_settles(), origin, spacing, shape, kernel_radius)
    error = standard_error(layers)                     # (nx, ny) [m]
    field = depth_error(settles, raster, kernel_radius, previous)   # flat, ImageData order
"""

from __future__ import annotations

from typing import Any

import numpy as np


def kernel_weights(radius: float, spacing: float) -> np.ndarray:
    """The deposition kernel W(d) = (1 - (d/R)^2)^2 on raster offsets, normalised to sum 1."""
    reach = int(np.floor(radius / spacing))
    offsets = np.arange(-reach, reach + 1) * spacing
    d2 = offsets[:, None] ** 2 + offsets[None, :] ** 2
    w = np.clip(1.0 - d2 / radius**2, 0.0, None) ** 2
    return w / w.sum()


def batch_depths(
    settles: dict[str, Any],
    origin: tuple[float, float],
    spacing: float,
    shape: tuple[int, int],
    kernel_radius: float,
) -> np.ndarray:
    """(K + 1, nx, ny): the column depth [m] each batch settled, the last layer common to all.

    ``settles`` is ``Scene.last_settles()``: points (N, 3), volumes (N,), batches (N,) with -1
    for the common snow, and batch_count K. Each volume goes to its nearest raster node and is
    spread there with the deposition kernel of ``kernel_radius`` [m]; points off the raster
    are dropped (they fell outside the scene's footprint).
    """
    count = int(settles["batch_count"])
    points = np.asarray(settles["points"], dtype=float).reshape(-1, 3)
    volumes = np.asarray(settles["volumes"], dtype=float)
    batches = np.asarray(settles["batches"], dtype=np.int64)
    nx, ny = shape
    layers = np.zeros((count + 1, nx, ny))
    i = np.rint((points[:, 0] - origin[0]) / spacing).astype(np.int64)
    j = np.rint((points[:, 1] - origin[1]) / spacing).astype(np.int64)
    keep = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    layer = np.where(batches < 0, count, batches)
    np.add.at(layers, (layer[keep], i[keep], j[keep]), volumes[keep] / spacing**2)
    w = kernel_weights(max(kernel_radius, spacing), spacing)
    reach = w.shape[0] // 2
    if reach == 0:
        return layers
    padded = np.pad(layers, ((0, 0), (reach, reach), (reach, reach)))
    spread = np.zeros_like(layers)
    for a in range(w.shape[0]):
        for b in range(w.shape[1]):
            spread += w[a, b] * padded[:, a : a + nx, b : b + ny]
    return spread


def standard_error(layers: np.ndarray) -> np.ndarray:
    """Standard error [m] of the stage's deposit at each raster node."""
    batches = layers[:-1]
    return np.sqrt(len(batches)) * batches.std(axis=0, ddof=1)


def depth_error(
    settles: dict[str, Any],
    raster: Any,
    kernel_radius: float,
    previous: np.ndarray | None = None,
) -> np.ndarray:
    """Standard error [m] of the depth after a stage on the depth raster (a one-layer
    ``pyvista.ImageData``), flat in the raster's point order. The stages' errors are
    independent, so they add in quadrature to ``previous``'s. (The stage's median relative
    error over 1 m cells comes from the core, which also steers ``snowfall.targetError``.)
    """
    nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
    origin = (float(raster.origin[0]), float(raster.origin[1]))
    spacing = float(raster.spacing[0])
    layers = batch_depths(settles, origin, spacing, (nx, ny), kernel_radius)
    error = standard_error(layers).ravel(order="F")
    return error if previous is None else np.hypot(error, previous)
