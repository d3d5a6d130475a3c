"""Sample an OpenFOAM wind onto a Cartesian grid for snow_core, and write it as ``wind.vti``.

The solver's U and k live at cell centroids. They are first carried to the mesh points by a
weighted least-squares *linear* fit per point over the centroids of the cells around it and
the centres of the boundary faces on it (with their boundary values: U = 0 on the walls).
A linear fit reproduces any linear field exactly, on any mesh: VTK's
``cell_data_to_point_data`` (a plain average of the surrounding cells) does so only at
interior points of a uniform grid, and is off by half a cell's gradient on every boundary
and refinement interface. The point values are then interpolated to the grid nodes by the
cells' own shape functions (``ImageData.sample`` with the fast ``cell_tree`` locator):
trilinear on hexahedra, mean-value coordinates on snappy's polyhedra, which are linear-exact
too. So a linear field comes through to round-off, and smooth fields to second order.

Interpolated values of a finite-volume field are not divergence-free, least of all in the
wall-adjacent cells and where refinement levels meet; the sampled wind is therefore made
mass-consistent last (:mod:`coupler.wind.mass_consistent`).

Usage::

    from coupler.wind.sample import sample_wind, write_wind_vti

    wind = sample_wind(Path("mycase"), "1", origin=(-5, -5, 0), spacing=0.1, shape=(100, 100, 30))
    wind.velocity.shape   # (100, 100, 30, 3) float32; zero where fluid_mask == 0
    write_wind_vti(wind, Path("mycase/snow/stage_0000/wind.vti"))
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv

from coupler.case.layout import FOAM_MARKER
from coupler.errors import RunError
from coupler.output.files import write_mesh
from coupler.wind.mass_consistent import GROUND, make_mass_consistent

log = logging.getLogger("snowdrift")


@dataclass
class SampledWind:
    """Wind on the grid nodes ``origin + spacing * (i, j, k)``; arrays indexed [i, j, k]."""

    velocity: np.ndarray  # float32 (nx, ny, nz, 3) [m/s]; 0 outside the fluid
    k: np.ndarray  # float32 (nx, ny, nz) turbulent kinetic energy [m²/s²]; 0 outside
    fluid_mask: np.ndarray  # uint8 (nx, ny, nz): 1 inside the CFD mesh, 0 in solids / outside
    origin: tuple[float, float, float]
    spacing: tuple[float, float, float]

    @property
    def shape(self) -> tuple[int, int, int]:
        nx, ny, nz = self.fluid_mask.shape
        return (nx, ny, nz)


def foam_reader(case_dir: Path, time: str) -> pv.POpenFOAMReader:
    """A reader of ``case_dir/case.foam`` at ``time``, in double precision, cell data as
    written (no point interpolation), every array off: callers enable what they read."""
    marker = Path(case_dir) / FOAM_MARKER
    marker.touch()
    reader = pv.POpenFOAMReader(str(marker))
    reader.reader.SetUse64BitFloats(True)  # keep the mesh in double precision
    if float(time) not in [float(t) for t in reader.time_values]:
        raise FileNotFoundError(f"{case_dir}: no time {time} (have {reader.time_values})")
    reader.set_active_time_value(float(time))
    reader.cell_to_point_creation = False  # we interpolate ourselves, see module docstring
    reader.disable_all_cell_arrays()
    reader.disable_all_patch_arrays()
    return reader


def read_foam_time(case_dir: Path, time: str) -> pv.MultiBlock:
    """Internal mesh and patches of one time of ``case_dir/case.foam`` with U, k and C."""
    reader = foam_reader(case_dir, time)
    for name in ("U", "k", "C"):
        if name not in reader.cell_array_names:
            raise FileNotFoundError(f"{case_dir}/{time}: no field {name}")
        reader.enable_cell_array(name)
    for name in reader.patch_array_names:
        if name == "internalMesh" or name.startswith("patch/"):
            reader.enable_patch_array(name)
    return reader.read()


def _point_ids(points: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index into ``points`` of each row of ``query`` (same coordinates, bit for bit)."""
    both = np.ascontiguousarray(np.concatenate([points, query]), dtype=np.float64)
    keys = both.view(np.dtype((np.void, 24))).ravel()
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    ids = first[inverse.ravel()[len(points) :]]
    if np.any(ids >= len(points)):
        raise ValueError("a boundary point is not a point of the internal mesh")
    return ids


