"""Snowflakes: the radius and density formulas, templates, the flake system's invariants."""

import math

import numpy as np
import pytest
import pyvista as pv

import snow_core as sc
from coupler.flakes import meshes as flake_meshes
from coupler.flakes.animate import quaternion_matrices, vtk_rotation_degrees
from tests.helpers.meshes import box


def scene_with_cube(voxel=0.05):
    scene = sc.Scene(voxel_size=voxel, half_width=3)
    scene.add_object("ground", *box((-3, -3, -0.5), (3, 3, 0)), 0.8)
    scene.add_object("cube", *box((-0.5, -0.5, -0.1), (0.5, 0.5, 1.0)), 0.5)
    return scene


def params(origin=(-2.5, -2.5, 2.0), u=(5, 0, 0), v=(0, 5, 0), temperature=-3.0):
    p = sc.FlakeParams()
    p.temperature = temperature
    p.source_origin, p.source_u, p.source_v = origin, u, v
    return p


# --- eq. 3.1 and 3.2 ---------------------------------------------------------------------


@pytest.mark.parametrize("t", [-25.0, -8.5, -3.0, -1.5, -1.0, -0.5, -0.061, -0.03, 0.0])
def test_radius_and_density_formulas(t):
    r = 0.0075 * abs(t) ** -0.35 if t <= -0.061 else 0.02  # eq. 3.1
    c = 0.085 if t < -1.0 else 0.362  # eq. 3.2: dry below -1 C, wet from -1 C up
    assert sc.flake_radius(t) == pytest.approx(r, rel=1e-12)
    assert sc.flake_density(t) == pytest.approx(c / r, rel=1e-12)
    assert sc.is_dry_snow(t) == (t < -1.0)
    assert flake_meshes.flake_radius(t) == sc.flake_radius(t)  # one implementation
    assert flake_meshes.triangles_per_layer(t) == (10 if t < -1.0 else 40)


def test_flake_radius_spread_and_density_per_flake():
    scene = sc.Scene(voxel_size=0.05, half_width=3)
    scene.add_object("ground", *box((-3, -3, -0.5), (3, 3, 0)), 0.8)
    for t in (-12.0, -3.0, -0.5):
        flakes = sc.FlakeSystem(scene, params(temperature=t), count=20000, seed=2)
        r0 = sc.flake_radius(t)
        assert flakes.mean_radius == pytest.approx(r0)
        scale = np.asarray(flakes.radii) / r0
        assert scale.min() >= 0.5 and scale.max() <= 1.5  # ±50 %
        assert scale.min() < 0.51 and scale.max() > 1.49  # the whole range is used
        assert abs(scale.mean() - 1.0) < 0.01
        np.testing.assert_allclose(flakes.scales, scale, rtol=1e-12)
        c = 0.085 if t < -1 else 0.362
        np.testing.assert_allclose(flakes.densities, c / np.asarray(flakes.radii), rtol=1e-12)
        ids = np.asarray(flakes.template_ids)
        assert ids.min() == 0 and ids.max() == 255


# --- templates ---------------------------------------------------------------------------


def test_written_templates_are_each_one_connected_piece(tmp_path):
    # test_flake_meshes checks the meshes in memory with a union-find; here VTK's own
    # connectivity filter checks what lands in templates.vtp, at the dry/wet boundary -1 C.
    templates = flake_meshes.build_templates(-1.0, count=256, seed=5)
    flake_meshes.write_templates(templates, tmp_path / "templates.vtp")
    poly = pv.read(tmp_path / "templates.vtp")
    layers = math.ceil(sc.flake_radius(-1.0) / flake_meshes.LAYER_RADIUS)
    tid, part = poly.cell_data["template"], poly.cell_data["part"]
    assert set(np.unique(tid)) == set(range(256))
    for t in range(0, 256, 15):
        for p in (0, 1):
            piece = poly.extract_cells(np.flatnonzero((tid == t) & (part == p)))
            assert piece.n_cells == layers * 40  # wet at -1 C: 40 per layer
            regions = piece.connectivity("all")
            assert len(np.unique(regions.cell_data["RegionId"])) == 1


# --- the flake system --------------------------------------------------------------------


def test_count_constant_and_no_flake_inside_the_snow():
    scene = scene_with_cube()
    flakes = sc.FlakeSystem(scene, params(), count=3000, seed=1)
    wind = sc.Wind(speed=4.0, direction=(1, 0.3, 0), roughness=0.01, reference_height=2.0)
    phi = scene.sample_phi(np.asarray(flakes.positions))
    assert phi.min() > 0.0
    for _ in range(60):
        flakes.step_frame(wind, 1 / 30)
        positions = np.asarray(flakes.positions)
        assert positions.shape == (3000, 3) and flakes.count == 3000
        assert np.isfinite(positions).all()
        assert scene.sample_phi(positions).min() > 0.0  # never inside the union snow
        assert len(flakes.template_ids) == len(flakes.orientations) == 3000
    c = flakes.counters
    assert c["hits"] > 100  # the invariant was exercised: many flakes reached the snow
    assert c["stalled"] == 0 and c["respawned"] == c["hits"] + c["left"]  # one for one
    assert flakes.frame == 60 and flakes.time == pytest.approx(2.0)


