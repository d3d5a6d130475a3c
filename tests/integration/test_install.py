"""The installed environment: one interpreter has the engine and every library the product uses."""

import importlib
import shutil
import subprocess

import pytest


def test_snow_core_is_built_against_openvdb_10():
    import snow_core

    assert snow_core.openvdb_version().startswith("10.")


@pytest.mark.parametrize("module", ["gmsh", "meshio", "pyvista", "foamlib", "coupler"])
def test_product_dependencies_import(module: str):
    assert importlib.import_module(module) is not None


def test_console_script_lists_every_command():
    exe = shutil.which("snowdrift")
    assert exe is not None, "the snowdrift console script is not on PATH; run ./Allsetup"
    out = subprocess.run([exe, "--help"], capture_output=True, text=True, check=True).stdout
    for command in ("new", "run", "render", "flakes", "bench", "clean"):
        assert command in out
