"""The bridge to the core (``snow_core``): the scene, a stage's parameters and its wind.

Usage::

    scene = build_scene(case_dir, props)                   # solid and snow level sets
    domain = run_domain(props, scene_box)                  # where packages are traced
    params = stage_params(props, stage, domain)            # snow_core.StageParams
    wind = core_wind(props.wind_for_stage(stage), sampled) # snow_core.Wind
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv
from tqdm import tqdm

import snow_core
from coupler.case.checks import check_object_scale
from coupler.case.layout import PROPERTIES_FILE, TRI_SURFACE_DIR
from coupler.case.surfaces import load_closed_surface
from coupler.config import Snowfall, SnowProperties, Wind
from coupler.config.schema import MAX_TARGET_ERROR
from coupler.errors import RunError
from coupler.output.files import surface_mesh
from coupler.wind.sample import SampledWind

ERROR_CELL = 1.0  # [m] the horizontal cell of a stage's relative error (stats.json)


@dataclass
class Box:
    lo: np.ndarray
    hi: np.ndarray

    def union(self, other: Box) -> Box:
        return Box(np.minimum(self.lo, other.lo), np.maximum(self.hi, other.hi))

    def intersect(self, other: Box) -> Box:
        return Box(np.maximum(self.lo, other.lo), np.minimum(self.hi, other.hi))


def source_box(props: SnowProperties) -> Box:
    s = props.snowfall.source
    corners = np.array([s.origin]) + np.array([[0, 0], [1, 0], [0, 1], [1, 1]]) @ np.array(
        [s.u, s.v]
    )
    return Box(corners.min(axis=0), corners.max(axis=0))


def run_domain(props: SnowProperties, scene: Box) -> Box:
    """Where the core traces packages: the scene and the spawn rectangle, 5 m above both.
    Upstream of the scene packages may still drift in; below its bottom nothing is left to
    land on."""
    reach = scene.union(source_box(props))
    return Box(reach.lo.copy(), reach.hi + np.array([0.0, 0.0, 5.0]))


def check_source(props: SnowProperties, scene: Box, source: Box) -> None:
    """Reject a spawn rectangle from which no package can reach the scene."""
    where = f"{PROPERTIES_FILE}: snowfall.source"
    if source.lo[2] < scene.lo[2]:
        raise RunError(
            f"{where} lies below the bottom of the scene (z = {scene.lo[2]:g}): raise it"
        )
    overlap = np.all(source.lo[:2] <= scene.hi[:2]) and np.all(source.hi[:2] >= scene.lo[:2])
    windy = any(props.wind_for_stage(k).speed > 0 for k in range(props.snowfall.stages))
    if not overlap and not windy:
        raise RunError(
            f"{where} (x {source.lo[0]:g}…{source.hi[0]:g}, y {source.lo[1]:g}…{source.hi[1]:g}) "
            f"lies outside the scene (x {scene.lo[0]:g}…{scene.hi[0]:g}, "
            f"y {scene.lo[1]:g}…{scene.hi[1]:g}) and there is no wind: no package could land. "
            "Move the rectangle over the objects"
        )


def build_scene(case_dir: Path, props: SnowProperties) -> snow_core.Scene:
    """Solid and snow level sets for every object (snow starts equal to the solid)."""
    scene = snow_core.Scene(
        voxel_size=props.level_set.voxel_size, half_width=props.level_set.half_width
    )
    for name, obj in props.objects.items():
        points, triangles = load_closed_surface(Path(case_dir) / TRI_SURFACE_DIR / obj.surface)
        check_object_scale(name, obj.surface, points, props)
        scene.add_object(name, points, triangles, obj.smoothness)
    return scene


def raised_objects(
    case_dir: Path, props: SnowProperties, ground_level: float = 0.0
) -> list[pv.PolyData]:
    """The objects rising above the ground's top ``ground_level`` (every one but the ground):
    what ``wind.nearCellSize`` wraps and where the wall faces get ``wind.snowRoughness``."""
    raised = []
    for obj in props.objects.values():
        points, triangles = load_closed_surface(Path(case_dir) / TRI_SURFACE_DIR / obj.surface)
        if np.asarray(points)[:, 2].max() > ground_level + 1e-3:
            raised.append(surface_mesh(points, triangles))
    return raised


def objects_box(
    case_dir: Path, props: SnowProperties, ground_level: float = 0.0
) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """Bounds of the objects rising above the ground (what ``wind.nearCellSize`` wraps);
    None when nothing does (bare ground)."""
    raised = raised_objects(case_dir, props, ground_level)
    if not raised:
        return None
    lows = [np.asarray(o.bounds[0::2]) for o in raised]
    highs = [np.asarray(o.bounds[1::2]) for o in raised]
    return tuple(np.min(lows, axis=0).tolist()), tuple(np.max(highs, axis=0).tolist())


def stage_params(props: SnowProperties, stage: int, domain: Box) -> snow_core.StageParams:
    params = snow_core.StageParams()
    params.temperature = props.temperature
    params.gravity = props.gravity
    params.air_density = props.air_density
    params.seed = props.seed
    params.stage = stage
    params.volume = props.snowfall.volume / props.snowfall.stages
    source = props.snowfall.source
    params.source_origin, params.source_u, params.source_v = source.origin, source.u, source.v
    p = props.packages
    params.package_radius = p.radius
    params.min_slide_radius = p.min_slide_radius
    params.slide_split = p.slide_split
    params.update_every = p.update_every
    params.slide_acceleration = p.slide_acceleration
    params.turbulent_dispersion = props.wind.turbulent_dispersion
    params.domain_min, params.domain_max = tuple(domain.lo), tuple(domain.hi)
    params.deposition = p.deposition
    params.package_count = p.count
    params.max_packages = p.max_count
    params.batches = p.batches
    params.kernel_radius = p.kernel_radius
    params.sub_steps = p.sub_steps
    params.target_error = stage_target(props.snowfall)
    params.error_cell = ERROR_CELL
    return params


def stage_target(snowfall: Snowfall) -> float:
    """The relative error each stage is traced to so that the final depth reaches
    ``snowfall.targetError``: the stages' deposits are independent and add in quadrature, so
    S stages of equal snowfall at e each leave e / sqrt(S). At most the key's own bound."""
    return min(snowfall.target_error * math.sqrt(snowfall.stages), MAX_TARGET_ERROR)


