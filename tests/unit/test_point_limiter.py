"""The cell-to-point reconstruction stays within its samples, and a bad CFD field is named.

A least-squares plane fitted to a steep profile (k in a thin layer near a wall) overshoots
at the point: on an irregular tetrahedral mesh the unlimited fit of a positive k goes far
below zero. With the limiter every point value lies within the range of the samples it was
fitted to, so k >= 0 by construction, for velocity components too, while a linear field
at interior points (inside the hull of their samples) is still reproduced exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import coupler.wind.sample as ws
from coupler.errors import RunError
from tests.helpers.wind import cell_fields


def tet_mesh(seed: int = 3, n: int = 300) -> pv.UnstructuredGrid:
    rng = np.random.default_rng(seed)
    grid = pv.PolyData(rng.uniform(0.0, 1.0, (n, 3))).delaunay_3d()
    grid.cell_data["C"] = np.asarray(grid.cell_centers().points, dtype=np.float64)
    return grid


def sample_ranges(data: pv.MultiBlock, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Per point min and max of the cell values around it (no boundary patches here)."""
    mesh = data["internalMesh"]
    values = ws._as2d(mesh.cell_data[name])
    lo = np.full((mesh.n_points, values.shape[1]), np.inf)
    hi = np.full((mesh.n_points, values.shape[1]), -np.inf)
    conn = np.asarray(mesh.cell_connectivity)
    cell = np.repeat(np.arange(mesh.n_cells), np.diff(mesh.cell_offsets))
    np.minimum.at(lo, conn, values[cell])
    np.maximum.at(hi, conn, values[cell])
    return lo, hi


def steep_layer() -> pv.MultiBlock:
    grid = tet_mesh()
    z = grid.cell_data["C"][:, 2]
    k = 0.01 + 5.0 * np.exp(-(((z - 0.1) / 0.05) ** 2))  # a thin peak over a floor of 0.01
    u = np.column_stack([k, -k, np.zeros_like(k)])
    return cell_fields(grid, u, k)


def test_unlimited_fit_undershoots_limited_fit_stays_in_range(monkeypatch):
    data = steep_layer()
    with monkeypatch.context() as m:

        def unbounded(pid, columns, n_pts):
            shape = (n_pts, columns.shape[1])
            return np.full(shape, -np.inf), np.full(shape, np.inf)

        m.setattr(ws, "_sample_range", unbounded)
        free = ws.cell_to_point_linear(data, ("U", "k"))
    # The check has teeth: without the limiter k goes negative (measured -3.3 m²/s²).
    assert free["k"].min() < -1.0
    limited = ws.cell_to_point_linear(data, ("U", "k"))
    assert limited["k"].min() >= 0.01  # the samples' floor, exactly: a clamp, no arithmetic
    for name in ("k", "U"):
        lo, hi = sample_ranges(data, name)
        value = limited[name].reshape(len(lo), -1)
        assert np.all(value >= lo) and np.all(value <= hi), name
    # The limiter only clamps: points whose fit was within range are unchanged.
    lo, hi = sample_ranges(data, "k")
    inside = (free["k"] >= lo[:, 0]) & (free["k"] <= hi[:, 0])
    assert inside.mean() > 0.5
    np.testing.assert_array_equal(limited["k"][inside], free["k"][inside])


def test_linear_field_exact_inside_the_hull_of_its_samples():
    grid = tet_mesh(seed=5, n=400)
    c = grid.cell_data["C"]
    k = 2.0 + c @ np.array([0.5, -1.0, 0.25])
    u = 1.0 + c @ np.array([[0.3, 0.1, 0.0], [0.0, -0.4, 0.2], [0.1, 0.0, 0.5]]).T
    data = cell_fields(grid, u, k)
    out = ws.cell_to_point_linear(data, ("U", "k"))
    points = np.asarray(grid.points)
    # Points well inside the cloud are surrounded by their cells' centroids.
    interior = np.all((points > 0.2) & (points < 0.8), axis=1)
    assert interior.sum() > 50
    exact = 2.0 + points @ np.array([0.5, -1.0, 0.25])
    np.testing.assert_allclose(out["k"][interior], exact[interior], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "name, bad, message",
    [("k", -0.5, "negative"), ("k", np.nan, "NaN or infinite"), ("U", np.inf, "NaN or infinite")],
)
def test_bad_cfd_field_is_named_with_its_place(name, bad, message):
    data = steep_layer()
    mesh = data["internalMesh"]
    values = np.array(mesh.cell_data[name])
    victim = 17
    values[victim] = bad
    mesh.cell_data[name] = values
    with pytest.raises(RunError) as error:
        ws.check_cell_fields(data, "case/3")
    text = str(error.value)
    where = mesh.cell_data["C"][victim]
    assert f"case/3/{name}" in text and message in text and "1 of" in text
    assert f"({where[0]:.4g} {where[1]:.4g} {where[2]:.4g})" in text


def test_sampling_error_names_the_stage(monkeypatch, tmp_path):
    from coupler.wind.case import WindCase

    def bad_field(case_dir, time, *args):
        raise RunError(f"{case_dir}/{time}/k: the CFD field is negative")

    monkeypatch.setattr(ws, "sample_wind", bad_field)
    case = object.__new__(WindCase)  # only case_dir and time_name are used by sample()
    case.case_dir = tmp_path
    with pytest.raises(RunError, match=r"stage 2, sampling the wind: .*/3/k: the CFD field"):
        case.sample(2, (0.0, 0.0, 0.0), 0.1, (2, 2, 2))


def test_negative_k_on_a_boundary_patch_is_named():
    # The boundary faces' values are samples of the point fit too.
    data = steep_layer()
    patch = pv.Plane(i_resolution=2, j_resolution=2).triangulate()
    patch.cell_data["C"] = np.asarray(patch.cell_centers().points, dtype=float)
    patch.cell_data["U"] = np.zeros((patch.n_cells, 3))
    patch.cell_data["k"] = np.r_[-1e-3, np.ones(patch.n_cells - 1)]
    data["boundary"] = pv.MultiBlock({"ground": patch})
    with pytest.raises(RunError, match=r"case/3/k: .*negative .* in 1 of 8 faces of patch ground"):
        ws.check_cell_fields(data, "case/3")
