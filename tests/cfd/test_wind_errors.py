"""Broken wind cases fail with a FoamError that names the step and shows the log's tail."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from coupler.wind.case import WindCase
from coupler.wind.foam_run import FoamError, run_app
from tests.helpers.wind import cube_case, cube_stl


@pytest.mark.cfd
def test_open_surface_is_rejected(tmp_path):
    mesh = meshio.read(cube_stl(tmp_path / "cube.stl"))
    triangles = mesh.cells_dict["triangle"]
    top = np.all(np.isclose(mesh.points[triangles][:, :, 2], 1.0), axis=1)  # the cube's lid
    meshio.write(tmp_path / "open.stl", meshio.Mesh(mesh.points, [("triangle", triangles[~top])]))
    wc = cube_case(tmp_path / "case")
    with pytest.raises(FoamError) as caught:
        wc.solve(tmp_path / "open.stl", 0)
    assert caught.value.step == "surface check"
    assert "not a closed surface" in str(caught.value) and "open edges" in str(caught.value)


@pytest.mark.cfd
def test_location_in_mesh_inside_a_solid(tmp_path):
    wc = cube_case(tmp_path / "case")
    wc.location_in_mesh = (0.013, 0.021, 0.5)  # inside the cube
    with pytest.raises(FoamError) as caught:
        wc.solve(cube_stl(tmp_path / "cube.stl"), 0)
    assert caught.value.step == "locationInMesh check"
    assert "inside the snow surface" in caught.value.reason


@pytest.mark.cfd
def test_meshing_a_solid_is_caught_after_snappy(tmp_path, monkeypatch):
    # Without the geometric pre-check, snappy meshes the cube's inside; the patch check
    # after snappy must still stop the run before any solve.
    monkeypatch.setattr(WindCase, "check_location", lambda self, *args: None)
    wc = cube_case(tmp_path / "case")
    wc.location_in_mesh = (0.013, 0.021, 0.5)
    with pytest.raises(FoamError) as caught:
        wc.solve(cube_stl(tmp_path / "cube.stl"), 0)
    error = caught.value
    assert error.step == "snappyHexMesh" and "not the open air" in error.reason
    assert error.log is not None and error.log.name == "log.snappyHexMesh"
    assert "--- last 30 lines ---" in str(error)
    assert not (tmp_path / "case" / "1").exists()  # nothing published


@pytest.mark.cfd
def test_diverging_run(tmp_path):
    wc = cube_case(tmp_path / "case", solver="pisoFoam")
    wc.delta_t = 5.0  # Courant number ~100 on the cube
    with pytest.raises(FoamError) as caught:
        wc.solve(cube_stl(tmp_path / "cube.stl"), 0)
    error = caught.value
    assert error.step == "pisoFoam" and "diverged" in error.reason
    assert "Courant Number" in error.reason
    assert error.log is not None and error.log.name == "log.pisoFoam"
    assert "sigFpe" in str(error)  # the tail shows the trapped exception
    assert not (tmp_path / "case" / "1").exists()


@pytest.mark.cfd
def test_fatal_error_names_the_app(tmp_path):
    (tmp_path / "system").mkdir()  # no controlDict: every application stops at once
    with pytest.raises(FoamError) as caught:
        run_app(tmp_path, "blockMesh")
    assert caught.value.step == "blockMesh" and "FOAM FATAL" in caught.value.reason
    assert (tmp_path / "log.blockMesh").is_file()
