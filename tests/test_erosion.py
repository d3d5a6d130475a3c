"""Wind erosion (issue 8): the Naaim law, Scene.erode against an analytic layer, solids kept,
re-entrainment closing the bookkeeping, and the stage loop with CFD friction velocity."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

import snow_core
from coupler.config import Erosion
from coupler.friction import eroded_depth, erosion_flux, read_friction
from coupler.scenes import box, mesh_object
from coupler.stages import run_case

VOXEL = 0.02
LAYER = 0.1  # snowfall depth over the slab top [m]


def closes(v: dict) -> float:
    """Relative residual of emitted + eroded = deposited + left + discarded + inFlight + sliding."""
    lhs = v["emitted"] + v["eroded"]
    rhs = v["deposited"] + v["left"] + v["discarded"] + v["inFlight"] + v["sliding"]
    return abs(lhs - rhs) / max(lhs, 1e-12)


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
    # The grid measure agrees with OpenVDB's levelSetVolume of the snow-only material.
    assert before - scene.snow_volume() == pytest.approx(result["volume"], rel=0.04)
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
    v = {
        "emitted": stats.emitted,
        "eroded": stats.eroded,
        "deposited": stats.deposited,
        "left": stats.left,
        "discarded": stats.discarded,
        "inFlight": stats.inFlight,
        "sliding": stats.sliding,
    }
    assert closes(v) < 1e-9
    assert stats.deposited > 0.0 and stats.packages == len(p.entrain_volumes)
    # levelSetVolume against the deposits' grid measure: loose (the erosion cliff rims)
    assert scene.snow_volume() - before == pytest.approx(stats.deposited, rel=0.15)
    with pytest.raises(ValueError, match="same length"):
        p.entrain_volumes = p.entrain_volumes[:-1]
        scene.run_stage(wind, p)


# --- stage loop with OpenFOAM -------------------------------------------------------------

TINY_CUBE = {
    "snowfall.stages": 2,
    "snowfall.depth": 0.02,
    "snowfall.source.origin": [-4.0, -2.0, 1.6],
    "snowfall.source.u": [6.0, 0.0, 0.0],
    "snowfall.source.v": [0.0, 4.0, 0.0],
    "levelSet.voxelSize": 0.04,
    "packages.radius": 0.08,
    "packages.minSlideRadius": 0.05,
    "wind.cellSize": 0.7,
    "wind.surfaceLevel": [1, 1],
    "wind.iterations": 30,
    "wind.sampleSpacing": 0.1,
}


def depth_of(case, stage: int) -> np.ndarray:
    return np.asarray(pv.read(case / "snow" / f"stage_{stage:04d}" / "depth.vti")["depth"])


@pytest.mark.cfd
def test_stage_loop_erosion_closes_and_threshold_above_every_ustar_changes_nothing(
    case_factory,
):
    off = run_case(case_factory("cube", name="off", **TINY_CUBE), show_progress=False)
    high = case_factory(
        "cube",
        name="high",
        **TINY_CUBE,
        **{
            "snowfall.erosion.enabled": True,
            "snowfall.erosion.uStarThreshold": 10.0,
            "snowfall.erosion.deposition": "threshold",
        },
    )
    high_stats = run_case(high, show_progress=False)
    # The Tominaga law settles 1 − u*²/u*t² of what lands: with u*t far above u* nearly all,
    # so nearly no landing hops and the volumes stay the no-erosion run's (not bit for bit:
    # each landing draws whether it settles).
    tominaga = case_factory(
        "cube",
        name="tominaga",
        **TINY_CUBE,
        **{"snowfall.erosion.enabled": True, "snowfall.erosion.uStarThreshold": 10.0},
    )
    tominaga_stats = run_case(tominaga, show_progress=False)
    for a, b in zip(off["stages"], tominaga_stats["stages"], strict=True):
        assert b["erosion"]["hops"] <= 1e-3 * b["collisions"] + 5
        assert b["volume"]["deposited"] == pytest.approx(a["volume"]["deposited"], rel=0.01)
    on = case_factory(
        "cube",
        name="on",
        **TINY_CUBE,
        **{
            "snowfall.erosion.enabled": True,
            "snowfall.erosion.uStarThreshold": 0.1,
            "snowfall.erosion.A": 0.02,
        },
    )
    on_stats = run_case(on, show_progress=False)
    for a, b in zip(off["stages"], high_stats["stages"], strict=True):
        assert b["erosion"]["erodingFaces"] == 0 and b["erosion"]["maxUStar"] < 10.0
        assert a["volume"] == b["volume"]
    for stage in range(2):
        np.testing.assert_array_equal(depth_of(high, stage), depth_of(high.parent / "off", stage))
    eroded = 0.0
    for entry in on_stats["stages"]:
        v = entry["volume"]
        # 1e-3 is the bound; measured 2.7e-5 with the repose relaxation.
        assert closes(v) < 1e-4
        assert v["eroded"] == pytest.approx(entry["erosion"]["volume"], rel=1e-12)
        assert v["levelSet"] == pytest.approx(v["deposited"] - v["eroded"], abs=0.05 * v["emitted"])
        eroded += v["eroded"]
    assert eroded > 0.0
    for stage in range(2):
        assert depth_of(on, stage).min() >= 0.0


def nearest(sites: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Index of the nearest of ``sites`` (N, 2) for each of ``queries`` (M, 2), brute force."""
    out = np.empty(len(queries), dtype=np.int64)
    for a in range(0, len(queries), 2048):
        d = ((queries[a : a + 2048, None, :] - sites[None, :, :]) ** 2).sum(axis=-1)
        out[a : a + 2048] = d.argmin(axis=1)
    return out


