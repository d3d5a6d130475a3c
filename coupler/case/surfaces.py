"""Load object surfaces (STL/OBJ) and check that they bound a solid.

A level set needs a closed, manifold surface that does not intersect itself: every edge shared
by exactly two triangles, and no triangle crossing another (two overlapping solids exported
into one file are closed and manifold, but their overlap is inside twice).

Usage::

    points, triangles = load_closed_surface(Path("case/constant/triSurface/houses.stl"))
    crossing = self_intersections(points, triangles)   # (K, 3, 3) corners, empty if clean
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pyvista as pv
from pymeshfix import PyTMesh

from coupler.case.layout import SURFACE_NAME, TRI_SURFACE_DIR

# The coupler's own CFD surface (SURFACE_NAME), meshed adaptively by volumeToMesh from one
# level set: its triangles may cross by a fraction of a voxel where adaptivity merges faces,
# which snappyHexMesh tolerates. It is not an input, so it is not checked for
# self-intersections unless asked.
GENERATED_SURFACE = SURFACE_NAME


class SurfaceError(ValueError):
    """A surface file is missing, unreadable, empty or not closed."""


# Crossings shallower than this fraction of the surface's bounding-box diagonal are
# rounding, not geometry: float32 STL coordinates (7 digits) of triangles that lie side by
# side in one plane make MeshFix's exact predicates see overlaps of 1e-18 m.
CROSSING_DEPTH = 1e-6


def self_intersections(
    points: np.ndarray, triangles: np.ndarray, depth: float | None = None
) -> np.ndarray:
    """Corners (K, 3, 3) of the triangles that cross another triangle of the same surface
    deeper than ``depth`` [m] (default ``CROSSING_DEPTH`` × the bounding-box diagonal).

    Triangles that only share an edge or a vertex, or lie side by side in one plane, do not
    count. ``triangles`` must form a manifold surface (every edge shared by at most two
    triangles). MeshFix's octree search (pymeshfix, about 1.5 s for 100k triangles on one
    core) finds the candidates; each candidate pair's depth is its minimum translation
    distance (:func:`crossing_depths`). Usage::

        if len(self_intersections(points, triangles)):
            ...
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    if depth is None:
        depth = CROSSING_DEPTH * float(np.linalg.norm(np.ptp(points, axis=0)))
    mesh = PyTMesh()
    mesh.set_quiet(True)
    mesh.load_array(points, np.ascontiguousarray(triangles, dtype=np.int32))
    found = mesh.select_intersecting_triangles(justproper=True)
    count = len(found)
    if count == 0:
        return np.zeros((0, 3, 3))
    # pymeshfix 0.18 returns a (count, 3) array whose first `count` flat entries are the
    # indices of the crossing triangles in its own triangle order (the rest is unset).
    ids = np.asarray(found).ravel()[:count].astype(np.int64)
    corners = mesh.return_points()
    faces = mesh.return_faces()
    if ids.min() < 0 or ids.max() >= len(faces):  # another pymeshfix layout: count only
        return np.full((count, 3, 3), np.nan)
    tris = corners[faces[ids]]
    first, second = _touching_pairs(tris, depth)
    deep = crossing_depths(tris[first], tris[second], depth) > depth
    keep = np.unique(np.concatenate([first[deep], second[deep]]))
    return tris[keep]


