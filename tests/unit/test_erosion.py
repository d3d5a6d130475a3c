"""Wind erosion in the core: the Naaim law, Scene.erode against an analytic layer, solids kept,
re-entrainment closing the bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest

import snow_core
from coupler.case.scenes import box, mesh_object
from coupler.config import Erosion
from coupler.wind.friction import eroded_depth, erosion_flux
from tests.helpers.volumes import closes

VOXEL = 0.02
LAYER = 0.1  # snowfall depth over the slab top [m]


def test_naaim_law_form_and_units():
    e = Erosion(enabled=True, u_star_threshold=0.2, a=7e-4, bed_density=150.0)
    u = np.array([0.0, 0.1, 0.2, 0.3, 0.5])
    q = erosion_flux(u, e, air_density=1.29)
    np.testing.assert_array_equal(q[:3], 0.0)  # at or below the threshold: nothing
    np.testing.assert_allclose(q[3:], 7e-4 * 1.29 * (u[3:] ** 2 - 0.04))  # kg/m²/s
    depth = eroded_depth(u, e, 1.29, seconds=3600.0)
    np.testing.assert_allclose(depth, q * 3600.0 / 150.0)
    assert 1e-3 < depth[-1] < 1e-2  # u* = 0.5 m/s erodes millimetres of fresh snow per hour


def slab(scene: snow_core.Scene, top: float) -> None:
    points, triangles = mesh_object([box(-0.5, -0.5, 0.5, 0.5, top)], 0.1)
    scene.add_object("ground", np.asarray(points, float), np.asarray(triangles, np.int32), 0.8)


def layer_scene(tmp_path, depth: float = LAYER) -> snow_core.Scene:
    """A 1 m × 1 m slab (top at z = 0) under an exactly flat snow layer of ``depth``: the snow
    grid is the solid of a slab ``depth`` taller, loaded as this slab's snow."""
    taller = snow_core.Scene(voxel_size=VOXEL, half_width=3.0)
    slab(taller, depth)
    taller.save(str(tmp_path / "taller.vdb"))
    scene = snow_core.Scene(voxel_size=VOXEL, half_width=3.0)
    slab(scene, 0.0)
    scene.load(str(tmp_path / "taller.vdb"))
    return scene


def assert_valid_level_sets(scene: snow_core.Scene) -> None:
    """OpenVDB checkLevelSet passes except NormGrad, which the slab's own solid fails on its
    medial axis (the stress tests' baseline) and a d-high erosion cliff fails at its rim."""
    for line in scene.check_level_sets().splitlines():
        assert "NormGrad" in line, line


def surface_points(z: float, half: float = 0.7, spacing: float = 0.05) -> np.ndarray:
    g = np.arange(-half, half + 1e-9, spacing)
    x, y = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def raster(scene: snow_core.Scene) -> np.ndarray:
    spacing = 0.02
    return np.asarray(scene.depth_raster((-0.49, -0.49), spacing, 50, 50)).reshape(50, 50)


def test_erode_uniform_depth_removes_depth_times_area(tmp_path):
    scene = layer_scene(tmp_path)
    before_depth = raster(scene)
    before = scene.snow_volume()
    assert before == pytest.approx(LAYER, rel=0.01)  # the layer is flat and exact
    d = 0.03  # 1.5 voxels: two passes
    half = 0.25
    points = surface_points(LAYER, half=half, spacing=0.025)
    result = scene.erode(points, np.full(len(points), d))
    after_depth = raster(scene)
    # Analytic: the layer drops by d on the points' square dilated by the kernel reach
    # R = max(2 voxels, band + 2 voxels) = 0.1 m (Shepard weights, all depths equal).
    reach = 0.1
    area = (2 * half) ** 2 + 4 * (2 * half) * reach + np.pi * reach**2
    assert result["volume"] == pytest.approx(d * area, rel=0.05)
    # The erosion's grid measure is the scene's: the same ramp Heaviside on the same voxels.
    assert before - scene.snow_volume() == pytest.approx(result["volume"], rel=1e-6)
    centre = slice(15, 35)  # |x|, |y| < 0.2 m
    drop = before_depth[centre, centre] - after_depth[centre, centre]
    np.testing.assert_allclose(drop, d, atol=0.02 * d)  # flat: exactly d, 2 % tolerance
    edge = np.abs(np.arange(50) * 0.02 - 0.49) > 0.45
    np.testing.assert_allclose((before_depth - after_depth)[edge][:, edge], 0.0, atol=1e-6)
    assert_valid_level_sets(scene)
    # The packages carry exactly the measured volume, at most one package each, above the snow.
    volumes = np.asarray(result["volumes"])
    assert volumes.sum() == pytest.approx(result["volume"], rel=1e-12)
    assert volumes.max() <= 4 / 3 * np.pi * 0.1**3 * (1 + 1e-9)
    phi = scene.sample_phi(np.ascontiguousarray(result["positions"]))
    assert np.all(phi > 2 * VOXEL)


