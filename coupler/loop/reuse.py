"""The wind-reuse policy: solve the wind again only when it or the snow surface changed.

A stage reuses the last solved wind when the wind is the same (speed and direction) and the
snow surface moved less than ``wind.remeshTolerance`` surface cells since that solve; a wind
of another speed or direction is solved from the log law, never warm-started from the old one.

Usage::

    from coupler.loop.reuse import decide

    decision = decide(wind, last_wind, last_points, points)
    if decision.solve:
        info = wind_case.solve(stl, stage, decision.warm_start)   # remesh and re-solve
    else:
        wind_case.reuse(stage)                                    # keep the last wind
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pyvista as pv

SurfaceLike = pv.PolyData | np.ndarray


class _Tolerance(Protocol):
    remesh_tolerance: float

    @property
    def surface_cell_size(self) -> float: ...


def _as_polydata(surface: SurfaceLike) -> pv.PolyData:
    if isinstance(surface, pv.PolyData):
        return surface
    points = np.asarray(surface, dtype=np.float64).reshape(-1, 3)
    return pv.PolyData(points)


def _one_way(source: pv.PolyData, target: pv.PolyData) -> float:
    """Max over ``source``'s points of the distance to ``target`` (its triangles if any)."""
    if source.n_points == 0 or target.n_points == 0:
        return float("inf")
    if len(target.faces) > 0:  # it has polygons
        # Distance to the triangles, not to their corners (vtkImplicitPolyDataDistance).
        probe = pv.PolyData(np.asarray(source.points, dtype=np.float64))
        distance = probe.compute_implicit_distance(target.triangulate())["implicit_distance"]
        return float(np.max(np.abs(distance)))
    # Bare points: carry the nearest target point's coordinates over with VTK's point
    # interpolator (one-point kernel = nearest neighbour through its static point locator).
    carrier = pv.PolyData(np.asarray(target.points, dtype=np.float64))
    carrier.point_data["xyz"] = np.asarray(target.points, dtype=np.float64)
    probe = pv.PolyData(np.asarray(source.points, dtype=np.float64))
    nearest = probe.interpolate(carrier, n_points=1, strategy="closest_point")["xyz"]
    return float(np.max(np.linalg.norm(nearest - np.asarray(probe.points), axis=1)))


def surface_moved(previous: SurfaceLike, current: SurfaceLike) -> float:
    """How far the surface moved: the symmetric Hausdorff distance [m].

    Each surface is a ``pv.PolyData`` (distances are then to its triangles) or an (N, 3)
    array of points (distances to the nearest point, an upper bound for sampled surfaces).
    Both directions count: new points far from the old surface (snow added) and old points
    far from the new one (snow eroded, a heap gone).
    """
    old = _as_polydata(previous)
    new = _as_polydata(current)
    return max(_one_way(new, old), _one_way(old, new))


def needs_remesh(moved: float, wind: _Tolerance, surface_cell_size: float) -> bool:
    """True when the surface moved more than ``remesh_tolerance`` × the CFD surface cell
    (``surface_cell_size = cell_size / 2**surface_level[0]``)."""
    return bool(moved > wind.remesh_tolerance * surface_cell_size)


@dataclass(frozen=True)
class Decision:
    """Whether a stage solves its wind, how, and why (``windReason`` in stats.json)."""

    solve: bool
    warm_start: bool
    reason: str
    moved: float = 0.0  # [m] how far the surface moved since the last solve (0 if unknown)

    @property
    def faces_offset(self) -> float:
        """How far the wind's wall faces may lie from the snow surface now [m]: 0 after a
        solve on this surface, the move since the solve for a reused wind."""
        return 0.0 if self.solve else self.moved


def describe_wind(wind: object | None) -> str:
    """``3 m/s (1 0 0)``: a stage's wind as windReason names it."""
    if wind is None:
        return "none"
    speed, direction = wind.speed, wind.direction  # type: ignore[attr-defined]
    return f"{speed:g} m/s ({' '.join(f'{c:g}' for c in direction)})"


def decide(
    wind: _Tolerance,
    last_wind: _Tolerance | None,
    last_points: SurfaceLike | None,
    points: SurfaceLike,
) -> Decision:
    """The policy for a windy stage: ``last_wind`` and ``last_points`` are the wind and the
    surface of the last solve (None before the first)."""
    if last_wind is None or last_points is None:
        return Decision(True, True, "first solve")
    if wind != last_wind:
        # Never reuse (nor warm-start from) a wind solved for another direction or speed.
        reason = f"wind changed: {describe_wind(last_wind)} → {describe_wind(wind)}"
        return Decision(True, False, reason)
    moved = surface_moved(last_points, points)
    limit = wind.remesh_tolerance * wind.surface_cell_size
    if needs_remesh(moved, wind, wind.surface_cell_size):
        return Decision(True, True, f"surface moved {moved:.3g} m > {limit:.3g} m", moved)
    return Decision(False, True, f"surface moved {moved:.3g} m ≤ {limit:.3g} m: wind reused", moved)
