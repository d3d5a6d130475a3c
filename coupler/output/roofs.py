"""Roofs and roof steps of a case's objects: what the loads table and the report are about.

Roofs are the connected upward-facing faces (normal within 60° of vertical) of every object
but the ground (the object with the lowest top); two roofs form a step where their edges are
closer than ``STEP_GAP`` horizontally and their heights differ by more than ``STEP_HEIGHT``.

Usage::

    ground = ground_of(names, solids)
    roofs = [r for n, s in zip(names, solids) if n != ground for r in roofs_of(n, s)]
    steps = find_steps(roofs)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyvista as pv

STEP_GAP = 1.0  # m: roofs whose edges are closer than this horizontally are neighbours
STEP_HEIGHT = 0.5  # m: a height difference above this makes a step
ROOF_COS = 0.5  # roof faces: normal within 60° of vertical


@dataclass(frozen=True)
class Roof:
    """Connected upward-facing faces of one object (its xy points and mean height)."""

    object: str
    height: float  # area-weighted mean z [m]
    area: float  # horizontal projection [m²]
    xy: np.ndarray  # (N, 2) vertices


@dataclass(frozen=True)
class Step:
    """Two neighbouring roofs of different height; s runs from the step into the lower roof."""

    upper: Roof
    lower: Roof
    origin: np.ndarray  # xy on the step's edge (s = 0, t = 0)
    normal: np.ndarray  # horizontal unit vector from the upper roof to the lower one
    along: np.ndarray  # horizontal unit vector along the edge
    edge: tuple[float, float]  # t range of the shared edge [m]
    upper_length: float  # l_u (b1) [m], perpendicular to the edge
    lower_length: float  # l_l (b2) [m]

    @property
    def height(self) -> float:
        return self.upper.height - self.lower.height

    def coordinates(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, t) of horizontal points: s along ``normal`` from the edge, t along it."""
        d = np.asarray(xy, dtype=float)[:, :2] - self.origin
        return d @ self.normal, d @ self.along


def roofs_of(name: str, solid: pv.PolyData) -> list[Roof]:
    """The roofs of one object: its connected faces whose normal is within 60° of up."""
    mesh = solid.compute_normals(
        cell_normals=True, point_normals=False, auto_orient_normals=True, consistent_normals=True
    ).compute_cell_sizes(length=False, volume=False)
    nz = np.asarray(mesh.cell_data["Normals"])[:, 2]
    mesh.cell_data["projected"] = np.asarray(mesh.cell_data["Area"]) * np.abs(nz)
    mesh.cell_data["z"] = np.asarray(mesh.cell_centers().points)[:, 2]
    up = np.flatnonzero(nz > ROOF_COS)
    if up.size == 0:
        return []
    faces = mesh.extract_cells(up).connectivity()
    roofs = []
    for region in np.unique(faces.cell_data["RegionId"]):
        part = faces.extract_cells(np.flatnonzero(faces.cell_data["RegionId"] == region))
        area, z = np.asarray(part.cell_data["projected"]), np.asarray(part.cell_data["z"])
        height = float(np.sum(area * z) / np.sum(area))
        roofs.append(Roof(name, height, float(area.sum()), np.asarray(part.points)[:, :2]))
    return roofs


def ground_of(names: list[str], solids: list[pv.PolyData]) -> str | None:
    """The ground: the object whose top is lowest (None for a single object)."""
    if len(names) < 2:
        return names[0] if names else None
    tops = [solid.bounds[5] for solid in solids]
    return names[int(np.argmin(tops))]


def _gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each point of ``b``, the horizontal distance to the nearest point of ``a``."""
    return np.min(np.linalg.norm(b[:, None, :] - a[None, :, :], axis=2), axis=1)


def find_steps(
    roofs: list[Roof], gap: float = STEP_GAP, min_height: float = STEP_HEIGHT
) -> list[Step]:
    """Every pair of roofs closer than ``gap`` [m] whose heights differ by > ``min_height``."""
    steps = []
    for i, a in enumerate(roofs):
        for b in roofs[i + 1 :]:
            upper, lower = (a, b) if a.height >= b.height else (b, a)
            if upper.height - lower.height <= min_height:
                continue
            near = lower.xy[_gap(upper.xy, lower.xy) <= gap + 1e-6]
            if len(near) < 2:
                continue
            centre = near.mean(axis=0)
            _, _, axes = np.linalg.svd(near - centre)
            along = axes[0] / np.linalg.norm(axes[0])
            normal = np.array([-along[1], along[0]])
            if (lower.xy.mean(axis=0) - upper.xy.mean(axis=0)) @ normal < 0:
                normal = -normal
            t = (near - centre) @ along
            if t.max() - t.min() <= gap:  # the roofs touch at a corner only
                continue
            su, sl = (upper.xy - centre) @ normal, (lower.xy - centre) @ normal
            origin = centre + normal * float(su.max())
            steps.append(
                Step(
                    upper=upper,
                    lower=lower,
                    origin=origin,
                    normal=normal,
                    along=along,
                    edge=(float(t.min()), float(t.max())),
                    upper_length=float(su.max() - su.min()),
                    lower_length=float(sl.max() - su.max()),
                )
            )
    return steps
