"""snow_core run_stage on simple numpy scenes: flat ground, sphere on ground, overhang.

Each scene runs once per module (fixtures) and several tests read its result. Volumes in m^3.
"""

import numpy as np
import pytest

import snow_core as sc
from tests.helpers.meshes import box, icosphere
from tests.helpers.volumes import closes

CALM = sc.Wind(speed=0.0)


def make_params(volume, origin, u, v, radius=0.03, temperature=-15.0, voxel=0.02, **kw):
    p = sc.StageParams()
    p.temperature = temperature
    p.volume = volume
    p.source_origin, p.source_u, p.source_v = origin, u, v
    p.package_radius = radius
    p.min_slide_radius = max(0.6 * radius, 0.9 * voxel)
    for k, val in kw.items():
        setattr(p, k, val)
    return p


@pytest.fixture(scope="module")
def flat():
    """2.4 m slab, 0.3 m of snow from a 1.6 m square source, no wind, packages = depth/10."""
    scene = sc.Scene(voxel_size=0.03, half_width=3)
    scene.add_object("ground", *box((-1.2, -1.2, -0.3), (1.2, 1.2, 0.0)), 0.5)
    area = 1.6**2
    p = make_params(0.3 * area, (-0.8, -0.8, 0.6), (1.6, 0, 0), (0, 1.6, 0), voxel=0.03)
    before = scene.snow_volume()
    stats = scene.run_stage(CALM, p)
    return scene, stats, area, before


def test_flat_depth_uniform_and_conserved(flat):
    scene, stats, area, _ = flat
    assert stats.deposited >= 0.99 * stats.emitted
    assert stats.discarded < 0.01 * stats.emitted
    # Depth away from the source edges (0.4 m margin) on a 2 cm raster, averaged in 20 cm
    # cells (packages are 3 cm): uniform within 5 % RMS about its mean (measured 1.6-2.2 %).
    d = scene.depth_raster((-0.4, -0.39), 0.02, 40, 40)
    cells = d.reshape(4, 10, 4, 10).mean(axis=(1, 3))
    assert cells.std() / cells.mean() < 0.05, cells
    # The depth raster over the whole slab holds exactly what was deposited (1 %) ...
    whole = scene.depth_raster((-1.25, -1.25), 0.02, 126, 126).sum() * 0.02**2
    assert whole == pytest.approx(stats.deposited, rel=0.01)
    # ... and the centre is at deposited / source area within 1 % (measured +0.00, +0.06,
    # +0.34 % for seeds 1-3 with low-discrepancy spawn points; independent draws scatter the
    # centre's share of packages by 2 %, which is what a 1 % test could not see past).
    assert d.mean() == pytest.approx(stats.deposited / area, rel=0.01)


def test_flat_bookkeeping_and_level_set(flat):
    scene, stats, _, before = flat
    assert closes(stats) < 1e-3
    assert stats.inFlight == 0 and stats.sliding == 0
    assert stats.packed < 0.01 * stats.emitted  # crumbs too small to shape: 0.39 %
    assert stats.levelSet == pytest.approx(stats.deposited, rel=0.05)
    assert scene.snow_volume() - before == pytest.approx(stats.levelSet, rel=1e-9)
    assert stats.maxSlopeDeg <= 90 - stats.thetaAORDeg + 5
    assert stats.updates >= stats.collisions // 400


def sphere_scene(temperature, volume=0.3, threads=0, seed=1):
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 0.4), 0.4, 3), 0.5)
    p = make_params(
        volume, (-0.5, -0.5, 1.2), (1, 0, 0), (0, 1, 0), temperature=temperature,
        threads=threads, seed=seed,
    )  # fmt: skip
    stats = scene.run_stage(CALM, p)
    return scene, stats


