"""Built-in scenes: every surface written is closed, every snowProperties valid."""

from pathlib import Path

import meshio
import numpy as np
import pytest

from coupler.case.scenes import scene_names, write_scene
from coupler.case.surfaces import TRI_SURFACE_DIR, SurfaceError, load_closed_surface
from coupler.cli import main
from coupler.config import load_properties


@pytest.mark.parametrize("name", scene_names())
def test_scene_surfaces_are_closed(tmp_path: Path, name: str):
    write_scene(tmp_path, name)
    props = load_properties(tmp_path)
    for obj in props.objects.values():
        points, triangles = load_closed_surface(tmp_path / TRI_SURFACE_DIR / obj.surface)
        assert len(triangles) >= 12
        # Closed and consistently oriented: the divergence theorem gives a positive volume.
        a, b, c = (points[triangles[:, i]] for i in range(3))
        volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
        assert volume > 0.0


def test_sphere_scene_matches_thesis_setup(tmp_path: Path):
    write_scene(tmp_path, "sphere")
    props = load_properties(tmp_path)
    points, _ = load_closed_surface(tmp_path / TRI_SURFACE_DIR / "sphere.stl")
    radius = np.linalg.norm(points - [0.0, 0.0, 0.98], axis=1)
    np.testing.assert_allclose(radius, 1.0, atol=1e-6)  # gmsh puts every node on the sphere
    assert props.temperature == -2.0
    assert props.packages.radius == 0.05
    assert props.packages.min_slide_radius == 0.03
    assert props.objects["sphere"].smoothness == 0.8
    assert not props.wind.enabled


def test_open_surface_is_rejected(tmp_path: Path):
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    open_box = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2]])  # a tetrahedron missing a face
    path = tmp_path / "open.stl"
    meshio.write(path, meshio.Mesh(points, [("triangle", open_box)]))
    with pytest.raises(SurfaceError, match="open.stl: not a closed surface.*3 open edges"):
        load_closed_surface(path)


def test_garbage_and_missing_surfaces_are_rejected(tmp_path: Path):
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 this is not a mesh")
    with pytest.raises(SurfaceError, match="garbage.stl"):
        load_closed_surface(garbage)
    with pytest.raises(SurfaceError, match="no such surface file"):
        load_closed_surface(tmp_path / "missing.stl")


def test_cli_new_refuses_to_overwrite(tmp_path: Path):
    assert main(["new", str(tmp_path / "c"), "--scene", "flat"]) == 0
    assert main(["new", str(tmp_path / "c"), "--scene", "flat"]) == 2
    assert main(["new", str(tmp_path / "c"), "--scene", "cube", "--force"]) == 0
    assert "cube" in load_properties(tmp_path / "c").objects


def test_cli_commands_not_yet_available_fail(tmp_path: Path):
    assert main(["flakes", str(tmp_path)]) == 2


def test_clean_removes_outputs_and_keeps_inputs(tmp_path: Path):
    case = tmp_path / "c"
    assert main(["new", str(case), "--scene", "cube"]) == 0
    inputs = sorted(p.relative_to(case) for p in case.rglob("*") if p.is_file())
    for made in (
        "snow/stage_0000/surface.vtp",
        "1/U",
        "wind/stage_0000/log.simpleFoam",
        "log.blockMesh",
        ".2.tmp/U",
        "constant/triSurface/snowSurface.stl",
    ):
        (case / made).parent.mkdir(parents=True, exist_ok=True)
        (case / made).write_text("x")
    assert main(["clean", str(case)]) == 0
    assert sorted(p.relative_to(case) for p in case.rglob("*") if p.is_file()) == inputs
    assert (case / "system" / "controlDict").is_file()  # the OpenFOAM template stays