def cell_to_point_linear(data: pv.MultiBlock, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Point values of cell fields ``names`` by a least-squares linear fit per mesh point.

    Samples are the centroids (field ``C``) of the cells sharing the point and the centres
    of the boundary faces sharing it, weighted by 1/distance. Exact for linear fields. A
    point whose samples do not span 3D (cannot happen on a valid mesh, guarded anyway) gets
    the weighted mean.
    """
    mesh = data["internalMesh"]
    points = np.asarray(mesh.points, dtype=np.float64)
    counts = np.diff(mesh.cell_offsets)
    pid = [np.asarray(mesh.cell_connectivity, dtype=np.int64)]
    centre = [np.repeat(np.asarray(mesh.cell_data["C"], dtype=np.float64), counts, axis=0)]
    values = {n: [np.repeat(_as2d(mesh.cell_data[n]), counts, axis=0)] for n in names}
    boundary = data["boundary"]
    for patch_name in boundary.keys():
        patch = boundary[patch_name]
        if patch is None or patch.n_cells == 0:
            continue
        ids = _point_ids(points, np.asarray(patch.points, dtype=np.float64))
        conn = ids[np.asarray(patch.face_connectivity, dtype=np.int64)]
        n_per_face = np.diff(patch.face_offsets)
        pid.append(conn)
        centre.append(np.repeat(np.asarray(patch.cell_data["C"], dtype=np.float64), n_per_face, 0))
        for n in names:
            values[n].append(np.repeat(_as2d(patch.cell_data[n]), n_per_face, axis=0))
    pid_all = np.concatenate(pid)
    d = np.concatenate(centre) - points[pid_all]
    dist = np.linalg.norm(d, axis=1)
    n_pts = len(points)
    # Scale offsets by each point's mean sample distance: keeps the 4x4 systems well
    # conditioned whatever the cell size.
    scale = np.bincount(pid_all, dist, n_pts) / np.maximum(np.bincount(pid_all, None, n_pts), 1)
    scale = np.where(scale > 0, scale, 1.0)
    ds = d / scale[pid_all, None]
    w = 1.0 / np.maximum(dist / scale[pid_all], 1e-12)
    basis = np.column_stack([np.ones(len(pid_all)), ds])  # (m, 4)
    normal = np.empty((n_pts, 4, 4))
    for a in range(4):
        for b in range(a, 4):
            normal[:, a, b] = normal[:, b, a] = np.bincount(
                pid_all, w * basis[:, a] * basis[:, b], n_pts
            )
    columns = np.concatenate([np.concatenate(values[n]) for n in names], axis=1)  # (m, c)
    rhs = np.empty((n_pts, 4, columns.shape[1]))
    for a in range(4):
        for c in range(columns.shape[1]):
            rhs[:, a, c] = np.bincount(pid_all, w * basis[:, a] * columns[:, c], n_pts)
    u, s, vt = np.linalg.svd(normal)
    good = s[:, -1] > 1e-9 * s[:, 0]
    inv_s = np.where(good[:, None], 1.0 / np.where(s > 0, s, 1.0), 0.0)
    solution = np.einsum("pji,pj,pkj,pkc->pic", vt, inv_s, u, rhs)
    fitted = solution[:, 0, :]
    mean = rhs[:, 0, :] / np.where(normal[:, 0, 0] > 0, normal[:, 0, 0], 1.0)[:, None]
    fitted[~good] = mean[~good]
    # Limiter: a least-squares plane through samples on both sides of a steep gradient (k
    # near a wall) can overshoot them at the point, even below zero. Clamped to the range of
    # its own samples a point value stays bounded (k >= 0 if every sample is), and a linear
    # field, whose point value lies inside its samples' range, is untouched.
    lo, hi = _sample_range(pid_all, columns, n_pts)
    np.clip(fitted, lo, hi, out=fitted)
    out: dict[str, np.ndarray] = {}
    start = 0
    for n in names:
        width = values[n][0].shape[1]
        block = fitted[:, start : start + width]
        out[n] = block[:, 0] if width == 1 else block
        start += width
    return out


def _sample_range(pid: np.ndarray, columns: np.ndarray, n_pts: int) -> tuple[np.ndarray, ...]:
    """Per point (n_pts, c) minimum and maximum of the sample ``columns`` (m, c) whose point
    is ``pid`` (m,); +-inf (no bound) at a point without samples."""
    order = np.argsort(pid, kind="stable")
    sorted_pid = pid[order]
    starts = np.flatnonzero(np.r_[True, sorted_pid[1:] != sorted_pid[:-1]])
    owners = sorted_pid[starts]
    lo = np.full((n_pts, columns.shape[1]), -np.inf)
    hi = np.full((n_pts, columns.shape[1]), np.inf)
    lo[owners] = np.minimum.reduceat(columns[order], starts, axis=0)
    hi[owners] = np.maximum.reduceat(columns[order], starts, axis=0)
    return lo, hi


def check_cell_fields(data: pv.MultiBlock, where: str) -> None:
    """Raise RunError if the solver's U or k is NaN/infinite, or k negative, in any cell.

    A diverged or broken solve must stop the run with its place named, not reach the core.
    ``where`` names the time directory (e.g. ``case/3``)."""
    mesh = data["internalMesh"]
    if mesh is None or mesh.n_cells == 0:
        raise RunError(
            f"{where}: the CFD mesh has no cells. The meshing or the solve failed without "
            "saying so: see the logs under the case's wind/stage_NNNN/"
        )
    # The cells, and the boundary faces: their values are samples of the point fit too.
    parts = [("cells", mesh)]
    boundary = data["boundary"] if "boundary" in data.keys() else None
    for patch in boundary.keys() if boundary is not None else []:
        if boundary[patch] is not None and boundary[patch].n_cells:
            parts.append((f"faces of patch {patch}", boundary[patch]))
    for name, (kind, part) in ((n, p) for n in ("U", "k") for p in parts):
        centres = np.asarray(part.cell_data["C"], dtype=np.float64)
        values = _as2d(part.cell_data[name])
        bad = ~np.isfinite(values).all(axis=1)
        problem = "NaN or infinite"
        if name == "k" and not bad.any():
            bad = values[:, 0] < 0.0
            problem = f"negative (minimum {values[:, 0].min():.3g} m²/s²)"
        if bad.any():
            first = centres[np.flatnonzero(bad)[0]]
            raise RunError(
                f"{where}/{name}: the CFD field is {problem} in {int(bad.sum())} of "
                f"{len(values)} {kind}, first at ({first[0]:.4g} {first[1]:.4g} {first[2]:.4g}). "
                "The solve diverged or was cut short: see the solver log under the case's "
                "wind/stage_NNNN/; a finer wind.cellSize or surfaceLevel there, or more "
                "wind.iterations, usually helps"
            )
    if not np.any(_as2d(mesh.cell_data["U"])):
        raise RunError(
            f"{where}/U: the CFD wind is zero in every cell: the solver wrote an empty field "
            "(it stopped or diverged without an error). See the solver log under the case's "
            "wind/stage_NNNN/ and run again; more wind.iterations or a coarser wind.cellSize "
            "help a solve that does not converge"
        )


def tetrahedralise_polyhedra(
    mesh: pv.UnstructuredGrid, point_values: dict[str, np.ndarray]
) -> pv.UnstructuredGrid:
    """``mesh`` with every polyhedron split into tetrahedra about its centroid, carrying
    ``point_values`` (the centroid takes the cell's own value).

    VTK interpolates inside a polyhedron with mean-value coordinates and finds the cell
    of a point with an inside test that misses near non-planar faces; measured on a snapped
    mesh, both leave errors of 1e-3 of a linear field. Tetrahedra interpolate linearly and
    exactly. Faces are fanned from their smallest point id, so the two cells sharing a face
    split it the same way and the tetrahedra stay conforming.
    """
    types = np.asarray(mesh.celltypes)
    poly = np.flatnonzero(types == pv.CellType.POLYHEDRON)
    points = np.asarray(mesh.points, dtype=np.float64)
    conn = np.asarray(mesh.cell_connectivity, dtype=np.int64)
    offsets = np.asarray(mesh.cell_offsets, dtype=np.int64)
    keep = np.flatnonzero(types != pv.CellType.POLYHEDRON)
    counts = np.diff(offsets)[keep]
    # Connectivity of the kept cells without a Python loop: a mask over the flat array.
    cell_of_entry = np.repeat(np.arange(len(types)), np.diff(offsets))
    take = np.flatnonzero(types[cell_of_entry] != pv.CellType.POLYHEDRON)
    kept_conn = conn[take]
    kept_cells = np.insert(kept_conn, np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    blocks = [kept_cells]
    cell_types = [types[keep]]
    values = {n: [np.asarray(v, dtype=np.float64)] for n, v in point_values.items()}
    if len(poly):
        loc_off = np.asarray(mesh.polyhedron_face_location_offsets, dtype=np.int64)
        loc_conn = np.asarray(mesh.polyhedron_face_location_connectivity, dtype=np.int64)
        face_off = np.asarray(mesh.polyhedron_face_offsets, dtype=np.int64)
        face_conn = np.asarray(mesh.polyhedron_face_connectivity, dtype=np.int64)
        n_faces = np.diff(loc_off)[poly]
        first = np.concatenate([[0], np.cumsum(n_faces)[:-1]])
        face_ids = loc_conn[np.repeat(loc_off[poly] - first, n_faces) + np.arange(n_faces.sum())]
        centre_of_face = np.repeat(len(points) + np.arange(len(poly)), n_faces)
        sizes = np.diff(face_off)[face_ids]
        tets = []
        for n in np.unique(sizes):
            group = np.flatnonzero(sizes == n)
            verts = face_conn[face_off[face_ids[group]][:, None] + np.arange(n)]
            start = np.argmin(verts, axis=1)
            verts = verts[np.arange(len(group))[:, None], (start[:, None] + np.arange(n)) % n]
            for i in range(1, n - 1):
                tets.append(
                    np.column_stack(
                        [verts[:, 0], verts[:, i], verts[:, i + 1], centre_of_face[group]]
                    )
                )
        tet = np.concatenate(tets)
        blocks.append(np.column_stack([np.full(len(tet), 4), tet]).ravel())
        cell_types.append(np.full(len(tet), pv.CellType.TETRA, dtype=np.uint8))
        centres = np.asarray(mesh.cell_data["C"], dtype=np.float64)[poly]
        points = np.concatenate([points, centres])
        for n in point_values:
            values[n].append(np.asarray(mesh.cell_data[n], dtype=np.float64)[poly])
    out = pv.UnstructuredGrid(
        np.concatenate(blocks), np.concatenate(cell_types).astype(np.uint8), points
    )
    for n, parts in values.items():
        out.point_data[n] = np.concatenate(parts)
    return out


def _as2d(array: np.ndarray) -> np.ndarray:
    a = np.asarray(array, dtype=np.float64)
    return a.reshape(len(a), -1)


def sample_wind(
    case_dir: Path,
    time: str,
    origin: tuple[float, float, float],
    spacing: float | tuple[float, float, float],
    shape: tuple[int, int, int],
    mass_consistent: bool = True,
) -> SampledWind:
    """U and k of time ``time`` of the OpenFOAM case ``case_dir`` on a Cartesian grid.

    Grid nodes are ``origin + spacing * (i, j, k)`` for ``0 <= i < shape[0]`` etc. Nodes
    outside the mesh (inside solids or outside the CFD box) get ``fluid_mask`` 0 and zero
    velocity and k (VTK's ``vtkValidPointMask``). With ``mass_consistent`` the interpolated
    velocity is then made divergence-free (:mod:`coupler.wind.mass_consistent`), with no flow
    through the ground when the grid reaches down to the CFD floor; without it, or on a grid
    one node thick (a plane), the interpolation is returned as it is (exact for linear
    fields).
    """
    spacing3 = (spacing,) * 3 if np.isscalar(spacing) else tuple(spacing)  # type: ignore[arg-type]
    spacing3 = tuple(float(s) for s in spacing3)
    origin3 = tuple(float(o) for o in origin)
    shape3 = tuple(int(n) for n in shape)
    data = read_foam_time(case_dir, time)
    check_cell_fields(data, f"{case_dir}/{time}")
    mesh = data["internalMesh"]
    point_values = cell_to_point_linear(data, ("U", "k"))
    probe_mesh = tetrahedralise_polyhedra(mesh, {n: point_values[n] for n in ("U", "k")})
    grid = pv.ImageData(dimensions=shape3, spacing=spacing3, origin=origin3)
    sampled = grid.sample(probe_mesh, locator="cell_tree", pass_cell_data=False)
    mask = np.asarray(sampled.point_data["vtkValidPointMask"]).astype(bool)
    velocity = np.asarray(sampled.point_data["U"], dtype=np.float64)
    k = np.asarray(sampled.point_data["k"], dtype=np.float64)
    velocity[~mask] = 0.0
    k[~mask] = 0.0
    wind = SampledWind(
        velocity=_ijk(velocity, shape3, np.float32),  # type: ignore[arg-type]
        k=_ijk(k, shape3, np.float32),  # type: ignore[arg-type]
        fluid_mask=_ijk(mask, shape3, np.uint8),  # type: ignore[arg-type]
        origin=origin3,  # type: ignore[arg-type]
        spacing=spacing3,  # type: ignore[arg-type]
    )
    if not mass_consistent or min(shape3) < 2:  # a plane of nodes has no divergence to take
        return wind
    on_floor = origin3[2] <= mesh.bounds[4] + 0.5 * spacing3[2]
    wind, report = make_mass_consistent(wind, GROUND if on_floor else frozenset())
    log.info(
        "wind %s/%s made mass-consistent: RMS divergence %.3g -> %.3g 1/s, largest change %.3g m/s",
        Path(case_dir).name,
        time,
        report.divergence_before,
        report.divergence_after,
        report.largest_change,
    )
    return wind


def to_image(sampled: SampledWind) -> pv.ImageData:
    """The sampled wind as VTK ImageData with point arrays U, k and fluid_mask."""
    grid = pv.ImageData(dimensions=sampled.shape, spacing=sampled.spacing, origin=sampled.origin)
    # [i, j, k] -> VTK's x-fastest order.
    grid.point_data["U"] = sampled.velocity.transpose(2, 1, 0, 3).reshape(-1, 3)
    grid.point_data["k"] = sampled.k.transpose(2, 1, 0).reshape(-1)
    grid.point_data["fluid_mask"] = sampled.fluid_mask.transpose(2, 1, 0).reshape(-1)
    return grid


def write_wind_vti(sampled: SampledWind, path: Path) -> None:
    """Write ``sampled`` as ``path`` (.vti), atomically (a killed run never leaves half a
    file). Usage: ``write_wind_vti(wind, stage / "wind.vti")``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_mesh(to_image(sampled), path)


def _ijk(array: np.ndarray, shape: tuple[int, int, int], dtype: type) -> np.ndarray:
    """VTK point order (x fastest) -> C-contiguous [i, j, k, ...] of ``dtype``."""
    nx, ny, nz = shape
    a = np.asarray(array).reshape(nz, ny, nx, -1).transpose(2, 1, 0, 3)
    if a.shape[3] == 1:
        a = a[..., 0]
    return np.ascontiguousarray(a, dtype=dtype)


def read_wind_vti(path: Path) -> SampledWind:
    """Read back a file written by :func:`write_wind_vti`."""
    grid = pv.read(path)
    shape = tuple(int(n) for n in grid.dimensions)
    return SampledWind(
        velocity=_ijk(grid.point_data["U"], shape, np.float32),  # type: ignore[arg-type]
        k=_ijk(grid.point_data["k"], shape, np.float32),  # type: ignore[arg-type]
        fluid_mask=_ijk(grid.point_data["fluid_mask"], shape, np.uint8),  # type: ignore[arg-type]
        origin=tuple(float(v) for v in grid.origin),  # type: ignore[arg-type]
        spacing=tuple(float(v) for v in grid.spacing),  # type: ignore[arg-type]
    )
