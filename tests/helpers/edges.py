"""The width of a deposit's edge: where a depth profile rises from 10 % to 90 % of its plateau."""

from __future__ import annotations

import math

import numpy as np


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
