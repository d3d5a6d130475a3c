"""Snow loads on the objects: point data ``load``/``mu`` on ``surface.vtp``.

load [kPa] = ρ_snow g d / 1000, where d is the vertical snow thickness under a point of the
snow's upward-facing top surface down to the first solid below it; μ = load / s_ref with
s_ref = C_e C_t I_s p_g (``loads`` section; p_g 0 means the snowfall's own ρ_snow g depth).
Each point belongs to the object whose surface that first solid is on. The roofs and steps
are those of :mod:`coupler.output.roofs`; the table per roof is :mod:`coupler.output.load_table`.

Usage::

    model = load_model(case_dir, props)
    add_loads(surface, scene, model)              # point data load, mu, object, loadDepth
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyvista as pv

import snow_core
from coupler.case.layout import TRI_SURFACE_DIR
from coupler.config import SnowProperties
from coupler.output.roofs import STEP_GAP, Roof, Step, find_steps, ground_of, roofs_of

UPWARD_COS = 0.05  # snow faces counted for loads: any upward normal (weighted by projection)
NO_OBJECT = -1


@dataclass
class LoadModel:
    """What turns a snow surface into loads, built once per run from the inputs."""

    names: list[str]
    solids: list[pv.PolyData]
    ground: str | None
    roofs: list[Roof]
    steps: list[Step]
    density: float  # kg/m³
    gravity: float  # m/s²
    ground_load: float  # p_g = s_k [kPa], the code's (or the snowfall's own)
    reference_load: float  # C_e C_t I_s p_g [kPa], μ = load / this
    factors: tuple[float, float, float]  # C_e, C_t, I_s
    source: tuple[np.ndarray, np.ndarray, np.ndarray] = field(repr=False)  # origin, u, v (xy)
    # The object of each raster column's solid top, per raster (coupler.output.columns).
    tops: dict[tuple, np.ndarray] = field(default_factory=dict, repr=False)

    def index(self, name: str) -> int:
        return self.names.index(name)


def load_model(case_dir: Path, props: SnowProperties, gap: float = STEP_GAP) -> LoadModel:
    """Objects, roofs, steps and load factors of a case (its surfaces and ``loads``)."""
    names = list(props.objects)
    solids = [pv.read(Path(case_dir) / TRI_SURFACE_DIR / o.surface) for o in props.objects.values()]
    ground = ground_of(names, solids)
    roofs = [r for n, s in zip(names, solids, strict=True) if n != ground for r in roofs_of(n, s)]
    loads = props.loads
    g = float(np.linalg.norm(props.gravity))
    pg = loads.ground_snow_load or loads.snow_density * g * props.snowfall.depth / 1000.0
    factors = (loads.exposure_factor, loads.thermal_factor, loads.importance_factor)
    src = props.snowfall.source
    return LoadModel(
        names=names,
        solids=solids,
        ground=ground,
        roofs=roofs,
        steps=find_steps(roofs, gap),
        density=loads.snow_density,
        gravity=g,
        ground_load=pg,
        reference_load=pg * math.prod(factors),
        factors=factors,
        source=(np.array(src.origin[:2]), np.array(src.u[:2]), np.array(src.v[:2])),
    )


def snow_below(scene: snow_core.Scene, points: np.ndarray, bottom: float) -> np.ndarray:
    """Height above the first solid below each point [m] (NaN: none above ``bottom``).

    Sphere tracing down the solid level set: a step of φ (the distance to the nearest solid)
    never passes a surface; outside the narrow band φ is its background, still a safe step.
    """
    voxel = scene.voxel_size
    q = np.array(points, dtype=np.float64)
    active = np.ones(len(q), dtype=bool)
    for _ in range(10000):
        if not active.any():
            break
        phi = np.asarray(scene.sample_solid_phi(np.ascontiguousarray(q[active])))
        done = phi < 0.02 * voxel
        idx = np.flatnonzero(active)
        q[idx[~done], 2] -= np.maximum(phi[~done], 0.01 * voxel)
        active[idx[done]] = False
        active &= q[:, 2] > bottom
    depth = points[:, 2] - q[:, 2]
    depth[q[:, 2] <= bottom] = np.nan
    return depth


def _upward(scene: snow_core.Scene, points: np.ndarray) -> np.ndarray:
    """Points on the snow's outer surface whose normal (∇φ of the snow) points upward; the
    snow/solid interface, also part of the snow-only mesh, lies inside the snow (φ < 0)."""
    h = scene.voxel_size
    p = np.asarray(points, dtype=np.float64)
    phi = np.asarray(scene.sample_phi(np.ascontiguousarray(p)))
    grad = np.empty_like(p)
    for axis in range(3):
        d = np.zeros(3)
        d[axis] = h
        plus = np.asarray(scene.sample_phi(np.ascontiguousarray(p + d)))
        minus = np.asarray(scene.sample_phi(np.ascontiguousarray(p - d)))
        grad[:, axis] = plus - minus
    norm = np.linalg.norm(grad, axis=1)
    nz = np.divide(grad[:, 2], norm, out=np.zeros(len(p)), where=norm > 0)
    return (phi > -0.5 * h) & (nz > UPWARD_COS)


def add_loads(surface: pv.PolyData, scene: snow_core.Scene, model: LoadModel) -> pv.PolyData:
    """Add point data to the snow surface: ``loadDepth`` [m] (vertical snow thickness down to
    the solid), ``load`` [kPa], ``mu`` and ``object`` (index into the case's objects, −1 where
    the point is not on an upward-facing top). Returns ``surface``."""
    n = surface.n_points
    depth = np.zeros(n)
    owner = np.full(n, NO_OBJECT, dtype=np.int32)
    if n:
        points = np.asarray(surface.points, dtype=np.float64)
        up = np.flatnonzero(_upward(scene, points))
        lo_z = float(np.asarray(scene.bounds()[0])[2]) - scene.voxel_size
        below = snow_below(scene, points[up], lo_z)
        hit = np.isfinite(below)
        up, below = up[hit], below[hit]
        depth[up] = np.maximum(below, 0.0)
        base = points[up].copy()
        base[:, 2] -= below
        owner[up] = nearest_object(base, model, scene.voxel_size)
    load = model.density * model.gravity * depth / 1000.0
    surface.point_data["loadDepth"] = depth.astype(np.float32)
    surface.point_data["load"] = load.astype(np.float32)
    surface.point_data["mu"] = (load / model.reference_load).astype(np.float32)
    surface.point_data["object"] = owner
    return surface


def nearest_object(points: np.ndarray, model: LoadModel, voxel: float) -> np.ndarray:
    """Index of the object whose surface is nearest to each point (points on the solids).

    Distances are taken only inside each object's bounding box widened by a voxel; the
    ground (which spans the scene) is queried only for the points within a voxel of another
    object and takes every other point, which spares most of the queries."""
    distance = np.full((len(points), len(model.names)), np.inf)
    for k, (name, solid) in enumerate(zip(model.names, model.solids, strict=True)):
        if name == model.ground and len(model.names) > 1:
            continue
        lo = np.array(solid.bounds[0::2]) - voxel
        hi = np.array(solid.bounds[1::2]) + voxel
        inside = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
        if inside.size:
            cloud = pv.PolyData(points[inside])
            d = cloud.compute_implicit_distance(solid).point_data["implicit_distance"]
            distance[inside, k] = np.abs(d)
    if model.ground is not None and len(model.names) > 1:
        g = model.index(model.ground)
        near = np.flatnonzero(distance.min(axis=1) <= voxel)  # only these need the ground's
        distance[:, g] = 0.0
        if near.size:
            cloud = pv.PolyData(points[near])
            d = cloud.compute_implicit_distance(model.solids[g]).point_data["implicit_distance"]
            distance[near, g] = np.abs(d)
    return np.argmin(distance, axis=1).astype(np.int32)


def point_areas(surface: pv.PolyData) -> np.ndarray:
    """Horizontal projected area per point [m²]: a third of each adjacent triangle's."""
    area = np.zeros(surface.n_points)
    if surface.n_cells == 0:
        return area
    tri = surface.faces.reshape(-1, 4)[:, 1:]
    p = np.asarray(surface.points, dtype=np.float64)
    a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    projected = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    for k in range(3):
        np.add.at(area, tri[:, k], projected / 3.0)
    return area
