"""Shared set-ups for the wind tests: tiny closed scenes and wind settings."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pyvista as pv

from coupler.case.scenes import Shape, box, ground, mesh_object
from coupler.config import Wind
from coupler.wind.case import WindCase
from coupler.wind.domain import Padding
from tests.helpers.meshes import write_binary_stl

# The cube scene (Oikawa / Tominaga) at test size: 3 m/s at 1 m, z0 = 0.2 mm.
CUBE_WIND = Wind(
    speed=3.0,
    reference_height=1.0,
    roughness=0.0002,
    cell_size=0.5,
    surface_level=(2, 3),
    iterations=50,
)
CUBE_PADDING = Padding(upstream=2, downstream=4, sides=1.5, top=2)
CUBE_SCENE = ((-1.0, -1.0, -0.5), (2.0, 1.0, 1.0))  # slab bbox, cube top at z = 1


def write_stl(path: Path, shapes: list[Shape], mesh_size: float) -> Path:
    """Closed union of ``shapes`` (gmsh) as a binary STL."""
    return write_binary_stl(path, mesh_object(shapes, mesh_size))


def cube_stl(path: Path) -> Path:
    """A 1 m cube centred at the origin on a 3 m x 2 m ground slab (top at z = 0)."""
    return write_stl(
        path, ground(-1, -1, 2, 1, thickness=0.5) + [box(-0.5, -0.5, 0.5, 0.5, 1.0)], 0.2
    )


def cube_case(case_dir: Path, np: int = 1, **wind: object) -> WindCase:
    """A prepared (blockMesh done) WindCase for the test cube."""
    wc = WindCase(case_dir, replace(CUBE_WIND, **wind), np=np)
    wc.padding = CUBE_PADDING
    wc.prepare(*CUBE_SCENE)
    return wc


def cell_fields(grid: pv.DataSet, u: np.ndarray, k: np.ndarray) -> pv.MultiBlock:
    """``grid`` with cell fields U and k (and C, the cell centres) as OpenFOAM's VTK reader
    gives a time directory: an internalMesh block and no boundary patches."""
    grid = grid.cast_to_unstructured_grid() if not isinstance(grid, pv.UnstructuredGrid) else grid
    grid = grid.copy()
    if "C" not in grid.cell_data:
        grid.cell_data["C"] = np.asarray(grid.cell_centers().points, dtype=np.float64)
    grid.cell_data["U"] = u
    grid.cell_data["k"] = k
    return pv.MultiBlock({"internalMesh": grid, "boundary": pv.MultiBlock()})
