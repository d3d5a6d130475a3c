"""Scour zones: where the CFD wall faces have u* > u*t, landing packages saltate on
instead of settling. Flat slab in a uniform log-law wind along +x, 3 cm of snow."""

import numpy as np
import pytest

import snow_core as sc
from tests.helpers.meshes import box
from tests.helpers.saltation_slab import WIND as WIND_3MS
from tests.helpers.saltation_slab import slab_scene, slab_stage
from tests.helpers.volumes import closes

WIND = sc.Wind(speed=2.0, direction=(1, 0, 0), roughness=2e-4, reference_height=1.0)
STRIP = 0.2  # faces whose centre has |x| < STRIP scour
FACE = 0.1  # face size [m]


def faces(u_inside: float, u_outside: float = 0.1):
    """Ground faces of 0.1 m on z = 0 over the slab, u* = u_inside in the strip |x| < 0.2."""
    c = (np.arange(24) + 0.5) * FACE - 1.2
    x, y = np.meshgrid(c, c, indexing="ij")
    points = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    u_star = np.where(np.abs(points[:, 0]) < STRIP, u_inside, u_outside)
    return points, u_star


def run(u_inside: float | None, threshold: float = 0.2, law: str = "threshold", u_outside=0.1):
    scene = sc.Scene(voxel_size=0.03, half_width=3)
    scene.add_object("ground", *box((-1.2, -1.2, -0.3), (1.2, 1.2, 0.0)), 0.5)
    p = sc.StageParams()
    p.temperature = -10.0
    p.volume = 0.03 * 1.8 * 1.6
    p.source_origin, p.source_u, p.source_v = (-1.4, -0.8, 0.3), (1.8, 0, 0), (0, 1.6, 0)
    p.package_radius, p.min_slide_radius = 0.03, 0.027
    if u_inside is not None:
        points, u_star = faces(u_inside, u_outside)
        p.scour_points = [tuple(q) for q in points]
        p.scour_sizes = [FACE] * len(points)
        p.scour_u_star = u_star.tolist()
        p.scour_threshold = threshold
        p.scour_law = law
    stats = scene.run_stage(WIND, p, trace=True)
    return scene, stats, scene.last_trace()


@pytest.fixture(scope="module")
def calm_bed():
    return run(None)


@pytest.fixture(scope="module")
def scoured():
    return run(0.5)


def test_threshold_above_every_ustar_changes_nothing(calm_bed):
    _, base, _ = calm_bed
    _, same, _ = run(0.5, threshold=0.6)
    for key in ("deposited", "left", "collisions", "slidePackages", "levelSet", "packed"):
        assert getattr(same, key) == getattr(base, key), key
    assert same.hops == 0


def test_no_package_settles_in_the_scour_strip(scoured):
    _, stats, trace = scoured
    # Measured 619 hops for 764 packages (a landing can hop again): > 100 asks only that the
    # strip scours at all, the placement checks below say where.
    assert stats.hops > 100
    # Points with |x| < 0.2 are nearest a scouring face (the faces tile the plane), so no
    # deposit or pack lands there; 1 cm (a third of a voxel) for the shift of the collision
    # plane (eq. 3.24) between the tested landing and the deposit's centre.
    for key in ("deposits", "packs"):
        x = trace[key][:, 0]
        assert not np.any(np.abs(x) < STRIP - 0.01), (key, x[np.abs(x) < STRIP])
    assert closes(stats) < 1e-3
    assert stats.discarded < 0.01 * stats.emitted


def test_the_strip_stays_bare_and_the_snow_goes_downwind(calm_bed, scoured):
    # Depth on a 1 cm raster across the middle 1 m of the slab, by column of x.
    def profile(scene):
        d = scene.depth_raster((-1.0, -0.5), 0.01, 200, 100)
        return np.linspace(-1.0, 0.99, 200), d.mean(axis=1)

    x, calm = profile(calm_bed[0])
    _, scour = profile(scoured[0])
    inner = np.abs(x) < STRIP - 0.05  # away from the edges a deposit next to it covers
    # Bare in the strip: under 10 % of the calm-bed depth there (calm bed: 3 cm).
    assert scour[inner].mean() < 0.1 * calm[inner].mean(), (scour[inner].mean(), calm[inner])

    # What would have settled there settles further downwind, never upwind: the volume the
    # deposits and packs gained upwind of the strip is the calm bed's, and downwind the calm
    # bed's strip and downwind together, within 5 % (the depth itself is lumpy, packages being
    # as large as the 3 cm layer: 10 cm bins scatter by 15 %). The bed's edge is left out of
    # the upwind side: within a package diameter and the repose cut of the 3 cm bed (10 cm) of
    # the bare strip, deposits slide into it and the relaxation cuts the edge back, and that
    # snow hops downwind too.
    edge = STRIP + 0.1

    def gained(trace, lo: float, hi: float) -> float:
        total = 0.0
        for key, vol in (("deposits", "deposit_volumes"), ("packs", "pack_volumes")):
            x = trace[key][:, 0]
            total += trace[vol][(x > lo) & (x <= hi)].sum()
        return total

    calm_trace, scour_trace = calm_bed[2], scoured[2]
    assert gained(scour_trace, -9, -edge) == pytest.approx(gained(calm_trace, -9, -edge), rel=0.05)
    assert gained(scour_trace, -edge, 9) == pytest.approx(gained(calm_trace, -edge, 9), rel=0.05)


