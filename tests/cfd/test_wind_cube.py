"""Flow around a 1 m cube on the ground: recirculation, parallel runs, one time per stage."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from coupler.case.scenes import box, ground
from tests.helpers.wind import cube_case, cube_stl, write_stl

LEE_FACE = 0.5  # x of the cube's downstream face; H = 1 m


@pytest.fixture(scope="module")
def cube(tmp_path_factory):
    root = tmp_path_factory.mktemp("cube")
    stl = cube_stl(root / "cube.stl")
    wc = cube_case(root / "serial")
    info = wc.solve(stl, 0)
    return wc, info, stl


def centreline(wc, stage: int, z: float, x0: float = LEE_FACE, x1: float = 3.5, dx: float = 0.02):
    xs = np.arange(x0, x1, dx)
    wind = wc.sample(stage, (x0, 0.0, z), dx, (len(xs), 1, 1))
    return xs, wind.velocity[:, 0, 0, 0], wind.fluid_mask[:, 0, 0]


@pytest.mark.cfd
def test_recirculation_behind_cube(cube):
    wc, info, _ = cube
    assert 1_000 < info.cells <= 20_000
    assert info.iterations <= 50 and info.seconds_mesh > 0 and info.seconds_cfd > 0
    for z in (0.1, 0.25, 0.5):
        xs, u, fluid = centreline(wc, 0, z)
        near = (xs > LEE_FACE) & (xs <= LEE_FACE + 1.0) & (fluid == 1)
        assert near.sum() > 10
        assert u[near].min() < 0.0, f"no reverse flow within 1H of the lee face at z={z}"
    # ... and the flow far upstream goes with the wind.
    upstream = wc.sample(0, (-2.0, 0.0, 0.5), 0.1, (1, 1, 1))
    assert upstream.velocity[0, 0, 0, 0] > 0.5 * wc.wind.speed


@pytest.mark.cfd
def test_parallel_matches_serial(cube, tmp_path):
    wc, info, stl = cube
    par = cube_case(tmp_path / "np2", np=2)
    par_info = par.solve(stl, 0)
    assert (tmp_path / "np2" / "wind" / "stage_0000" / "log.reconstructPar").is_file()
    assert par_info.cells == info.cells  # same (serial) snappy mesh
    grid = ((-2.5, -2.0, 0.05), 0.1, (80, 40, 25))
    a, b = wc.sample(0, *grid), par.sample(0, *grid)
    np.testing.assert_array_equal(a.fluid_mask, b.fluid_mask)
    diff = np.linalg.norm(a.velocity - b.velocity, axis=-1)[a.fluid_mask == 1]
    # Same mesh and iterations; only the decomposed linear solvers differ (50 iterations,
    # not converged): measured max 0.8 % of Uref.
    assert diff.max() < 0.05 * wc.wind.speed
    assert np.sqrt(np.mean(diff**2)) < 0.01 * wc.wind.speed


@pytest.mark.cfd
def test_stages_are_times_with_their_own_mesh(tmp_path):
    wc = cube_case(tmp_path / "case", iterations=10)
    first = wc.solve(cube_stl(tmp_path / "a.stl"), 0)
    assert first.warm_start is None
    # Stage 1: snow made the cube taller; the new mesh is warm-started from stage 0.
    taller = write_stl(
        tmp_path / "b.stl",
        ground(-1, -1, 2, 1, thickness=0.5) + [box(-0.5, -0.5, 0.5, 0.5, 1.3)],
        0.2,
    )
    second = wc.solve(taller, 1)
    assert second.warm_start == "1"
    assert "log.mapFields" in {
        p.name for p in (tmp_path / "case" / "wind" / "stage_0001").iterdir()
    }
    # Stage 2: the surface did not move; the last wind is published again.
    assert wc.reuse(2) == "2"
    assert wc.published_times() == [1, 2, 3]

    reader = pv.POpenFOAMReader(str(tmp_path / "case" / "case.foam"))
    assert list(reader.time_values) == [1.0, 2.0, 3.0]
    cells = []
    for t in reader.time_values:
        reader.set_active_time_value(t)
        cells.append(reader.read()["internalMesh"].n_cells)
    assert cells == [first.cells, second.cells, second.cells]
    assert first.cells != second.cells
    # The taller cube blocks the wind at z = 1.15 in stage 1 only.
    probe = (0.0, 0.0, 1.15), 0.1, (1, 1, 1)
    assert wc.sample(0, *probe).fluid_mask[0, 0, 0] == 1
    assert wc.sample(1, *probe).fluid_mask[0, 0, 0] == 0


@pytest.mark.cfd
def test_realizable_ke_tames_the_stagnation_k_in_front_of_the_cube(cube, tmp_path):
    # Standard k-ε over-produces k where the wind impinges on the windward face (Durbin 1996);
    # realizableKE bounds that production (coupler/wind/turbulence.py). Same mesh and iterations.
    wc, info, stl = cube
    rke = cube_case(tmp_path / "rke", turbulence_model="realizableKE")
    rke_info = rke.solve(stl, 0)
    assert rke_info.cells == info.cells
    log = (tmp_path / "rke" / "wind" / "stage_0000" / "log.simpleFoam").read_text()
    assert "realizableKE" in log
    front = ((-0.75, -0.3, 0.3), 0.05, (4, 13, 11))  # 0.05-0.25 m before the face, z 0.3-0.8
    k_std, k_rke = wc.sample(0, *front), rke.sample(0, *front)
    fluid = k_std.fluid_mask == 1
    ratio = k_rke.k[fluid].mean() / k_std.k[fluid].mean()
    assert ratio < 0.95, ratio  # measured 0.87 (k there is 4x the upstream k)
    # ... while the undisturbed ABL upstream is the same (measured 0.2 % apart).
    up = ((-2.0, 0.0, 0.5), 0.1, (1, 1, 1))
    k_up = rke.sample(0, *up).k.ravel()[0] / wc.sample(0, *up).k.ravel()[0]
    assert k_up == pytest.approx(1.0, abs=0.02)
