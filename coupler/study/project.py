"""The project's entry points a study uses, imported in one place.

Studies build on what a user does by hand: write a scene, edit snowProperties, run a case,
read its stats and depth rasters. Everything the study package takes from the rest of
``coupler`` comes through this module, so a move of those modules changes this file only.
"""

from __future__ import annotations

from coupler.case.checks import check_ranks
from coupler.case.layout import (
    TRI_SURFACE_DIR,
    atomic_path,
    generated_paths,
    install_template,
    is_case,
    stage_dir,
)
from coupler.case.scenes import SCENES, scene_names, write_scene
from coupler.case.surfaces import SurfaceError
from coupler.config import (
    PROPERTIES_FILE,
    SnowProperties,
    SnowPropertiesError,
    edit_properties,
    load_properties,
)
from coupler.errors import RunError
from coupler.loop.stages import run_case
from coupler.output.files import depth_image, read_stats, write_json, write_mesh
from coupler.wind.foam_run import FoamError, foam_env, mpirun_prefix

__all__ = [
    "PROPERTIES_FILE",
    "SCENES",
    "TRI_SURFACE_DIR",
    "FoamError",
    "RunError",
    "SnowProperties",
    "SnowPropertiesError",
    "SurfaceError",
    "atomic_path",
    "check_ranks",
    "depth_image",
    "edit_properties",
    "foam_env",
    "generated_paths",
    "install_template",
    "is_case",
    "load_properties",
    "mpirun_prefix",
    "read_stats",
    "run_case",
    "scene_names",
    "stage_dir",
    "write_json",
    "write_mesh",
    "write_scene",
]