def test_erosion_never_removes_solid(tmp_path):
    scene = layer_scene(tmp_path)
    rng = np.random.default_rng(3)
    probe = np.column_stack(
        [
            rng.uniform(-0.7, 0.7, 20000),
            rng.uniform(-0.7, 0.7, 20000),
            rng.uniform(-0.3, 0.3, 20000),
        ]
    )
    solid_before = scene.sample_solid_phi(probe)
    before = scene.snow_volume()
    points = surface_points(LAYER)
    result = scene.erode(points, np.full(len(points), 0.5), radius=0.05)  # 5 × the layer
    np.testing.assert_array_equal(scene.sample_solid_phi(probe), solid_before)
    # snow ∪ solid still contains the solid everywhere; no snow-only material is negative.
    assert np.all(scene.sample_phi(probe) <= solid_before + 1e-6)
    depth = raster(scene)
    assert depth.min() >= 0.0 and depth.max() < 0.5 * VOXEL
    assert result["volume"] == pytest.approx(before, rel=0.03)
    assert scene.snow_volume() > -1e-3 * before
    assert_valid_level_sets(scene)


def test_erode_without_snow_or_depth_changes_nothing():
    scene = snow_core.Scene(voxel_size=VOXEL, half_width=3.0)
    points, triangles = mesh_object([box(-0.3, -0.3, 0.3, 0.3, 0.3)], 0.1)
    scene.add_object("cube", np.asarray(points, float), np.asarray(triangles, np.int32), 0.5)
    probe = surface_points(0.3, half=0.5, spacing=0.01)
    phi = scene.sample_phi(probe)
    result = scene.erode(probe, np.full(len(probe), 0.2))  # bare solid: nothing to take
    assert result["volume"] == 0.0 and len(result["volumes"]) == 0
    np.testing.assert_array_equal(scene.sample_phi(probe), phi)
    assert scene.erode(probe, np.zeros(len(probe)))["voxels"] == 0
    with pytest.raises(ValueError, match="depths"):
        scene.erode(probe, -np.ones(len(probe)))
    with pytest.raises(ValueError, match="same length"):
        scene.erode(probe, np.ones(3))


def test_reentrained_packages_close_the_bookkeeping(tmp_path):
    scene = layer_scene(tmp_path)
    points = surface_points(LAYER)
    result = scene.erode(points, np.full(len(points), 0.02), radius=0.05)
    p = snow_core.StageParams()
    p.volume = 0.0  # only the entrained packages fly
    p.entrain_positions = [tuple(x) for x in np.asarray(result["positions"]).tolist()]
    p.entrain_volumes = np.asarray(result["volumes"]).tolist()
    p.package_radius = 0.04
    p.min_slide_radius = 0.02
    p.threads = 1
    before = scene.snow_volume()
    wind = snow_core.Wind(speed=2.0, direction=(1, 0, 0), roughness=0.001, reference_height=1.0)
    stats = scene.run_stage(wind, p)
    assert stats.eroded == pytest.approx(result["volume"], rel=1e-12)
    assert closes(stats) < 1e-9
    assert stats.deposited > 0.0 and stats.packages == len(p.entrain_volumes)
    # The level set holds what the deposits booked (the same ramp Heaviside), to the ledger's 1e-3.
    assert scene.snow_volume() - before == pytest.approx(stats.deposited, rel=1e-3)
    with pytest.raises(ValueError, match="same length"):
        p.entrain_volumes = p.entrain_volumes[:-1]
        scene.run_stage(wind, p)
