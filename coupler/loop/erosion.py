"""The erosion step of a stage: take snow off where u* > u*t and hand it to the core.

The Naaim law (:mod:`coupler.wind.friction`) gives each CFD wall face an eroded depth over the
stage; the core erodes that much snow and returns it as packages entrained in this stage
(``params.entrain_*``). The same faces set how much of what lands settles
(``params.scour_*``, ``snowfall.erosion.deposition``).

Usage::

    record = erode(scene, props, faces, params, moved)   # an ErosionRecord for stats.json
"""

from __future__ import annotations

import numpy as np

import snow_core
from coupler.config import SnowProperties
from coupler.loop.record import ErosionRecord
from coupler.wind.friction import WallFaces, eroded_depth

HOURS = 3600.0


def erode(
    scene: snow_core.Scene,
    props: SnowProperties,
    faces: WallFaces,
    params: snow_core.StageParams,
    moved: float = 0.0,
    fraction: float = 1.0,
) -> ErosionRecord:
    """Erode ``scene``'s snow under ``faces`` and set ``params``' scour and entrainment.

    ``moved`` is how far the snow surface moved since the wind was solved: a reused wind's
    faces lie up to that far from the snow, so each face reaches that much further.
    ``fraction`` is the share of the stage's time this erodes for (a piece of a split stage).
    """
    erosion = props.snowfall.erosion
    seconds = fraction * props.snowfall.duration * HOURS / props.snowfall.stages
    depth = eroded_depth(faces.u_star, erosion, props.air_density, seconds)
    record = ErosionRecord(
        faces=int(len(depth)),
        erodingFaces=int(np.count_nonzero(depth > 0)),
        maxUStar=float(faces.u_star.max()),
        maxDepth=float(depth.max()),
        volume=0.0,
        packages=0,
    )
    params.scour_points = [tuple(p) for p in faces.centres.tolist()]
    params.scour_sizes = (np.sqrt(faces.areas) + moved).tolist()
    params.scour_u_star = faces.u_star.tolist()
    params.scour_threshold = erosion.u_star_threshold
    params.scour_law = erosion.deposition
    if not np.any(depth > 0):
        return record  # nothing above the threshold: nothing to erode
    voxel, radius = props.level_set.voxel_size, props.packages.radius
    result = scene.erode(
        np.ascontiguousarray(faces.centres),
        np.ascontiguousarray(depth),
        radius=float(np.sqrt(np.median(faces.areas))),
        release_height=max((props.level_set.half_width + 1) * voxel, 2 * radius),
        package_volume=4.0 / 3.0 * np.pi * radius**3,
    )
    params.entrain_positions = [tuple(p) for p in np.asarray(result["positions"]).tolist()]
    params.entrain_volumes = np.asarray(result["volumes"]).tolist()
    record.volume = float(result["volume"])
    record.packages = len(params.entrain_volumes)
    return record