def test_a_thin_plate_is_not_crossed():
    # 2 voxels thick, thinner than a step of d_max = 0.9 * 2 * beta (3.6 voxels).
    scene = sc.Scene(voxel_size=0.05, half_width=3)
    scene.add_object("ground", *box((-3, -3, -0.5), (3, 3, 0)), 0.8)
    scene.add_object("plate", *box((-2, -2, 1.0), (2, 2, 1.1)), 0.5)
    p = params(origin=(-1.5, -1.5, 2.5), u=(3, 0, 0), v=(0, 3, 0))
    p.prefill = False
    flakes = sc.FlakeSystem(scene, p, count=2000, seed=3)
    for _ in range(90):
        flakes.step_frame(sc.Wind(speed=0.0), 1 / 30)
        z = np.asarray(flakes.positions)[:, 2]
        assert z.min() > 1.1  # nothing got below the plate
    assert flakes.counters["hits"] > 500


def test_results_do_not_depend_on_the_thread_count():
    scene = scene_with_cube()
    wind = sc.Wind(speed=3.0, direction=(1, 0, 0), roughness=0.01, reference_height=2.0)
    runs = []
    for threads in (1, 2):
        p = params()
        p.threads = threads
        flakes = sc.FlakeSystem(scene, p, count=2000, seed=7)
        for _ in range(20):
            flakes.step_frame(wind, 1 / 24)
        runs.append((np.asarray(flakes.positions), flakes.counters["respawned"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]


def test_a_flake_released_in_still_air_reaches_its_terminal_speed():
    scene = sc.Scene(voxel_size=0.1, half_width=3)
    scene.add_object("ground", *box((-3, -3, -0.5), (3, 3, 0)), 0.8)
    for t in (-8.0, -0.5):  # dry and wet: different u_max intervals and densities
        p = params(origin=(-1, -1, 60), u=(2, 0, 0), v=(0, 2, 0), temperature=t)
        p.prefill = False
        p.start_at_rest = True
        flakes = sc.FlakeSystem(scene, p, count=300, seed=4)
        u_max, rho = np.asarray(flakes.u_max), np.asarray(flakes.densities)
        terminal = u_max * np.sqrt(1.0 - 1.29 / rho)  # buoyancy in still air: not u_max
        np.testing.assert_allclose(flakes.terminal_speeds, terminal, rtol=1e-12)
        assert np.abs(np.asarray(flakes.velocities)).max() == 0.0
        flakes.step_frame(sc.Wind(speed=0.0), 0.02)
        early = np.linalg.norm(flakes.velocities, axis=1)
        assert (early < 0.6 * terminal).all()  # still accelerating after 20 ms
        for _ in range(40):
            flakes.step_frame(sc.Wind(speed=0.0), 0.05)
        assert flakes.counters["respawned"] == 0  # all still in the air (fell < 60 m)
        v = np.asarray(flakes.velocities)
        np.testing.assert_allclose(-v[:, 2], terminal, rtol=1e-4)
        assert np.abs(v[:, :2]).max() < 1e-9  # straight down


def test_orientation_quaternions_and_vtk_rotation_angles_agree():
    import vtk

    rng = np.random.default_rng(1)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    m = quaternion_matrices(q)
    angles = vtk_rotation_degrees(q)
    for i in range(len(q)):
        t = vtk.vtkTransform()  # what vtkGlyph3DMapper does in ROTATION mode
        t.RotateZ(angles[i, 2])
        t.RotateX(angles[i, 0])
        t.RotateY(angles[i, 1])
        vm = np.array([[t.GetMatrix().GetElement(r, c) for c in range(3)] for r in range(3)])
        np.testing.assert_allclose(vm, m[i], atol=1e-9)
        w = vtk.vtkTransform()  # and in QUATERNION mode: RotateWXYZ
        angle = 2 * math.degrees(math.acos(np.clip(q[i, 0], -1, 1)))
        w.RotateWXYZ(angle, *q[i, 1:])
        wm = np.array([[w.GetMatrix().GetElement(r, c) for c in range(3)] for r in range(3)])
        np.testing.assert_allclose(wm, m[i], atol=1e-9)


def test_flake_angles_advance_by_omega():
    scene = sc.Scene(voxel_size=0.1, half_width=3)
    scene.add_object("ground", *box((-3, -3, -0.5), (3, 3, 0)), 0.8)
    p = params(origin=(-1, -1, 60), u=(2, 0, 0), v=(0, 2, 0))
    p.prefill = False  # all high above the ground: nobody is respawned in 0.5 s
    flakes = sc.FlakeSystem(scene, p, count=500, seed=4)
    a0 = np.asarray(flakes.angles)
    flakes.step_frame(sc.Wind(speed=0.0), 0.5)
    assert flakes.respawned == 0
    step = np.mod(np.asarray(flakes.angles) - a0, 2 * math.pi)
    # eq. 3.10 with omega in [pi/4, pi/3] rad/s (thesis §3.4.1)
    assert step.min() >= math.pi / 4 * 0.5 - 1e-9 and step.max() <= math.pi / 3 * 0.5 + 1e-9


def test_bad_parameters_are_rejected():
    scene = scene_with_cube()
    with pytest.raises(ValueError, match="count"):
        sc.FlakeSystem(scene, params(), count=0)
    p = params()
    p.radius_spread = 1.5
    with pytest.raises(ValueError, match="radius_spread"):
        sc.FlakeSystem(scene, p, count=10)
    with pytest.raises(ValueError, match="source"):
        sc.FlakeSystem(scene, params(origin=(-0.2, -0.2, 0.5), u=(0.4, 0, 0), v=(0, 0.4, 0)), 10)
    flakes = sc.FlakeSystem(scene, params(), count=10)
    with pytest.raises(ValueError, match="dt_frame"):
        flakes.step_frame(sc.Wind(speed=0.0), 0.0)


# --- the command -------------------------------------------------------------------------
