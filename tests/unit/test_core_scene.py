"""snow_core Scene: building, deposits against the f_c shape, meshes, .vdb resume, errors."""

import numpy as np
import pytest

import snow_core as sc
from tests.helpers.meshes import box, icosphere


def ground_scene(voxel=0.02):
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    scene.add_object("ground", *box((-1, -1, -0.3), (1, 1, 0)), 0.5)
    return scene


def test_fresh_scene_has_no_snow():
    scene = ground_scene()
    assert scene.object_names == ["ground"]
    assert scene.snow_volume() == pytest.approx(0.0, abs=1e-9)
    assert scene.mesh_snow()[1].shape == (0, 3)
    assert scene.check_level_sets() == ""
    lo, hi = scene.bounds()
    assert lo[2] == pytest.approx(-0.36) and hi[2] == pytest.approx(0.04)  # active band
    assert scene.voxel_count() > 0
    pts = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.01]])
    np.testing.assert_allclose(scene.sample_phi(pts), [0.05, -0.01], atol=1e-6)


@pytest.mark.parametrize("c", [0.0, 0.5, 1.0])
def test_deposit_matches_collision_shape(c):
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-1, -1, -0.3), (1, 1, 0)), c)
    h, r = 0.24, 0.2
    gained = scene.apply_deposit("ground", (0, 0, 0), (0, 0, 1), h, r)
    assert gained == pytest.approx(sc.collision_volume(h, r, c), rel=0.03)
    assert scene.snow_volume() == pytest.approx(gained, rel=0.03)
    x = np.arange(0, 0.3, 0.01)
    depth = scene.depth_raster((0.0, 0.003), 0.01, len(x), 1)[:, 0]
    expect = np.array([sc.collision_function(v, h, r, c) for v in x])
    assert np.abs(depth - expect).max() <= 0.75 * 0.02  # (the rim is sub-voxel thin)
    assert scene.check_level_sets() == ""
    pts, tris = scene.mesh_snow()
    assert len(tris) > 0 and pts.dtype == np.float32 and tris.dtype == np.int32
    assert pts[:, 2].max() == pytest.approx(h * (1 - c / 2), abs=0.02)  # a cone tip: 1 voxel


@pytest.mark.parametrize("flank_deg", [45.0, 74.6])
def test_max_slope_reads_an_exact_cone(flank_deg):
    # A C = 0 cone (5 voxels base radius) has one flank slope everywhere. Its marching-cubes
    # facets scatter by +-10 deg at 75 deg (p99 84 deg); the level-set normal must not.
    scene = sc.Scene(voxel_size=0.01, half_width=3)
    scene.add_object("ground", *box((-0.5, -0.5, -0.2), (0.5, 0.5, 0)), 0.0)
    r = 0.05
    scene.apply_deposit(
        "ground", (0.003, 0.001, 0), (0, 0, 1), r * np.tan(np.radians(flank_deg)), r
    )
    # Measured -0.2, -0.1 (+1.8, +0.4 when the normal was read on the snow-only grid, which
    # takes the ground's face within 1 + sqrt(3) voxels of it); 0.5: the central difference's
    # scatter on a resolved cone.
    assert scene.max_slope_deg() == pytest.approx(flank_deg, abs=0.5)


@pytest.mark.parametrize("flank_deg", [45.0, 60.0, 70.0])
def test_max_slope_beside_a_wall_reads_the_snow(flank_deg):
    # A cone banked against a wall (its axis on the wall's face): the free flank 2 to 3.7
    # voxels from the wall is read on the snow, not tilted towards the wall's face (the
    # snow-only grid read +1.7, +0.9, +0.6 deg; a generated scene's 70 deg face read 78 deg).
    scene = sc.Scene(voxel_size=0.01, half_width=3)
    scene.add_object("ground", *box((-0.5, -0.5, -0.2), (0.5, 0.5, 0)), 0.0)
    scene.add_object("wall", *box((0.0, -0.5, -0.1), (0.3, 0.5, 0.3)), 0.0)
    r = 0.08
    scene.apply_deposit(
        "ground", (0.003, 0.001, 0), (0, 0, 1), r * np.tan(np.radians(flank_deg)), r
    )
    assert scene.max_slope_deg() == pytest.approx(flank_deg, abs=0.5)  # measured -0.1..0


def test_mesh_surface_resampled():
    scene = ground_scene()
    scene.add_object("ball", *icosphere((0, 0, 0.3), 0.25, 3), 0.5)
    fine = scene.mesh_surface(0.02)
    coarse = scene.mesh_surface(0.1, adaptivity=0.5)
    assert 0 < len(coarse[1]) < len(fine[1]) / 4
    assert coarse[0][:, 2].max() == pytest.approx(0.55, abs=0.1)


