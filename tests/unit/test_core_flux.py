"""The flux deposition of snow_core (flux_deposit.h) on numpy scenes: conservation, uniform
layers, a sharp edge, the slope bound, thread independence and the batches' error estimate."""

import numpy as np
import pytest

import snow_core as sc
from tests.helpers.edges import PLATEAU, rise_width, shadow_edge
from tests.helpers.meshes import box, icosphere
from tests.helpers.shafts import needle_shafts
from tests.helpers.volumes import closes

CALM = sc.Wind(speed=0.0)


def flux_params(volume, origin, u, v, count, radius=0.03, temperature=-15.0, voxel=0.02, **kw):
    p = sc.StageParams()
    p.deposition = "flux"
    p.temperature = temperature
    p.volume = volume
    p.source_origin, p.source_u, p.source_v = origin, u, v
    p.package_radius = radius
    p.min_slide_radius = max(0.6 * radius, 0.9 * voxel)
    p.package_count = count
    for k, val in kw.items():
        setattr(p, k, val)
    return p


def flat_scene(depth, voxel=0.03, count=80000, seed=1, **kw):
    """A 2.4 m slab under `depth` of snow from a 1.6 m square source."""
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    scene.add_object("ground", *box((-1.2, -1.2, -0.3), (1.2, 1.2, 0.0)), 0.5)
    area = 1.6**2
    p = flux_params(
        depth * area, (-0.8, -0.8, 0.6), (1.6, 0, 0), (0, 1.6, 0), count, voxel=voxel, seed=seed,
        **kw,
    )  # fmt: skip
    before = scene.snow_volume()
    stats = scene.run_stage(CALM, p)
    return scene, stats, area, before


@pytest.mark.parametrize("voxels", [0.5, 2.0, 4.0])
def test_flat_layer_is_uniform_and_holds_its_volume(voxels):
    # A layer of 0.5, 2 and 4 voxels from light packages: the level set's snow volume equals
    # what the packages brought down (emitted - left - discarded) within 1 % for layers of 2
    # voxels and more, 3 % below (a thin layer's volume rests on the one-voxel Heaviside).
    voxel = 0.03
    scene, stats, area, before = flat_scene(voxels * voxel, voxel=voxel)
    assert closes(stats) < 1e-3
    brought = stats.emitted - stats.left - stats.discarded
    gained = scene.snow_volume() - before
    assert gained == pytest.approx(brought, rel=0.01 if voxels >= 2 else 0.03)
    # Away from the source edges the depth is uniform: 20 cm cells within 2.5 % RMS, the
    # bound of the per-package flat fixture (80000 packages, 1250 a cell: independent draws
    # would scatter a cell by 2.8 %), and the mean is the snowfall depth within 2 %.
    d = scene.depth_raster((-0.4, -0.39), 0.01, 80, 80)
    cells = d.reshape(4, 20, 4, 20).mean(axis=(1, 3))
    assert cells.std() / cells.mean() < 0.025, cells
    assert d.mean() == pytest.approx(voxels * voxel, rel=0.02)
    assert (d > 0).mean() == 1.0  # a cover, not confetti
    assert stats.subSteps >= 4 and stats.growthPasses >= stats.subSteps


def test_a_deep_snowfall_grows_in_thin_layers_instead_of_piling():
    # Ten voxels in one stage with the default 4 sub-steps: each growth would lay 2.5 voxels,
    # and its noisy thick spots (30 % of this snowfall) would be over the band's half width, to
    # be grown in the settle rounds or piled. The stage takes a growth per half voxel instead.
    voxel = 0.03
    scene, stats, area, before = flat_scene(10 * voxel, voxel=voxel)
    assert stats.subSteps >= 20
    assert stats.piled < 0.01 * stats.emitted
    assert closes(stats) < 1e-3
    brought = stats.emitted - stats.left - stats.discarded
    assert scene.snow_volume() - before == pytest.approx(brought, rel=0.01)
    d = scene.depth_raster((-0.4, -0.39), 0.01, 80, 80)
    cells = d.reshape(4, 20, 4, 20).mean(axis=(1, 3))
    assert cells.std() / cells.mean() < 0.025, cells  # the flat fixture's bound, as above
    assert (d > 0).mean() == 1.0


@pytest.mark.parametrize("radius", [2.0, 3.0])  # the schema's default and the largest kernel
def test_a_shadow_edge_is_no_wider_than_the_kernel_and_two_voxels(radius):
    # Windless, no lift: packages fall straight down from a source whose edge is x = 0, so
    # the snow's own edge is a step there and all its width is the deposition's. The kernel
    # (radius R voxels) alone gives a 10-90 % rise of about 0.9 R; the bound allows 2 voxels
    # more for the landing on the layer's rim and the growth. A landing test sized by the
    # light package's own volume cancelled most landings on a voxel's roughness and moved
    # them a package radius away: 10-11 cm here.
    voxel = 0.02
    profile, step, x0, stats = shadow_edge("flux", voxel, radius, seed=3)
    assert rise_width(profile, step, x0, PLATEAU) <= (radius + 2) * voxel
    assert stats.cancelled == 0  # flat ground holds every landing
    assert closes(stats) < 1e-3