def test_bad_scour_input_names_the_field():
    scene = sc.Scene(voxel_size=0.03, half_width=3)
    scene.add_object("ground", *box((-1.2, -1.2, -0.3), (1.2, 1.2, 0.0)), 0.5)
    p = sc.StageParams()
    p.volume = 0.001
    p.package_radius, p.min_slide_radius = 0.03, 0.027
    p.scour_points, p.scour_sizes, p.scour_u_star = [(0, 0, 0)], [0.1, 0.1], [0.5]
    p.scour_threshold = 0.2
    with pytest.raises(ValueError, match="scour_sizes"):
        scene.run_stage(WIND, p)
    p.scour_sizes, p.scour_u_star = [0.1], [-1.0]
    with pytest.raises(ValueError, match="scour_u_star"):
        scene.run_stage(WIND, p)
    p.scour_u_star, p.scour_threshold = [0.5], 0.0
    with pytest.raises(ValueError, match="scour_threshold"):
        scene.run_stage(WIND, p)
    p.scour_threshold, p.scour_law = 0.2, "sticky"
    with pytest.raises(ValueError, match="scour_law"):
        scene.run_stage(WIND, p)


def test_tominaga_law_settles_one_minus_ustar_ratio_squared():
    # u* = u*t/2 on every face: a landing settles with probability 1 - 1/4, so a quarter of
    # the landings hop (binomial, ~12k landings: sigma 0.004; tolerance 0.02).
    _, stats, _ = run(0.1, threshold=0.2, law="tominaga", u_outside=0.1)
    share = stats.hops / stats.scourLandings
    assert share == pytest.approx(0.25, abs=0.02), stats
    assert closes(stats) < 1e-3


def test_saltation_against_a_wall_settles_at_its_foot():
    # Scour everywhere (u* = 0.5 > u*t) on a slab with a wall across the wind at x = 0.3: the
    # saltating snow cannot climb the wall, its flux converges at the foot and settles there
    # (StageStats.saltationStops) instead of being packed as stuck packages (was 40 % packed).
    scene = sc.Scene(voxel_size=0.03, half_width=3)
    scene.add_object("ground", *box((-1.2, -1.2, -0.3), (1.2, 1.2, 0.0)), 0.8)
    scene.add_object("wall", *box((0.3, -1.2, -0.01), (0.6, 1.2, 0.5)), 0.5)
    p = sc.StageParams()
    p.temperature, p.volume = -3.0, 0.03 * 1.6 * 1.6
    p.source_origin, p.source_u, p.source_v = (-1.6, -0.8, 0.3), (1.6, 0, 0), (0, 1.6, 0)
    p.package_radius, p.min_slide_radius = 0.04, 0.03
    points, u_star = faces(0.5, 0.5)
    ground = (points[:, 0] < 0.3) | (points[:, 0] > 0.6)
    p.scour_points = [tuple(q) for q in points[ground]]
    p.scour_sizes = [FACE] * int(ground.sum())
    p.scour_u_star = u_star[ground].tolist()
    p.scour_threshold = 0.2
    stats = scene.run_stage(WIND, p, trace=True)
    assert closes(stats) < 1e-3
    assert stats.saltationStops > 0
    assert stats.packed < 0.1 * stats.emitted  # measured 3.6 %
    # What settles lies against the wall's foot (within 0.3 m upwind of it), not on the
    # scoured ground before it; the rest leaves the slab.
    x = scene.last_trace()["deposits"][:, 0]
    v = scene.last_trace()["deposit_volumes"]
    assert v[(x > 0.0) & (x < 0.35)].sum() > 0.9 * v[x < 0.35].sum()  # measured 0.99


def test_saltation_settles_on_lumpy_snow_as_on_bare_ground():
    # One wind's faces for two stages (the coupler reusing a wind), u* = 0.143 just under
    # u*t = 0.15 with the tominaga law: a landing settles with probability 0.09, so the snow
    # creeps downwind a few decimetres. Stage 1 lands on stage 0's lumpy snow with the same u*,
    # so about as much should settle on the slab. Measured 0.937 then 0.882 (ratio 0.94); when
    # a saltation settling where the snow could not rest saltated on, 0.61 (ratio 0.65).
    scene = slab_scene()
    shares = []
    for stage in range(2):
        stats = scene.run_stage(WIND_3MS, slab_stage(stage))
        assert closes(stats) < 1e-3
        assert stats.packed < 0.05 * stats.emitted  # measured 0.0 / 1.0 %
        shares.append(stats.deposited / stats.emitted)
    assert shares[0] > 0.9  # measured 0.937: bare ground holds nearly all of it
    assert shares[1] > 0.85 * shares[0], shares