def test_save_load_round_trip(tmp_path):
    scene = ground_scene()
    scene.apply_deposit("ground", (0.1, 0, 0), (0, 0, 1), 0.2, 0.15)
    path = tmp_path / "snow.vdb"
    scene.save(str(path))
    assert path.exists() and not (tmp_path / "snow.vdb.tmp").exists()
    other = ground_scene()
    other.load(str(path))
    probe = np.random.default_rng(1).uniform((-0.3, -0.3, -0.1), (0.3, 0.3, 0.3), (500, 3))
    np.testing.assert_array_equal(other.sample_phi(probe), scene.sample_phi(probe))
    assert other.snow_volume() == pytest.approx(scene.snow_volume(), rel=1e-12)


def test_load_errors(tmp_path):
    scene = ground_scene()
    path = tmp_path / "snow.vdb"
    scene.save(str(path))
    with pytest.raises(OSError):
        scene.load(str(tmp_path / "missing.vdb"))
    (tmp_path / "junk.vdb").write_bytes(b"not a vdb file")
    with pytest.raises(OSError):
        scene.load(str(tmp_path / "junk.vdb"))
    other = sc.Scene(voxel_size=0.02, half_width=3)
    other.add_object("roof", *box((-1, -1, -0.3), (1, 1, 0)), 0.5)
    with pytest.raises(ValueError, match="snow_roof"):
        other.load(str(path))
    coarse = ground_scene(voxel=0.04)
    with pytest.raises(ValueError, match="voxel size"):
        coarse.load(str(path))


def test_bad_arguments():
    with pytest.raises(ValueError):
        sc.Scene(voxel_size=-1.0)
    scene = ground_scene()
    points, triangles = box((0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match="already exists"):
        scene.add_object("ground", points, triangles, 0.5)
    with pytest.raises(ValueError, match="out of range"):
        scene.add_object("b", points, triangles + 100, 0.5)
    with pytest.raises(ValueError, match="smoothness"):
        scene.add_object("b", points, triangles, 1.5)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        scene.add_object("b", points[:, :2].copy(), triangles, 0.5)
    p = sc.StageParams()
    p.volume = 0.1
    p.package_radius = 0.001
    with pytest.raises(ValueError, match="package_radius"):
        scene.run_stage(sc.Wind(speed=0.0), p)
    p = sc.StageParams()
    p.temperature = 5.0
    with pytest.raises(ValueError, match="temperature"):
        scene.run_stage(sc.Wind(speed=0.0), p)
    with pytest.raises(ValueError):
        sc.Wind(speed=1.0, direction=(0, 0, 1))
    with pytest.raises(ValueError):
        sc.Wind(velocity=np.zeros((2, 2, 2, 2), np.float32))
    with pytest.raises(ValueError):
        scene.depth_raster((0, 0), -1.0, 3, 3)


def test_wind_sampling():
    v = np.zeros((3, 3, 3, 3), np.float32)
    v[..., 0] = np.arange(3)[:, None, None]  # u_x = i
    mask = np.ones((3, 3, 3), np.uint8)
    mask[2, 2, 2] = 0
    w = sc.Wind(speed=5.0, velocity=v, origin=(0, 0, 1), spacing=1.0, fluid_mask=mask)
    s = w.sample(np.array([[0.5, 0.5, 1.5], [2.0, 2.0, 3.0], [0, 0, 10.0], [0, 0, -1.0]]))
    assert s[0, 0] == pytest.approx(0.5)  # trilinear inside
    assert np.all(s[1] == 0)  # solid node
    z0, zref = 0.01, 10.0
    assert s[2, 0] == pytest.approx(5.0 * np.log((10 + z0) / z0) / np.log((zref + z0) / z0))
    assert np.all(s[3] == 0)  # below ground


def test_eikonal_failures_against_the_exact_field():
    # A smooth sphere passes OpenVDB's Eikonal test everywhere; a box fails it on its edges and
    # corners, and so does the exact distance field rebuilt from its surface (the same count:
    # meshToLevelSet's own field re-meshed and re-distanced reads the same).
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ball", *icosphere((0, 0, 0.5), 0.3, 4), 0.5)
    scene.add_object("ground", *box((-1, -1, -0.2), (1, 1, 0)), 0.5)
    ours, exact = scene.eikonal_failures(), scene.eikonal_failures(redistanced=True)
    assert set(ours) == set(exact) == {"ball", "ground"}
    assert ours["ball"] == exact["ball"] == 0
    assert 0 < ours["ground"] == exact["ground"] < 0.01 * scene.voxel_count()
