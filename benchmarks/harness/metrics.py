"""Errors of a run's depth raster: against the analytic snowfall depth or a reference run;
the Pareto front of run time against error."""

from __future__ import annotations

import numpy as np

from benchmarks.harness.record import Run


def grid_xy(run: Run) -> tuple[np.ndarray, np.ndarray]:
    nx, ny = run.depth.shape
    x = run.origin[0] + run.spacing * np.arange(nx)
    y = run.origin[1] + run.spacing * np.arange(ny)
    return x, y


def grid_xy_bounds(run: Run) -> tuple[tuple[float, float], tuple[float, float]]:
    x, y = grid_xy(run)
    return (float(x[0]), float(y[0])), (float(x[-1]), float(y[-1]))


def flat_rms(run: Run, margin: float, cell: float = 0.2) -> dict[str, float]:
    """Depth against the analytic snowfall depth (the case's ``snowfall.depth``) on raster
    points at least ``margin`` inside the source rectangle (and the raster): RMS error, mean
    bias and standard deviation [m], relative RMS; and the RMS of the depth averaged over
    ``cell`` squares first (``rmsCell``: non-uniformity above the package scale)."""
    depth = run.snowfall_depth
    x, y = grid_xy(run)
    rlo, rhi = grid_xy_bounds(run)
    x0, y0, x1, y1 = run.source_xy
    lo = (max(x0, rlo[0]) + margin, max(y0, rlo[1]) + margin)
    hi = (min(x1, rhi[0]) - margin, min(y1, rhi[1]) - margin)
    inside_x = (x >= lo[0]) & (x <= hi[0])
    inside_y = (y >= lo[1]) & (y <= hi[1])
    d = run.depth[np.ix_(inside_x, inside_y)]
    rms = float(np.sqrt(np.mean((d - depth) ** 2)))
    shape = (int((hi[0] - lo[0]) / cell), int((hi[1] - lo[1]) / cell))
    cells, filled = block_average(run, lo, cell, shape)
    return {
        "rms": rms,
        "relativeRms": rms / depth,
        "bias": float(d.mean() - depth),
        "std": float(d.std()),
        "rmsCell": float(np.sqrt(np.mean((cells[filled] - depth) ** 2))),
        "cell": cell,
        "analyticDepth": depth,
        "region": [lo[0], lo[1], hi[0], hi[1]],
    }


def block_average(run: Run, lo: tuple[float, float], cell: float, shape: tuple[int, int]):
    """Mean of the run's raster points over each cell of a common (nx, ny) grid at ``lo``."""
    x, y = grid_xy(run)
    ix = np.floor((x - lo[0]) / cell).astype(int)
    iy = np.floor((y - lo[1]) / cell).astype(int)
    okx = (ix >= 0) & (ix < shape[0])
    oky = (iy >= 0) & (iy < shape[1])
    d = run.depth[np.ix_(okx, oky)]
    flat = (ix[okx][:, None] * shape[1] + iy[oky][None, :]).ravel()
    total = np.bincount(flat, weights=d.ravel(), minlength=shape[0] * shape[1])
    count = np.bincount(flat, minlength=shape[0] * shape[1])
    with np.errstate(invalid="ignore"):
        return (total / count).reshape(shape), count.reshape(shape) > 0


def l1_vs_reference(run: Run, ref: Run, cell: float | None = None) -> float:
    """L1 difference of the depth rasters relative to the reference's mean depth:
    sum |d − d_ref| / sum |d_ref| over a common grid (cell = the coarser raster spacing),
    each raster averaged over the common cells first."""
    cell = cell or max(run.spacing, ref.spacing)
    lo = (max(run.origin[0], ref.origin[0]), max(run.origin[1], ref.origin[1]))
    hi = np.minimum(grid_xy_bounds(run)[1], grid_xy_bounds(ref)[1])
    shape = (int((hi[0] - lo[0]) / cell), int((hi[1] - lo[1]) / cell))
    a, ma = block_average(run, lo, cell, shape)
    b, mb = block_average(ref, lo, cell, shape)
    both = ma & mb
    return float(np.abs(a[both] - b[both]).sum() / max(np.abs(b[both]).sum(), 1e-300))


def pareto_front(seconds: list[float], errors: list[float]) -> list[int]:
    """Indices of the points no other point beats on both run time and error (sorted by time)."""
    order = sorted(range(len(seconds)), key=lambda i: (seconds[i], errors[i]))
    front, best = [], float("inf")
    for i in order:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return front