def test_flux_threads_do_not_change_results():
    def run(threads):
        scene = sc.Scene(voxel_size=0.02, half_width=3)
        scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
        scene.add_object("sphere", *icosphere((0, 0, 0.4), 0.4, 3), 0.5)
        p = flux_params(0.05, (-0.5, -0.5, 1.2), (1, 0, 0), (0, 1, 0), 8000, temperature=-5.0)
        p.threads, p.seed = threads, 7
        return scene, scene.run_stage(CALM, p)

    (a, sa), (b, sb) = run(1), run(2)
    sa, sb = sa.as_dict(), sb.as_dict()
    for key in sa:
        if "econds" not in key:
            assert sa[key] == sb[key], key
    ra = a.depth_raster((-0.8, -0.8), 0.02, 80, 80)
    np.testing.assert_array_equal(ra, b.depth_raster((-0.8, -0.8), 0.02, 80, 80))


def test_flux_sphere_holds_the_slope_bound_and_closes():
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 0.4), 0.4, 3), 0.5)
    before = scene.snow_volume()
    p = flux_params(0.2, (-0.5, -0.5, 1.2), (1, 0, 0), (0, 1, 0), 40000, temperature=-8.0)
    stats = scene.run_stage(CALM, p)
    assert closes(stats) < 1e-3
    # The stage ends: the traced shares' growths (0.2 m³ of snowfall over the 1 m square is 10
    # voxels, half a voxel a growth), at most 8 rounds that settle what the relaxation sheds,
    # and one closing round.
    assert stats.subSteps <= max(p.sub_steps, 20) + 9
    assert stats.maxSlopeDeg <= 90 - stats.thetaAORDeg + 5
    # What slides off the sphere crowds at its foot: more than the band's half width a share's
    # growth there waits for the next growth, so a layer is at most 3 voxels, 4 one-voxel
    # passes with rounding, and so is each of its 3 corrections.
    assert stats.deferred > 0.0
    assert stats.growthPasses <= 16 * stats.subSteps
    brought = stats.emitted - stats.left - stats.discarded
    assert scene.snow_volume() - before == pytest.approx(brought, rel=0.03)
    # Nothing on the sphere where its normal is flatter than the angle of repose allows.
    el = np.radians(np.arange(0, 91, 5))
    az = np.radians(np.arange(0, 360, 10))
    E, A = np.meshgrid(el, az)
    d = np.c_[(np.cos(E) * np.cos(A)).ravel(), (np.cos(E) * np.sin(A)).ravel(), np.sin(E).ravel()]
    probe = np.array([0, 0, 0.4]) + d * (0.4 + 1.5 * 0.02)
    cover = (scene.sample_phi(probe) < 0).reshape(E.shape).mean(axis=0)
    assert cover[np.degrees(el) < sc.theta_aor_deg(-8.0) - 5].max() == 0.0
    assert cover[-1] == 1.0  # the cap is covered


def test_wet_snow_on_a_sphere_grows_no_needle_shafts():
    """At -2 C the repose cone is a needle (83.9 deg, its axis on the voxel centres below): a
    pinhole under a voxel wide, cut open, undermines every cone above it, and the cuts copy it
    upwards. Growth and relaxation must close such pinholes, not keep them: before they did,
    three stages left 93 voxels in shafts three or more high (9 / 57 / 93 after stages 0 / 1 /
    2), now 0 / 1 / 5. One in a thousand of the interface voxels is the bound: a shaft the
    cuts copy is a cone's depth tall (5 voxels here), so a handful of shafts exceeds it."""
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-0.8, -0.8, -0.2), (0.8, 0.8, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 0.5), 0.5, 4), 0.5)
    for stage in range(3):
        p = flux_params(
            0.15 * 1.2**2, (-0.6, -0.6, 1.3), (1.2, 0, 0), (0, 1.2, 0), 20000, radius=0.05,
            temperature=-2.0, stage=stage,
        )  # fmt: skip
        stats = scene.run_stage(CALM, p)
        assert closes(stats) < 1e-3
    shafts, interface = needle_shafts(scene)
    assert shafts <= 1e-3 * interface


