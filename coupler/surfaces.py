"""Load object surfaces (STL/OBJ) and check that they bound a solid.

A level set needs a closed, manifold surface: every edge shared by exactly two triangles.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pyvista as pv

TRI_SURFACE_DIR = Path("constant") / "triSurface"


class SurfaceError(ValueError):
    """A surface file is missing, unreadable, empty or not closed."""


def load_closed_surface(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) float64 and triangles (M, 3) int32 of a closed surface file.

    Raises SurfaceError naming the file and the defect (open edges, non-manifold edges, …).
    """
    path = Path(path)
    if not path.is_file():
        raise SurfaceError(f"{path}: no such surface file. Put it in {TRI_SURFACE_DIR}/")
    try:
        with warnings.catch_warnings(), pv.vtk_verbosity("off"):
            warnings.simplefilter("error")  # pyvista reports VTK reader failures as warnings
            mesh = pv.read(path)
    except Exception as error:
        raise SurfaceError(f"{path}: cannot read it as a surface mesh ({error})") from error
    if not isinstance(mesh, pv.PolyData) or mesh.n_cells == 0:
        raise SurfaceError(f"{path}: the file holds no triangles")
    mesh = mesh.triangulate().clean(tolerance=0.0)
    points = np.asarray(mesh.points, dtype=np.float64)
    if not np.isfinite(points).all():
        raise SurfaceError(f"{path}: has NaN or infinite coordinates")
    faces = mesh.faces.reshape(-1, 4)[:, 1:].astype(np.int32)
    faces = faces[
        (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    ]
    if len(faces) == 0:
        raise SurfaceError(f"{path}: every triangle is degenerate")
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    open_edges = int((counts == 1).sum())
    nonmanifold = int((counts > 2).sum())
    if open_edges or nonmanifold:
        raise SurfaceError(
            f"{path}: not a closed surface ({open_edges} open edges, {nonmanifold} edges shared by "
            "more than two triangles). Close the holes (e.g. Blender's 3D-Print toolbox, "
            "MeshLab's 'Close Holes') and export again"
        )
    return points, faces