def low_friction(case, stage: int):
    """Centres (x, y) and u* of the wall faces within 0.3 m of the ground, stage ``stage``."""
    faces = read_friction(case, str(stage + 1))
    low = faces.centres[:, 2] < 0.3
    return faces.centres[low, :2], faces.u_star[low]


@pytest.mark.cfd
def test_wind_schedule_resolves_each_new_direction_and_erodes_where_it_blows(case_factory):
    """windSchedule with CFD: stage 1's wind turns from +x to +y. Its box and inlet are made
    for +y and solved cold (never the +x wind), its friction pattern is stage 0's rotated by
    90°, and erosion takes the snow stage 0 left where the *new* wind exceeds u*t."""
    u_t = 0.12  # the tiny mesh's open-ground u* is ~0.145 m/s, ~0.06-0.10 in the wake
    case = case_factory(
        "cube",
        **TINY_CUBE,
        **{
            "snowfall.windSchedule": [
                {"speed": 3.0, "direction": [1.0, 0.0, 0.0]},
                {"speed": 3.0, "direction": [0.0, 1.0, 0.0]},
            ],
            "snowfall.erosion.enabled": True,
            "snowfall.erosion.uStarThreshold": u_t,
            "snowfall.erosion.A": 0.02,  # ~30× the default, so one tiny stage erodes cm
        },
    )
    first, second = run_case(case, show_progress=False)["stages"]
    assert first["windReason"] == "first solve"
    assert second["remeshed"] is True and second["windStage"] == 1
    assert second["windReason"].startswith("wind changed: 3 m/s (1 0 0) → 3 m/s (0 1 0)")
    assert "domain box" in second["windReason"]
    assert second["windDirection"] == [0.0, 1.0, 0.0]
    assert not (case / "wind" / "stage_0001" / "log.mapFields").exists()  # cold start
    assert (case / "wind" / "stage_0000" / "log.simpleFoam").is_file()

    # The CFD box follows the wind: 15 H of downstream padding along +y instead of +x
    # (H = 1.08 m, the cube plus a voxel band; ground edges at ±5 m; 0.7 m cells).
    reader = pv.POpenFOAMReader(case / "case.foam")
    extents = []
    for t in (1.0, 2.0):
        reader.set_active_time_value(t)
        extents.append(np.asarray(reader.read()["internalMesh"].bounds))
    for (xlo, xhi, ylo, yhi, _, _), (downstream, side) in zip(
        extents, (("x", "y"), ("y", "x")), strict=True
    ):
        span = {"x": (xlo, xhi), "y": (ylo, yhi)}
        assert span[downstream][1] - 5.0 == pytest.approx(15 * 1.08, abs=0.8)
        assert span[downstream][0] + 5.0 == pytest.approx(-5 * 1.08, abs=0.8)
        assert span[side][1] - 5.0 == pytest.approx(5 * 1.08, abs=0.8)

    # Mean sampled wind direction: the schedule's, within 3°.
    for entry, expected in ((first, 0.0), (second, 90.0)):
        wind = pv.read(case / "snow" / f"stage_{entry['stage']:04d}" / "wind.vti")
        u = np.asarray(wind.point_data["U"])[np.asarray(wind.point_data["fluid_mask"]) > 0]
        mean = u.mean(axis=0)
        assert np.degrees(np.arctan2(mean[1], mean[0])) == pytest.approx(expected, abs=3.0)
        assert np.linalg.norm(mean[:2]) > 0.5 * 3.0

    # Ground friction near the cube: stage 1's is stage 0's turned by 90° (the wake moved
    # from +x to +y). Measured on this mesh: r = 0.87 rotated against -0.26 unrotated.
    raster = pv.read(case / "snow" / "stage_0000" / "depth.vti")
    xy = np.asarray(raster.points)[:, :2]
    ring = (np.abs(xy).max(axis=1) < 3.0) & (np.hypot(xy[:, 0], xy[:, 1]) > 0.6)
    c0, u0 = low_friction(case, 0)
    c1, u1 = low_friction(case, 1)
    at1 = u1[nearest(c1, xy[ring])]
    turned = u0[nearest(c0, np.column_stack([xy[ring, 1], -xy[ring, 0]]))]  # u0(R⁻¹ p)
    unturned = u0[nearest(c0, xy[ring])]
    r_turned = np.corrcoef(at1, turned)[0, 1]
    r_unturned = np.corrcoef(at1, unturned)[0, 1]
    assert r_turned > 0.7 and r_turned > r_unturned + 0.3, (r_turned, r_unturned)

    # The snow stage 0 left is re-shaped: stage 1 erodes it, and where its depth dropped by
    # more than half a voxel (deposition adds; the repose relaxation only trims steep faces),
    # the new wind's u* exceeds u*t. Stage 0 left snow only in its wake (nothing settles where
    # u* > u*t), so the eroded region is small: measured 80 raster points.
    assert second["volume"]["eroded"] > 0.01 * second["volume"]["emitted"]
    d0, d1 = depth_of(case, 0), depth_of(case, 1)
    dropped = d1 < d0 - 0.5 * TINY_CUBE["levelSet.voxelSize"]
    assert dropped.sum() > 40
    share = np.mean(u1[nearest(c1, xy[dropped])] > u_t)
    # Measured 0.66 (0.94 before saltation and the repose relaxation, which trims steep snow
    # wherever the wind blows): most of what dropped lies where the new wind scours.
    assert share > 0.55, share
