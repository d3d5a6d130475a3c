"""The sampler reproduces a linear field written as an OpenFOAM field to round-off.

U = a + B x and k = c + g·x are written on the cell centroids (and boundary face centres)
with foamlib. The sampler's least-squares cell-to-point step is exact for linear fields on
any mesh, and so are the cells' shape functions, so every fluid grid node must come out
at a + B x_node to float32 round-off. VTK's plain cell_data_to_point_data is not exact at
the boundary: the test also shows that it would fail, so the check has teeth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from foamlib import FoamFieldFile

from coupler.wind.case import WindCase
from coupler.wind.foam_run import run_app
from coupler.wind.sample import read_foam_time, read_wind_vti, sample_wind, write_wind_vti
from tests.helpers.wind import CUBE_WIND, cube_case, cube_stl

A = np.array([1.0, -2.0, 0.5])
B = np.array([[0.3, -0.2, 0.1], [0.05, 0.4, -0.3], [-0.1, 0.2, 0.25]])
C0, G = 2.0, np.array([0.1, -0.2, 0.3])


def linear_u(x: np.ndarray) -> np.ndarray:
    return A + x @ B.T


def linear_k(x: np.ndarray) -> np.ndarray:
    return C0 + x @ G


def write_linear_fields(time_dir: Path) -> None:
    """U and k linear in the OpenFOAM centroids C (internal and boundary)."""
    centres = FoamFieldFile(time_dir / "C")
    internal = np.asarray(centres.internal_field, dtype=float)
    faces = {
        name: np.asarray(centres.boundary_field[name]["value"]) for name in centres.boundary_field
    }
    for name, cls, dims, fn in (
        ("U", "volVectorField", [0, 1, -1, 0, 0, 0, 0], linear_u),
        ("k", "volScalarField", [0, 2, -2, 0, 0, 0, 0], linear_k),
    ):
        path = time_dir / name
        path.unlink(missing_ok=True)
        with FoamFieldFile(path) as f:
            f["FoamFile"] = {"version": 2.0, "format": "ascii", "class": cls, "object": name}
            f.dimensions = dims
            f.internal_field = fn(internal)
            f.boundary_field = {
                patch: {"type": "calculated", "value": fn(value)} for patch, value in faces.items()
            }


def grid_nodes(origin, spacing, shape) -> np.ndarray:
    i, j, k = np.meshgrid(*[np.arange(n) for n in shape], indexing="ij")
    return np.asarray(origin) + spacing * np.stack([i, j, k], axis=-1)


def check_linear(
    case: Path, time: str, lo, hi, spacing: float, corners=None, cell: float = 0.0
) -> pv.ImageData:
    """Linear U and k come out exact at every fluid node but those in cells (of size
    ``cell``) at the fluid's convex corners, where ``corners(nodes)`` is True: a point there
    (on the CFD box's edges, or where a wall meets the ground) has all its samples on one
    side, the exact value lies outside their range, and the limiter clamps it to that range.
    Clamped to samples at most a cell diagonal away, it is off by at most the field's change
    over that diagonal."""
    origin = np.asarray(lo) + 1e-3
    shape = tuple(int(n) for n in np.floor((np.asarray(hi) - origin) / spacing) + 1)
    wind = sample_wind(case, time, tuple(origin), spacing, shape, mass_consistent=False)
    nodes = grid_nodes(origin, spacing, shape)
    inside = wind.fluid_mask.astype(bool)
    assert inside.mean() > 0.8
    fluid = inside
    if corners is not None:
        near = corners(nodes) & inside
        assert 0 < near.sum() < 0.5 * inside.sum()
        reach = np.sqrt(3.0) * cell
        err_k = np.abs(wind.k[near] - linear_k(nodes[near])).max()
        err_u = np.linalg.norm(wind.velocity[near] - linear_u(nodes[near]), axis=-1).max()
        assert err_k <= np.linalg.norm(G) * reach, err_k
        assert err_u <= np.linalg.norm(B, 2) * reach, err_u
        fluid = inside & ~near
    scale = np.abs(linear_u(nodes[fluid])).max()
    err_u = np.abs(wind.velocity[fluid] - linear_u(nodes[fluid])).max()
    err_k = np.abs(wind.k[fluid] - linear_k(nodes[fluid])).max()
    assert err_u < 2e-6 * scale, err_u  # float32 output: ~6e-8 relative
    assert err_k < 2e-6 * np.abs(linear_k(nodes[fluid])).max(), err_k
    assert np.all(wind.velocity[~inside] == 0.0) and np.all(wind.k[~inside] == 0.0)
    return wind


def near_box_edges(lo, hi, cell: float):
    """Nodes within ``cell`` of two faces of the box (lo, hi): its convex edges."""

    def corners(nodes: np.ndarray) -> np.ndarray:
        near_face = (nodes < np.asarray(lo) + cell) | (nodes > np.asarray(hi) - cell)
        return near_face.sum(axis=-1) >= 2

    return corners


def naive_error(case: Path, time: str, lo, hi, spacing: float) -> float:
    """What VTK's cell_data_to_point_data (unweighted mean of cells) would give."""
    mesh = read_foam_time(case, time)["internalMesh"]
    mesh = mesh.cell_data_to_point_data()
    grid = pv.ImageData(
        dimensions=tuple(int(n) for n in np.floor((np.asarray(hi) - lo - 1e-3) / spacing) + 1),
        spacing=(spacing,) * 3,
        origin=tuple(np.asarray(lo) + 1e-3),
    )
    out = grid.sample(mesh, locator="cell_tree")
    ok = np.asarray(out["vtkValidPointMask"]).astype(bool)
    return float(np.abs(np.asarray(out["U"])[ok] - linear_u(np.asarray(out.points)[ok])).max())


@pytest.mark.cfd
def test_linear_field_on_block_mesh(tmp_path):
    wc = WindCase(tmp_path, CUBE_WIND)
    wc.prepare((0.0, 0.0, -0.5), (3.0, 2.0, 0.5))  # blockMesh only
    (tmp_path / "1").mkdir()
    run_app(tmp_path, "postProcess", ["-func", "writeCellCentres", "-time", "1"])
    write_linear_fields(tmp_path / "1")
    lo, hi = wc.domain_min, wc.domain_max
    check_linear(tmp_path, "1", lo, hi, 0.13, near_box_edges(lo, hi, 0.5), 0.5)
    # Averaging cell values onto points is off by half a cell's gradient at the walls.
    assert naive_error(tmp_path, "1", wc.domain_min, wc.domain_max, 0.13) > 1e-2


@pytest.mark.cfd
def test_linear_field_on_snapped_mesh_and_vti_round_trip(tmp_path):
    # A snappy mesh: refinement interfaces (polyhedra) and snapped cells around the cube.
    wc = cube_case(tmp_path / "case", iterations=2)
    wc.solve(cube_stl(tmp_path / "cube.stl"), 0)
    time_dir = tmp_path / "case" / "1"
    write_linear_fields(time_dir)
    mesh = read_foam_time(tmp_path / "case", "1")["internalMesh"]
    assert np.any(mesh.celltypes == pv.CellType.POLYHEDRON)
    lo = np.array([-1.5, -1.2, wc.domain_min[2]])
    hi = np.array([2.5, 1.2, 1.6])
    # The fluid's convex corners: where the cube's walls meet the ground (z = ground top).
    # Cells there are up to twice the surface cell (snappy's level transition at the ground).
    cell = 2 * CUBE_WIND.surface_cell_size

    def base(nodes: np.ndarray) -> np.ndarray:
        side = np.abs(nodes[..., :2]).max(axis=-1)
        return (nodes[..., 2] < wc.domain_min[2] + cell) & (np.abs(side - 0.5) < cell)

    wind = check_linear(tmp_path / "case", "1", lo, hi, 0.07, base, cell)
    # The cube's inside is solid: masked out and zero.
    centre = np.round((np.array([0.0, 0.0, 0.5]) - (lo + 1e-3)) / 0.07).astype(int)
    assert wind.fluid_mask[tuple(centre)] == 0
    assert np.all(wind.velocity[tuple(centre)] == 0.0)

    path = tmp_path / "out" / "wind.vti"
    write_wind_vti(wind, path)
    back = read_wind_vti(path)
    assert not list(path.parent.glob(".*tmp*"))  # written atomically, nothing left over
    np.testing.assert_array_equal(back.velocity, wind.velocity)
    np.testing.assert_array_equal(back.k, wind.k)
    np.testing.assert_array_equal(back.fluid_mask, wind.fluid_mask)
    assert back.origin == pytest.approx(wind.origin) and back.spacing == wind.spacing
