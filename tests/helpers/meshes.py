"""Closed numpy meshes for the snow_core tests (no gmsh): a box and an icosphere; and
meshes written as binary STL, as a CAD export would."""

from pathlib import Path

import meshio
import numpy as np
import pytest


def box(lo, hi):
    """Axis-aligned box as (points (8,3), triangles (12,3) int32)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    points = np.array([[(lo, hi)[(i >> a) & 1][a] for a in range(3)] for i in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    triangles = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return points, np.array(triangles, dtype=np.int32)


def icosphere(centre, radius, subdivisions=3):
    """Sphere as a subdivided icosahedron: (points (N,3), triangles (M,3) int32)."""
    t = (1 + 5**0.5) / 2
    verts = [
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
        (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
        (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
        (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    verts = [np.array(v, float) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        cache: dict = {}

        def mid(a, b, cache=cache):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    points = np.array(verts) * radius + np.asarray(centre, float)
    return points, np.array(faces, dtype=np.int32)


def write_binary_stl(path: Path, *parts: tuple[np.ndarray, np.ndarray]) -> Path:
    """(points, triangles) parts as separate shells of one binary STL (float32 coordinates,
    as an export of unjoined CAD parts)."""
    points, triangles, offset = [], [], 0
    for p, t in parts:
        points.append(np.asarray(p))
        triangles.append(np.asarray(t) + offset)
        offset += len(p)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh = meshio.Mesh(np.vstack(points), [("triangle", np.vstack(triangles))])
    meshio.write(path, mesh, file_format="stl", binary=True)
    return path


def surface_refusal(path: Path) -> str:
    """The message with which the surface loader refuses ``path`` (fails if it accepts)."""
    from coupler.case.surfaces import SurfaceError, load_closed_surface

    with pytest.raises(SurfaceError) as error:
        load_closed_surface(path)
    return str(error.value)