def test_flux_snow_volume_is_what_the_packages_brought_when_piles_are_packed():
    # Warm snow (-2 °C) on a sphere half buried by three stages: the piles packed where the
    # ground's snow meets the sphere gained about a fifth of their volume beyond what they
    # carried while their gain was read before the renormalisation of their interior (read
    # after it now). What the grid gains beyond what came in is owed by the later layers, so
    # the snow's volume is what came in (emitted - left), not more. Before the layers paid
    # that debt, stage 2 booked -0.45 % of its snowfall as discarded; the bookkeeping
    # tolerance is 1e-3.
    scene = sc.Scene(voxel_size=0.02, half_width=3)
    scene.add_object("ground", *box((-1.0, -1.0, -0.2), (1.0, 1.0, 0.0)), 0.5)
    scene.add_object("sphere", *icosphere((0, 0, 0.4), 0.4, 3), 0.5)
    packed = 0.0
    for stage in range(3):
        before = scene.snow_volume()
        p = flux_params(0.2, (-0.5, -0.5, 1.2), (1, 0, 0), (0, 1, 0), 40000, temperature=-2.0)
        p.stage = stage
        stats = scene.run_stage(CALM, p)
        packed += stats.packed
        assert closes(stats) < 1e-3
        assert stats.discarded > -1e-3 * stats.emitted, stage
        brought = stats.emitted - stats.left
        assert scene.snow_volume() - before == pytest.approx(brought, rel=1e-3), stage
    assert packed > 0.01 * 0.2  # the case packs: it tests what it says


def test_a_layer_at_a_walls_foot_is_not_spread_into_the_wall():
    # Snow falls straight down beside a block standing on a slab. The ground's snow runs on
    # under the block, where the union hides it, and the union's interface there is the
    # block's face. A layer spread inside the block, or normalised by the block's face as its
    # area, thins along the wall, and the corrections make up its volume over the whole layer
    # (on `houses`, taken from the drifts at the walls' feet). One voxel from the wall the layer
    # read 0.40 of its depth further out with both, 0.71 with the face alone; 0.76-0.90 now.
    voxel = 0.02
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    scene.add_object("ground", *box((-0.8, -0.8, -0.2), (0.8, 0.8, 0.0)), 0.5)
    scene.add_object("block", *box((-0.2, -0.2, -0.1), (0.2, 0.2, 0.3)), 0.5)
    p = flux_params(2 * voxel * 0.4 * 1.2, (0.2, -0.6, 0.8), (0.4, 0, 0), (0, 1.2, 0), 40000)
    p.lift_radius_max = 0.0  # straight down, beside the block: nothing lands on it
    stats = scene.run_stage(CALM, p)
    assert closes(stats) < 1e-3
    at_wall = np.asarray(scene.depth_raster((0.2 + voxel, -0.15), voxel, 1, 16)).mean()
    further = np.asarray(scene.depth_raster((0.36, -0.15), voxel, 8, 16)).mean()
    # What the layer lacks under the kernel's edge at the wall, spread by the corrections over
    # the 20 voxels of the snowfall's width, is under 1 % of its depth (0.7 % here, seeds
    # scatter by 0.1 %); with the block's face counted as area it was 2.3 %.
    assert further == pytest.approx(2 * voxel, rel=0.015)
    assert at_wall > 0.7 * further
    # The snow settling at the wall's foot is spread, not packed as f_c shapes. When the
    # ground's voxels centred on the block's face took no layer, the ground's snow dipped
    # along the face, the normals there leaned into the wall, and their kernels found too
    # little ground: 0.3 % of the snowfall went stray.
    assert stats.stray < 1e-3 * stats.emitted


def test_error_estimate_matches_the_spread_over_seeds():
    # The reported standard error of each 20 cm cell's deposit against the standard deviation
    # of that deposit over eight seeds: an honest estimator puts their median ratio near 1.
    # With eight seeds the sample deviation itself scatters by 1/sqrt(2*7) = 27 %, and the
    # median over cells removes most of that, so [0.67, 1.5] is a fair bound.
    from coupler.output.depth_error import batch_depths, standard_error

    deposits, errors = [], []
    for seed in range(1, 9):
        scene, _, _, _ = flat_scene(0.02, voxel=0.03, count=4000, seed=seed)
        layers = batch_depths(scene.last_settles(), (-0.7, -0.7), 0.2, (8, 8), 0.06)
        deposits.append(layers.sum(axis=0))
        errors.append(standard_error(layers))
    spread = np.std(deposits, axis=0, ddof=1)
    ratio = np.median(np.mean(errors, axis=0) / spread)
    assert 0.67 <= ratio <= 1.5, ratio


@pytest.mark.parametrize("target", [0.1, 0.05])
def test_target_error_sets_the_package_count(target):
    # 100 packages asked, at 20 cm cells: the pilot's count comes from the Poisson guess
    # (cells / target²), and each share but the last measures again, counting the weight of
    # the packages already out. The error reached is within 20 % of the target: the median over
    # 64 cells of a 4-batch estimate scatters by about 6 % at each of the last re-measure and
    # the end. The rule n (e / t)², blind to the pilot's heavier packages, reached 0.77-1.23 t.
    scene, stats, _, _ = flat_scene(
        0.02, voxel=0.03, count=100, target_error=target, error_cell=0.2, max_packages=10**6
    )
    assert stats.packages > 100
    assert stats.packagesNeeded == 0
    assert 0.8 * target < stats.relativeError < 1.2 * target, stats.relativeError
    assert closes(stats) < 1e-3