def core_wind(wind: Wind, sampled: SampledWind | None) -> snow_core.Wind:
    common = dict(
        speed=wind.speed if wind.solver != "none" else 0.0,
        direction=wind.direction,
        roughness=wind.roughness,
        reference_height=wind.reference_height,
    )
    if sampled is None:
        return snow_core.Wind(**common)
    return snow_core.Wind(
        **common,
        velocity=sampled.velocity,
        origin=sampled.origin,
        spacing=float(sampled.spacing[0]),
        fluid_mask=sampled.fluid_mask,
        k=sampled.k,
    )


def run_core(
    scene: snow_core.Scene,
    wind: snow_core.Wind,
    params: snow_core.StageParams,
    stage: int,
    trace: bool,
    bar: tqdm | None,
) -> snow_core.StageStats:
    """The core's stage: emit, fly, settle and slide the packages, with a progress bar under
    ``bar`` (none when ``bar`` is None or disabled). Returns the core's stats."""
    with tqdm(
        desc=f"stage {stage} packages",
        unit="pkg",
        leave=False,
        position=1,
        disable=bar is None or bar.disable,
    ) as packages:

        def progress(p: dict[str, Any]) -> None:
            packages.total = p.get("packages_total", packages.total)
            packages.n = p.get("packages", packages.n)  # emitted so far
            packages.set_postfix(
                {k: p[k] for k in ("collisions", "slide_packages", "updates") if k in p},
                refresh=True,
            )

        return scene.run_stage(wind, params, progress=progress, trace=trace)
