"""Pictures of a study's results with matplotlib: depth maps from above and the wind rose."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402

from coupler.study.dictionary import StudySpec  # noqa: E402
from coupler.study.project import atomic_path  # noqa: E402

TITLES = {
    "weighted": "frequency-weighted depth [m]",
    "std": "standard deviation over seeds [m]",
    "envelope": "envelope (maximum over members) [m]",
}


def _save(fig: plt.Figure, out: Path) -> Path:
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def depth_map(grid: pv.ImageData, values: np.ndarray, out: Path, variant: str, key: str) -> Path:
    """One map seen from above, x east and y north."""
    nx, ny = grid.dimensions[:2]
    x0, y0 = grid.origin[:2]
    s = grid.spacing[0]
    fig, ax = plt.subplots(figsize=(8, 8 * ny / max(nx, 1) + 1))
    top = float(np.percentile(values[values > 0], 99)) if np.any(values > 0) else 1.0
    image = ax.imshow(
        np.asarray(values).reshape(ny, nx),
        origin="lower",
        extent=(x0, x0 + (nx - 1) * s, y0, y0 + (ny - 1) * s),
        cmap="viridis",
        vmin=0.0,
        vmax=top,
    )
    fig.colorbar(image, ax=ax, label=TITLES.get(key, key), shrink=0.8)
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_title(f"{variant}: {TITLES.get(key, key)}")
    return _save(fig, out)


def wind_rose(spec: StudySpec, out: Path) -> Path:
    """Share of the snowfall hours per sector, bars coloured by speed, north up, clockwise."""
    shares = spec.shares()
    bearings = [math.radians(s.bearing) for s in spec.sectors]
    speeds = np.array([s.speed for s in spec.sectors])
    width = 2 * math.pi / max(len(bearings), 4) * 0.8
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    colours = plt.cm.viridis(speeds / max(float(speeds.max()), 1e-9))
    ax.bar(bearings, shares, width=width, color=colours, edgecolor="k")
    for b, share, speed in zip(bearings, shares, speeds, strict=True):
        ax.annotate(f"{speed:g} m/s", (b, share), ha="center", va="bottom", fontsize=8)
    ax.set_title("snowfall wind rose: share of snowfall hours (wind from)")
    return _save(fig, out)