def cap_coverage(scene, voxel=0.02):
    """Share of probe points 1.5 voxels above the sphere covered by snow, per elevation."""
    el = np.radians(np.arange(0, 91, 5))
    az = np.radians(np.arange(0, 360, 10))
    E, A = np.meshgrid(el, az)
    d = np.c_[(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(), np.sin(E).ravel()]
    probe = np.array([0, 0, 0.4]) + d * (0.4 + 1.5 * voxel)
    return np.degrees(el), (scene.sample_phi(probe) < 0).reshape(E.shape).mean(axis=0)


@pytest.fixture(scope="module")
def spheres():
    return {t: sphere_scene(t) for t in (-2.0, -8.0)}


@pytest.mark.parametrize("temperature", [-2.0, -8.0])
@pytest.mark.slow
def test_sphere_bookkeeping(spheres, temperature):
    scene, stats = spheres[temperature]
    assert closes(stats) < 1e-3
    assert stats.levelSet == pytest.approx(stats.deposited, rel=0.05)
    assert scene.check_level_sets() == "" or "NormGrad" in scene.check_level_sets()


@pytest.mark.slow
@pytest.mark.parametrize("temperature", [-2.0, -8.0])
def test_sphere_slope_bound(spheres, temperature):
    _, stats = spheres[temperature]
    assert stats.maxSlopeDeg <= 90 - stats.thetaAORDeg + 5


@pytest.mark.slow
@pytest.mark.parametrize("temperature", [-2.0, -8.0])
def test_sphere_discarded_below_one_percent(spheres, temperature):
    _, stats = spheres[temperature]
    assert stats.discarded < 0.01 * stats.emitted  # measured 0.00 % at both
    # Packed rests (squeezed where no stable shape fits) are part of deposited, and few:
    # measured 1.1 % (-2 C), 1.0 % (-8 C); 12 % was discarded at -8 C before they were packed.
    assert 0.0 < stats.packed < 0.02 * stats.emitted
    assert stats.packed <= stats.deposited


def test_pool_slides_past_max_generations_close_the_ledger():
    # With max_generations = 1 every rest of a slide package's deposit is packed, and so is the
    # crumb pool when it goes out with such a rest's generation. A packing gains 90-100 % of
    # its volume and pools the rest again; that rest must stay pooled and go out later, or the
    # books no longer close (they were off by 4e-6 of the emitted volume when the pool was
    # emptied after its slide instead of before). 1e-12: the ledger's sums over ~10^3 volumes
    # round to ~1e-14 (measured 0 here, 3e-16 with the default max_generations).
    scene = sc.Scene(voxel_size=0.03, half_width=3)
    scene.add_object("ground", *box((-0.8, -0.8, -0.2), (0.8, 0.8, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 0.3), 0.25, 3), 0.5)
    p = make_params(0.05, (-0.4, -0.4, 0.8), (0.8, 0, 0), (0, 0.8, 0), radius=0.05,
                    temperature=-8.0, voxel=0.03, seed=3, threads=2, max_generations=1)  # fmt: skip
    stats = scene.run_stage(CALM, p)
    assert stats.packedPackages > 100  # measured 339: the packing path is well exercised
    assert closes(stats) < 1e-12


def test_packed_rests_lie_in_the_wedge_under_the_sphere():
    # Where the sphere rests on the ground the gap between them is thinner than a voxel: the
    # rests that find no stable place there are packed, not discarded, and it is there they go.
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 0.4), 0.4, 3), 0.5)
    p = make_params(0.1, (-0.5, -0.5, 1.2), (1, 0, 0), (0, 1, 0), temperature=-8.0)
    stats = scene.run_stage(CALM, p, trace=True)
    assert closes(stats) < 1e-3
    assert stats.discarded < 0.01 * stats.emitted
    trace = scene.last_trace()
    at, volume = trace["packs"], trace["pack_volumes"]
    assert len(at) == stats.packedPackages
    assert volume.sum() == pytest.approx(stats.packed, rel=1e-9)
    # Below the equator, within the heap at the sphere's foot (r < 0.7 m): the relaxation also
    # cuts the snow that overhangs the wedge, and some of its slide packages pack at the foot
    # of that heap (measured: 4 of 20 packs, 27 % of the packed volume, at r = 0.50-0.65 m;
    # the packed volume is 0.08 % of the snowfall).
    foot = (np.hypot(at[:, 0], at[:, 1]) < 0.7) & (at[:, 2] < 0.4)
    assert volume[foot].sum() >= 0.9 * volume.sum()


