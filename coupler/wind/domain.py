"""The CFD domain: the blockMesh box sized from the scene and the wind, and its refinement boxes.

The box is axis-aligned: each vertical face gets the padding for how much it faces the wind
(the upstream padding where ``n · d = -1``, downstream where ``+1``, side padding where 0,
linear in between) and is the inlet, the outlet or a slip side accordingly — an oblique wind
enters through two faces. The paddings are in units of H, the tallest object above the ground.

Usage::

    domain = size_domain(wind, scene_lo, scene_hi, ground_level=0.0)
    write_block_mesh(case / "system" / "blockMeshDict", domain)
    domain.default_location_in_mesh()
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from foamlib import FoamFile

from coupler.wind.abl import horizontal_direction

# The blockMesh bottom sits this many surface cells above the ground top, so the ground
# slab's top face (part of the snow surface, at z = ground) lies just outside the mesh
# instead of on its boundary, where snappy's intersection tests are ambiguous. Snow thinner
# than this is not seen by the CFD.
GROUND_OFFSET = 0.05
Box = tuple[np.ndarray, np.ndarray]
# Vertical faces as (axis, sign, blockMesh vertex loop with outward normal).
_SIDE_FACES = (
    (0, -1, [0, 4, 7, 3]),
    (0, +1, [1, 2, 6, 5]),
    (1, -1, [0, 1, 5, 4]),
    (1, +1, [3, 7, 6, 2]),
)


class DomainWind(Protocol):
    """What the domain reads from ``coupler.config.Wind``."""

    direction: tuple[float, float, float]
    cell_size: float
    surface_level: tuple[int, int]
    near_distance: float

    @property
    def near_level(self) -> int: ...


@dataclass(frozen=True)
class Padding:
    """Distance from the scene to the domain's faces, in units of H (tallest object).

    The default is the usual urban-CFD practice (Franke et al. 2007, COST 732).
    """

    upstream: float = 5.0
    downstream: float = 15.0
    sides: float = 5.0
    top: float = 5.0


@dataclass
class Domain:
    """The blockMesh box, its patches and the snappy refinement boxes."""

    lo: np.ndarray
    hi: np.ndarray
    cells: tuple[int, int, int]
    patches: dict[str, list[list[int]]]  # inlet, outlet, sides: blockMesh face loops
    refinement_box: Box  # the scene plus 1H around it (3H downstream), up to 2H
    near_box: Box | None  # wind.nearCellSize around the objects; None without one

    @property
    def domain_min(self) -> tuple[float, float, float]:
        return (float(self.lo[0]), float(self.lo[1]), float(self.lo[2]))

    @property
    def domain_max(self) -> tuple[float, float, float]:
        return (float(self.hi[0]), float(self.hi[1]), float(self.hi[2]))

    def default_location_in_mesh(self) -> tuple[float, float, float]:
        """A point in the air: in the top row of background cells, a quarter of the way
        downstream from the domain's low corner, off every face refinement can create."""
        n = np.asarray(self.cells)
        h = (self.hi - self.lo) / n
        index = np.array([n[0] // 4, n[1] // 2, n[2] - 1])
        # 0.637 of a cell is not a multiple of 1/2**level for any level snappy uses.
        point = self.lo + (index + np.array([0.637, 0.613, 0.589])) * h
        return (float(point[0]), float(point[1]), float(point[2]))

    def decomposition(self, ranks: int) -> list[int]:
        """Hierarchical split ``n`` for ``ranks``: the longest remaining axis is split by the
        smallest prime factor, repeatedly."""
        extent = self.hi - self.lo
        n = [1, 1, 1]
        remaining = ranks
        while remaining > 1:
            factor = next(f for f in range(2, remaining + 1) if remaining % f == 0)
            axis = int(np.argmax(extent / n))
            n[axis] *= factor
            remaining //= factor
        return n


def size_domain(
    wind: DomainWind,
    scene_lo: np.ndarray,
    scene_hi: np.ndarray,
    ground_level: float,
    objects_box: Box,
    padding: Padding,
) -> Domain:
    """The box around the scene for ``wind``; ``objects_box`` bounds the solids the near box
    wraps. H = ``scene_hi[2] - ground_level``, which must be positive."""
    lo, hi = np.asarray(scene_lo, dtype=float), np.asarray(scene_hi, dtype=float)
    height = float(hi[2] - ground_level)
    if height <= 0.0:
        raise ValueError(
            f"scene_max z = {hi[2]} is not above the ground ({ground_level}): give the "
            "height the domain must resolve"
        )
    d = horizontal_direction(wind.direction)
    dmin, dmax = lo.copy(), hi.copy()
    patches: dict[str, list[list[int]]] = {"inlet": [], "outlet": [], "sides": []}
    for axis, sign, loop in _SIDE_FACES:
        c = sign * d[axis]
        extra = padding.sides + (padding.downstream - padding.sides) * max(c, 0.0)
        extra += (padding.upstream - padding.sides) * max(-c, 0.0)
        if sign < 0:
            dmin[axis] = lo[axis] - extra * height
        else:
            dmax[axis] = hi[axis] + extra * height
        kind = "inlet" if c < -1e-6 else "outlet" if c > 1e-6 else "sides"
        patches[kind].append(loop)
    surface_cell = wind.cell_size / 2 ** wind.surface_level[0]
    dmin[2] = ground_level + GROUND_OFFSET * surface_cell
    dmax[2] = ground_level + height * (1.0 + padding.top)
    size = wind.cell_size
    cells = tuple(int(max(1, round((dmax[i] - dmin[i]) / size))) for i in range(3))

    box_lo, box_hi = lo.copy(), hi.copy()
    for axis in (0, 1):
        for sign in (-1, 1):
            extra = (1.0 + 2.0 * max(sign * d[axis], 0.0)) * height
            if sign < 0:
                box_lo[axis] = max(dmin[axis], lo[axis] - extra)
            else:
                box_hi[axis] = min(dmax[axis], hi[axis] + extra)
    box_lo[2] = dmin[2] - size
    box_hi[2] = min(dmax[2], ground_level + 2.0 * height)

    # Near box: the objects plus nearDistance, down through the ground, so the bare
    # ground's faces (the blockMesh floor) next to them get the near cell size too.
    near = None
    if wind.near_level > 0:
        obj_lo, obj_hi = (np.asarray(b, dtype=float) for b in objects_box)
        reach = float(wind.near_distance)
        near_lo = np.maximum(obj_lo - reach, dmin)
        near_hi = np.minimum(obj_hi + reach, dmax)
        near_lo[2] = dmin[2] - size
        near = (near_lo, near_hi)
    return Domain(dmin, dmax, cells, patches, (box_lo, box_hi), near)  # type: ignore[arg-type]


def write_block_mesh(block_mesh_dict: Path, domain: Domain) -> None:
    """The box, its cell counts and its patches into ``system/blockMeshDict``."""
    block = FoamFile(block_mesh_dict)
    with block:  # one write for all edits
        for i, axis in enumerate("xyz"):
            block["backgroundMesh", f"{axis}Min"] = domain.domain_min[i]
            block["backgroundMesh", f"{axis}Max"] = domain.domain_max[i]
            block["backgroundMesh", f"{axis}Cells"] = domain.cells[i]
        boundary = [
            (name, {"type": "patch", "faces": loops})
            for name, loops in domain.patches.items()
            if loops
        ]
        boundary.append(("ground", {"type": "wall", "faces": [[0, 3, 2, 1]]}))
        boundary.append(("top", {"type": "patch", "faces": [[4, 5, 6, 7]]}))
        block["boundary"] = boundary
