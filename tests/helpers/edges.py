"""A shadow's edge: a stage whose snow has a step at x = 0, and the width of that step, where
its depth profile rises from 10 % to 90 % of its plateau."""

from __future__ import annotations

import math

import numpy as np

import snow_core as sc
from tests.helpers.meshes import box

PLATEAU = (0.15, 0.45)  # [m] x of the stage's plateau, well inside the source


def shadow_edge(
    method: str, voxel: float, kernel_radius: float, seed: int
) -> tuple[np.ndarray, float, float, sc.StageStats]:
    """Windless, no lift: packages of 2 voxels fall straight down from a source whose edge is
    x = 0 onto flat ground, 4 cm of snow at -8 °C (the flux deposition with 40 000 packages).
    The snow's own edge is a step at x = 0, so every bit of its width is the deposition's.
    Returns the depth along x averaged over |y| < 0.4 m, its step and first x [m], and the
    stage's stats."""
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    scene.add_object("ground", *box((-1.0, -0.7, -0.2), (1.2, 0.7, 0.0)), 0.8)
    p = sc.StageParams()
    p.temperature, p.volume, p.seed, p.deposition = -8.0, 0.04 * 0.8 * 1.2, seed, method
    p.source_origin, p.source_u, p.source_v = (0.0, -0.6, 1.0), (0.8, 0, 0), (0, 1.2, 0)
    p.lift_radius_max = 0.0
    p.package_radius, p.min_slide_radius = 2 * voxel, 1.2 * voxel
    p.kernel_radius, p.target_error = kernel_radius, 0.0
    if method == "flux":
        p.package_count = 40000
    p.validate(voxel)
    stats = scene.run_stage(sc.Wind(speed=0.0), p)
    step, x0, n = voxel / 4, -0.3, int(round(0.8 / (voxel / 4)))
    profile = np.asarray(scene.depth_raster((x0, -0.4), step, n, n)).mean(axis=1)
    return profile, step, x0, stats


def rise_width(profile: np.ndarray, step: float, x0: float, plateau: tuple[float, float]) -> float:
    """Distance [m] between where ``profile`` (raster points ``step`` apart from ``x0``) first
    reaches 10 % and 90 % of its plateau, its mean over ``plateau[0] < x < plateau[1]``,
    interpolated between points; NaN for no plateau."""
    x = x0 + step * np.arange(len(profile))
    level = float(profile[(x > plateau[0]) & (x < plateau[1])].mean())
    if level <= 0:
        return math.nan

    def crossing(fraction: float) -> float:
        i = int(np.argmax(profile >= fraction * level))
        if i == 0:
            return float(x[0])
        a, b = profile[i - 1], profile[i]
        return float(x[i - 1] + step * (fraction * level - a) / (b - a))

    return crossing(0.9) - crossing(0.1)