@pytest.mark.slow
def test_warm_snow_holds_steeper_on_sphere(spheres):
    # Thesis fig. 4.1: at -2 C the cap reaches further down the sphere than at -8 C.
    el, warm = cap_coverage(spheres[-2.0][0])
    _, cold = cap_coverage(spheres[-8.0][0])
    lowest = lambda cov: el[np.argmax(cov >= 0.5)]  # noqa: E731
    assert lowest(warm) + 10 <= lowest(cold)
    # Neither holds snow where the normal is flatter than theta_AOR allows.
    assert warm[el < sc.theta_aor_deg(-2.0)].max() == 0.0
    assert cold[el < sc.theta_aor_deg(-8.0)].max() == 0.0
    assert cold[-1] == 1.0 and warm[-1] == 1.0  # both caps cover the top


def test_overhang_no_snow_under_the_sphere():
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
    scene.add_object("ball", *icosphere((0, 0, 0.8), 0.3, 3), 0.5)
    p = make_params(0.12, (-0.4, -0.4, 1.4), (0.8, 0, 0), (0, 0.8, 0), temperature=-5.0)
    stats = scene.run_stage(CALM, p)
    assert closes(stats) < 1e-3
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    probe = np.array([0, 0, 0.8]) + d * (0.3 + 0.02)
    snow = scene.sample_phi(probe) < 0
    top, lower = d[:, 2] > 0.9, d[:, 2] < -0.2
    assert snow[top].mean() > 0.6  # the top is mostly covered (measured 0.7-0.8)
    assert not snow[lower].any()  # nothing sticks under the lower hemisphere
    ground = scene.depth_raster((0.33, -0.2), 0.02, 3, 20)  # beside the ball, in the source
    assert ground.min() > 0.02


def test_threads_do_not_change_results():
    a, sa = sphere_scene(-5.0, volume=0.05, threads=1, seed=7)
    b, sb = sphere_scene(-5.0, volume=0.05, threads=2, seed=7)
    da, db = sa.as_dict(), sb.as_dict()
    for key in da:
        if key not in ("seconds", "updateSeconds"):
            assert da[key] == db[key], key
    ra = a.depth_raster((-0.8, -0.8), 0.02, 80, 80)
    rb = b.depth_raster((-0.8, -0.8), 0.02, 80, 80)
    np.testing.assert_array_equal(ra, rb)
    _, sc3 = sphere_scene(-5.0, volume=0.05, threads=2, seed=8)
    assert sc3.deposited != sa.deposited  # the seed matters


def test_progress_and_interrupt():
    scene = sc.Scene(voxel_size=0.03, half_width=3)
    scene.add_object("ground", *box((-1, -1, -0.2), (1, 1, 0)), 0.5)
    p = make_params(0.2, (-0.5, -0.5, 1.0), (1, 0, 0), (0, 1, 0), voxel=0.03, update_every=20)
    seen = []

    def stop(report):
        seen.append(report)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        scene.run_stage(CALM, p, progress=stop)
    assert seen and {"packages", "collisions", "updates"} <= set(seen[0])


def test_avalanche_re_emits_what_it_takes_off():
    # A 79-degree spike (the -8 C angle of repose allows 65.4 deg) under a light snowfall: where
    # the stage writes snow on its over-steep flank, the repose relaxation takes the snow above
    # the repose slope off; that volume goes back out as slide packages, so the bookkeeping
    # closes and the level set holds what `deposited` says. avalanche_depth = 0 turns it off.
    def run(depth):
        scene = sc.Scene(voxel_size=0.02, half_width=3)
        scene.add_object("ground", *box((-0.6, -0.6, -0.2), (0.6, 0.6, 0.0)), 0.5)
        scene.apply_deposit("ground", (0, 0, 0), (0, 0, 1), 0.3, 0.06)
        before = scene.snow_volume()
        p = make_params(0.002, (-0.1, -0.1, 0.6), (0.2, 0, 0), (0, 0.2, 0), temperature=-8.0)
        p.avalanche_depth = depth
        return scene, scene.run_stage(CALM, p, trace=True), before

    scene, stats, before = run(1.0)
    assert closes(stats) < 1e-3
    assert stats.avalanched > 0 and stats.avalanches > 0
    trace = scene.last_trace()
    assert len(trace["avalanches"]) == stats.avalanches
    assert trace["avalanche_volumes"].sum() == pytest.approx(stats.avalanched, rel=1e-9)
    assert scene.snow_volume() - before == pytest.approx(stats.deposited, rel=0.05)
    _, off, _ = run(0.0)
    assert off.avalanched == 0 and off.avalanches == 0 and closes(off) < 1e-3
