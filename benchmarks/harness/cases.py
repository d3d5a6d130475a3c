"""Benchmark cases: built-in scenes with a sweep's snowProperties overrides."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any


def make_case(path: Path, scene: str, overrides: dict[str, Any], **params: float) -> Path:
    """Write a built-in scene (``params`` go to its generator), then edit its snowProperties
    (dotted keys) with foamlib."""
    from coupler.case.scenes import write_scene
    from coupler.config import edit_properties

    if path.exists():
        shutil.rmtree(path)
    write_scene(path, scene, **params)
    edit_properties(path, overrides)
    return path


def scene_defaults(scene: str) -> Any:
    """The shipped SnowProperties of a built-in scene (for minSlideRadius clamps, depths …)."""
    from coupler.case.scenes import SCENES

    return SCENES[scene]().properties


def slide_radius(scene: str, radius: float, voxel: float) -> float:
    """minSlideRadius for a package radius: the scene's ratio, clamped to [voxel, radius]."""
    p = scene_defaults(scene).packages
    return float(min(radius, max(voxel, radius * p.min_slide_radius / p.radius)))


def work_dir(name: str) -> Path:
    """A scratch folder for the cases of one benchmark (removed by the caller)."""
    return Path(tempfile.mkdtemp(prefix=f"snowdrift-bench-{name}-"))