def _touching_pairs(tris: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of the triangles ``tris`` (K, 3, 3) whose boxes (grown by
    ``pad``) overlap; in row blocks to bound the memory of the K x K test."""
    lo, hi = tris.min(axis=1) - pad, tris.max(axis=1) + pad
    first, second = [], []
    block = max(1, 4_000_000 // max(len(tris), 1))
    for start in range(0, len(tris), block):
        rows = slice(start, start + block)
        hit = np.all((lo[rows, None] <= hi[None]) & (hi[rows, None] >= lo[None]), axis=2)
        i, j = np.nonzero(hit)
        i += start
        first.append(i[i < j])
        second.append(j[i < j])
    return np.concatenate(first), np.concatenate(second)


def crossing_depths(a: np.ndarray, b: np.ndarray, coplanar: float) -> np.ndarray:
    """How deep each triangle of ``a`` (P, 3, 3) crosses the one of ``b``: the shortest
    translation that separates them (0 if they only touch), by the separating-axis test.

    Axes: both normals, the nine edge x edge directions and each triangle's in-plane edge
    normals. Two flat triangles in one plane (every corner within ``coplanar`` of the other's
    plane) are separated by any shift along the normal; for them the depth is that of their
    overlap within the plane instead, so a surface folded flat onto itself still counts.
    """
    if len(a) == 0:
        return np.zeros(0)
    ea = np.roll(a, -1, axis=1) - a  # (P, 3 edges, 3)
    eb = np.roll(b, -1, axis=1) - b
    na = _unit(np.cross(ea[:, 0], ea[:, 1]))
    nb = _unit(np.cross(eb[:, 0], eb[:, 1]))
    edge_cross = np.cross(ea[:, :, None], eb[:, None, :]).reshape(len(a), 9, 3)
    in_plane_a = np.cross(na[:, None], ea)
    in_plane_b = np.cross(nb[:, None], eb)
    axes = np.concatenate([na[:, None], nb[:, None], edge_cross, in_plane_a, in_plane_b], axis=1)
    depth3 = _min_overlap(a, b, axes)
    dist_b = np.abs(np.einsum("pvk,pk->pv", b - a[:, :1], na)).max(axis=1)
    dist_a = np.abs(np.einsum("pvk,pk->pv", a - b[:, :1], nb)).max(axis=1)
    flat = (dist_a <= coplanar) & (dist_b <= coplanar)
    if flat.any():
        plane = np.concatenate([in_plane_a[flat], np.cross(na[flat, None], eb[flat])], axis=1)
        depth3[flat] = np.maximum(depth3[flat], _min_overlap(a[flat], b[flat], plane))
    return depth3


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


def _min_overlap(a: np.ndarray, b: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Per pair, the shortest shift (>= 0) along one of the ``axes`` (P, n, 3) that separates
    the two triangles' projections; an axis of zero length (parallel edges) is skipped."""
    length = np.linalg.norm(axes, axis=-1)
    scale = np.max(length, axis=1, keepdims=True)
    valid = length > 1e-12 * np.where(scale > 0, scale, 1.0)
    unit = np.divide(axes, length[..., None], out=np.zeros_like(axes), where=valid[..., None])
    pa = np.einsum("pvk,pnk->pnv", a, unit)
    pb = np.einsum("pvk,pnk->pnv", b, unit)
    # The shorter of the two shifts along the axis that take one projection clear of the other.
    overlap = np.minimum(pa.max(axis=2) - pb.min(axis=2), pb.max(axis=2) - pa.min(axis=2))
    overlap = np.where(valid, overlap, np.inf)
    return np.clip(overlap.min(axis=1), 0.0, None)


def load_closed_surface(
    path: Path, *, check_self_intersection: bool | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) float64 and triangles (M, 3) int32 of a closed surface file.

    Raises SurfaceError naming the file and the defect (open edges, non-manifold edges,
    triangles crossing each other, …) and how to fix it. ``check_self_intersection`` defaults
    to True for every file but the coupler's own ``snowSurface.stl``.
    """
    path = Path(path)
    if not path.is_file():
        raise SurfaceError(f"{path}: no such surface file. Put it in {TRI_SURFACE_DIR}/")
    if path.suffix.lower() == ".stl":
        check_binary_stl(path)
    try:
        with warnings.catch_warnings(), pv.vtk_verbosity("off"):
            warnings.simplefilter("error")  # pyvista reports VTK reader failures as warnings
            mesh = pv.read(path)
    except Exception as error:
        raise SurfaceError(f"{path}: cannot read it as a surface mesh ({error})") from error
    if not isinstance(mesh, pv.PolyData) or mesh.n_cells == 0:
        raise SurfaceError(f"{path}: the file holds no triangles")
    raw = np.asarray(mesh.points, dtype=np.float64)
    if not np.isfinite(raw).all():
        bad = int((~np.isfinite(raw).all(axis=1)).sum())
        raise SurfaceError(
            f"{path}: {bad} of {len(raw)} points have NaN or infinite coordinates. The "
            "exporter wrote invalid numbers: repair the model (e.g. MeshLab's 'Remove "
            "Duplicate/Unreferenced Vertices', Blender's Merge by Distance) and export again"
        )
    if check_self_intersection is None:
        check_self_intersection = path.name != GENERATED_SURFACE
    mesh = mesh.triangulate().clean(tolerance=0.0)
    points = np.asarray(mesh.points, dtype=np.float64)
    faces = mesh.faces.reshape(-1, 4)[:, 1:].astype(np.int32)
    if check_self_intersection:  # an input: its defects are the user's to fix
        check_triangles(path, points, faces)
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
    if check_self_intersection:
        crossing = self_intersections(points, faces)
        if len(crossing):
            raise SurfaceError(
                f"{path}: the surface intersects itself ({len(crossing)} of {len(faces)} "
                f"triangles cross another triangle{_where(crossing)}), so it does not bound one "
                "solid. Overlapping parts exported into one file do this: join them with a "
                "boolean union (Blender: Boolean modifier, Union; FreeCAD or OpenSCAD: union) "
                "and export again, or give each part its own file and its own entry in "
                "snowProperties objects { }"
            )
    return points, faces


STL_HEADER = 84  # 80-byte header and the uint32 triangle count
STL_RECORD = 50  # normal, three corners (float32 each) and a uint16 attribute


def check_binary_stl(path: Path) -> None:
    """A binary STL must hold as many triangles as its header says (a shorter file was cut
    off by an interrupted copy or download) and only finite corners (VTK's reader fails on
    others with a pipeline error that names no triangle). ASCII STL is left to the reader."""
    data = path.read_bytes()
    count = int(np.frombuffer(data[80:84], dtype="<u4")[0]) if len(data) >= STL_HEADER else -1
    expected = STL_HEADER + STL_RECORD * count
    if len(data) != expected and data.lstrip()[:5].lower() == b"solid":
        return  # ASCII
    if len(data) < expected or count < 0:
        raise SurfaceError(
            f"{path}: truncated binary STL: {len(data)} bytes where its header announces "
            f"{max(count, 0)} triangles ({max(expected, STL_HEADER)} bytes). The file was cut "
            "off: copy or export it again"
        )
    record = np.dtype([("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attr", "<u2")])
    corners = np.frombuffer(data, dtype=record, count=count, offset=STL_HEADER)["corners"]
    bad = ~np.isfinite(corners).all(axis=(1, 2))
    if bad.any():
        raise SurfaceError(
            f"{path}: {int(bad.sum())} of {count} triangles have NaN or infinite coordinates "
            f"(the first is triangle {int(np.flatnonzero(bad)[0])}). The exporter wrote "
            "invalid numbers: repair the model (e.g. MeshLab's 'Remove Duplicate/Unreferenced "
            "Vertices', Blender's Merge by Distance) and export again"
        )


def check_triangles(path: Path, points: np.ndarray, faces: np.ndarray) -> None:
    """Refuse zero-area and repeated triangles of an input surface (after merging equal
    points): neither bounds a volume, and a level set built from them is undefined there."""
    diag = float(np.linalg.norm(np.ptp(points, axis=0))) if len(points) else 0.0
    corners = points[faces]
    area = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    longest = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    height = np.divide(2.0 * area, longest, out=np.zeros_like(area), where=longest > 0)
    flat = height <= CROSSING_DEPTH * diag  # below that, rounding, as for crossings
    if flat.any():
        raise SurfaceError(
            f"{path}: {int(flat.sum())} of {len(faces)} triangles have zero area"
            f"{_where(corners[flat])}. "
            "Remove them (MeshLab: 'Remove Zero Area Faces'; Blender: Merge by Distance, then "
            "Degenerate Dissolve) and export again"
        )
    _, first, counts = np.unique(
        np.sort(faces, axis=1), axis=0, return_index=True, return_counts=True
    )
    if np.any(counts > 1):
        repeated = int((counts - 1).sum())
        raise SurfaceError(
            f"{path}: {repeated} duplicate triangles (the same three corners twice)"
            f"{_where(corners[first[counts > 1]])}. Remove them (MeshLab: 'Remove Duplicate "
            "Faces') and export again"
        )


def _where(corners: np.ndarray) -> str:
    """' between (x y z) and (x y z)': the box around the crossing triangles, if known."""
    if not np.isfinite(corners).all():
        return ""
    lo = corners.reshape(-1, 3).min(axis=0)
    hi = corners.reshape(-1, 3).max(axis=0)
    return " between ({:.4g} {:.4g} {:.4g}) and ({:.4g} {:.4g} {:.4g})".format(*lo, *hi)
