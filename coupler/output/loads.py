"""Snow loads on the objects: point data ``load``/``mu`` on ``surface.vtp`` and ``loads.csv``.

load [kPa] = ρ_snow g d / 1000, where d is the vertical snow thickness under a point of the
snow's upward-facing top surface down to the first solid below it; μ = load / s_ref with
s_ref = C_e C_t I_s p_g (``loads`` section; p_g 0 means the snowfall's own ρ_snow g depth).
Each point belongs to the object whose surface that first solid is on.

Roofs are the connected upward-facing faces (normal within 60° of vertical) of every object
but the ground (the object with the lowest top); two roofs form a step where their edges are
closer than ``STEP_GAP`` horizontally and their heights differ by more than ``STEP_HEIGHT``.

Usage::

    model = load_model(case_dir, props)
    add_loads(surface, scene, model)              # point data load, mu, object, loadDepth
    write_loads_csv(folder / "loads.csv", loads_table(surface, model, raster))
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyvista as pv

import snow_core
from coupler.case.layout import TRI_SURFACE_DIR, atomic_path
from coupler.config import SnowProperties

STEP_GAP = 1.0  # m: roofs whose edges are closer than this horizontally are neighbours
STEP_HEIGHT = 0.5  # m: a height difference above this makes a step
ROOF_COS = 0.5  # roof faces: normal within 60° of vertical
UPWARD_COS = 0.05  # snow faces counted for loads: any upward normal (weighted by projection)
LOADS_FILE = "loads.csv"
NO_OBJECT = -1
CSV_COLUMNS = (
    "object",
    "area_m2",
    "mean_load_kPa",
    "max_load_kPa",
    "mean_mu",
    "max_mu",
    "drift_height_m",
    "drift_length_m",
)


@dataclass(frozen=True)
class Roof:
    """Connected upward-facing faces of one object (its xy points and mean height)."""

    object: str
    height: float  # area-weighted mean z [m]
    area: float  # horizontal projection [m²]
    xy: np.ndarray  # (N, 2) vertices


@dataclass(frozen=True)
class Step:
    """Two neighbouring roofs of different height; s runs from the step into the lower roof."""

    upper: Roof
    lower: Roof
    origin: np.ndarray  # xy on the step's edge (s = 0, t = 0)
    normal: np.ndarray  # horizontal unit vector from the upper roof to the lower one
    along: np.ndarray  # horizontal unit vector along the edge
    edge: tuple[float, float]  # t range of the shared edge [m]
    upper_length: float  # l_u (b1) [m], perpendicular to the edge
    lower_length: float  # l_l (b2) [m]

    @property
    def height(self) -> float:
        return self.upper.height - self.lower.height

    def coordinates(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, t) of horizontal points: s along ``normal`` from the edge, t along it."""
        d = np.asarray(xy, dtype=float)[:, :2] - self.origin
        return d @ self.normal, d @ self.along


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

    def index(self, name: str) -> int:
        return self.names.index(name)


def _roofs(name: str, solid: pv.PolyData) -> list[Roof]:
    mesh = solid.compute_normals(
        cell_normals=True, point_normals=False, auto_orient_normals=True, consistent_normals=True
    ).compute_cell_sizes(length=False, volume=False)
    nz = np.asarray(mesh.cell_data["Normals"])[:, 2]
    mesh.cell_data["projected"] = np.asarray(mesh.cell_data["Area"]) * np.abs(nz)
    mesh.cell_data["z"] = np.asarray(mesh.cell_centers().points)[:, 2]
    up = np.flatnonzero(nz > ROOF_COS)
    if up.size == 0:
        return []
    faces = mesh.extract_cells(up).connectivity()
    roofs = []
    for region in np.unique(faces.cell_data["RegionId"]):
        part = faces.extract_cells(np.flatnonzero(faces.cell_data["RegionId"] == region))
        area, z = np.asarray(part.cell_data["projected"]), np.asarray(part.cell_data["z"])
        height = float(np.sum(area * z) / np.sum(area))
        roofs.append(Roof(name, height, float(area.sum()), np.asarray(part.points)[:, :2]))
    return roofs


def ground_of(names: list[str], solids: list[pv.PolyData]) -> str | None:
    """The ground: the object whose top is lowest (None for a single object)."""
    if len(names) < 2:
        return names[0] if names else None
    tops = [solid.bounds[5] for solid in solids]
    return names[int(np.argmin(tops))]


def _gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each point of ``b``, the horizontal distance to the nearest point of ``a``."""
    return np.min(np.linalg.norm(b[:, None, :] - a[None, :, :], axis=2), axis=1)


def find_steps(
    roofs: list[Roof], gap: float = STEP_GAP, min_height: float = STEP_HEIGHT
) -> list[Step]:
    """Every pair of roofs closer than ``gap`` [m] whose heights differ by > ``min_height``."""
    steps = []
    for i, a in enumerate(roofs):
        for b in roofs[i + 1 :]:
            upper, lower = (a, b) if a.height >= b.height else (b, a)
            if upper.height - lower.height <= min_height:
                continue
            near = lower.xy[_gap(upper.xy, lower.xy) <= gap + 1e-6]
            if len(near) < 2:
                continue
            centre = near.mean(axis=0)
            _, _, axes = np.linalg.svd(near - centre)
            along = axes[0] / np.linalg.norm(axes[0])
            normal = np.array([-along[1], along[0]])
            if (lower.xy.mean(axis=0) - upper.xy.mean(axis=0)) @ normal < 0:
                normal = -normal
            t = (near - centre) @ along
            if t.max() - t.min() <= gap:  # the roofs touch at a corner only
                continue
            su, sl = (upper.xy - centre) @ normal, (lower.xy - centre) @ normal
            origin = centre + normal * float(su.max())
            steps.append(
                Step(
                    upper=upper,
                    lower=lower,
                    origin=origin,
                    normal=normal,
                    along=along,
                    edge=(float(t.min()), float(t.max())),
                    upper_length=float(su.max() - su.min()),
                    lower_length=float(sl.max() - su.max()),
                )
            )
    return steps


def load_model(case_dir: Path, props: SnowProperties, gap: float = STEP_GAP) -> LoadModel:
    """Objects, roofs, steps and load factors of a case (its surfaces and ``loads``)."""
    names = list(props.objects)
    solids = [pv.read(Path(case_dir) / TRI_SURFACE_DIR / o.surface) for o in props.objects.values()]
    ground = ground_of(names, solids)
    roofs = [r for n, s in zip(names, solids, strict=True) if n != ground for r in _roofs(n, s)]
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


@dataclass(frozen=True)
class Profile:
    """Snow across a step: strips at s [m] with their mean depth [m] and load [kPa]."""

    s: np.ndarray
    depth: np.ndarray
    load: np.ndarray
    drift_height: float  # above the lower roof's undrifted depth [m]
    drift_length: float  # from the step to where the drift meets that depth [m]
    base_depth: float  # the undrifted depth of the lower roof [m]
    peak_load: float  # [kPa]


def step_profile(surface: pv.PolyData, model: LoadModel, step: Step) -> Profile:
    """Mean snow per strip parallel to the step (its snow volume over its roof area) over the
    middle half of its edge, on the upper roof (s < 0) and the lower one (s > 0); the drift
    is measured on the lower roof against the median of its strips at 0.5–0.9 of its length."""
    points = np.asarray(surface.points, dtype=np.float64)
    depth = np.asarray(surface.point_data["loadDepth"], dtype=float)
    load = np.asarray(surface.point_data["load"], dtype=float)
    owner = np.asarray(surface.point_data["object"])
    s, t = step.coordinates(points[:, :2])
    t0, t1 = step.edge
    base_z = points[:, 2] - depth
    middle = (t > t0 + 0.25 * (t1 - t0)) & (t < t1 - 0.25 * (t1 - t0))
    on_upper = (owner == model.index(step.upper.object)) & (
        np.abs(base_z - step.upper.height) < 0.25
    )
    on_lower = (owner == model.index(step.lower.object)) & (
        np.abs(base_z - step.lower.height) < 0.25
    )
    keep = middle & ((on_upper & (s < 0)) | (on_lower & (s > 0)))
    keep &= (s > -step.upper_length) & (s < step.lower_length)
    # Strips about (l_u + l_l)/60 wide that tile each roof exactly, s = 0 an edge of both.
    target = max((step.upper_length + step.lower_length) / 60.0, 0.1)
    nu = max(round(step.upper_length / target), 1)
    nl = max(round(step.lower_length / target), 1)
    edges = np.concatenate(
        [
            np.linspace(-step.upper_length, 0.0, nu + 1),
            np.linspace(0.0, step.lower_length, nl + 1)[1:],
        ]
    )
    which = np.digitize(s[keep], edges) - 1
    area = point_areas(surface)[keep]
    centres, d_med, l_med = [], [], []
    for k in range(len(edges) - 1):
        inside = which == k
        strip = (edges[k + 1] - edges[k]) * 0.5 * (t1 - t0)  # roof area; bare parts count 0
        centres.append(0.5 * (edges[k] + edges[k + 1]))
        d_med.append(float(np.sum(area[inside] * depth[keep][inside]) / strip))
        l_med.append(float(np.sum(area[inside] * load[keep][inside]) / strip))
    sc, dc, lc = np.array(centres), np.array(d_med), np.array(l_med)
    lower = sc > 0
    far = lower & (sc >= 0.5 * step.lower_length) & (sc <= 0.9 * step.lower_length)
    if not lower.any():
        return Profile(sc, dc, lc, math.nan, math.nan, math.nan, math.nan)
    base = float(np.median(dc[far])) if far.any() else float(dc[lower][-1])
    near = lower & (sc <= 0.5 * step.lower_length)
    pool = near if near.any() else lower
    peak = int(np.flatnonzero(pool)[np.argmax(dc[pool])])
    height = max(float(dc[peak]) - base, 0.0)
    beyond = np.flatnonzero(lower & (sc > sc[peak]) & (dc <= base + 0.1 * height))
    length = float(sc[beyond[0]]) if beyond.size else step.lower_length
    return Profile(sc, dc, lc, height, length, base, float(np.max(lc[lower])))


def undisturbed_ground(raster: pv.ImageData, model: LoadModel) -> tuple[float, float]:
    """Mean load [kPa] and area [m²] of the ground away from the other objects, from the
    stage's depth raster: inside the snowfall's source footprint and the ground's, and at
    least twice the highest roof's height from every other object's footprint (NaN, 0 where
    there is no such ground)."""
    if model.ground is None or not model.roofs:
        return math.nan, 0.0
    nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
    ox, oy, _ = raster.origin
    sx, sy, _ = raster.spacing
    x, y = np.meshgrid(ox + sx * np.arange(nx), oy + sy * np.arange(ny))
    xy = np.column_stack([x.ravel(), y.ravel()])  # VTK order: x fastest
    ground = model.solids[model.index(model.ground)]
    gx0, gx1, gy0, gy1 = ground.bounds[:4]
    keep = (xy[:, 0] >= gx0) & (xy[:, 0] <= gx1) & (xy[:, 1] >= gy0) & (xy[:, 1] <= gy1)
    reach = 2.0 * max(r.height - ground.bounds[5] for r in model.roofs)
    for name, solid in zip(model.names, model.solids, strict=True):
        if name == model.ground:
            continue
        x0, x1, y0, y1 = solid.bounds[:4]
        dx = np.maximum.reduce([x0 - xy[:, 0], xy[:, 0] - x1, np.zeros(len(xy))])
        dy = np.maximum.reduce([y0 - xy[:, 1], xy[:, 1] - y1, np.zeros(len(xy))])
        keep &= np.hypot(dx, dy) >= reach
    origin, u, v = model.source
    st = np.linalg.lstsq(np.column_stack([u, v]), (xy - origin).T, rcond=None)[0]
    keep &= (st >= 0).all(axis=0) & (st <= 1).all(axis=0)
    if not keep.any():
        return math.nan, 0.0
    depth = np.asarray(raster.point_data["depth"], dtype=float)[keep]
    load = model.density * model.gravity * float(depth.mean()) / 1000.0
    return load, float(keep.sum() * sx * sy)


def object_areas(model: LoadModel) -> list[float]:
    """Horizontal area [m²] each object offers snow: its roofs; the ground's top minus the
    roofs standing on it (their walls are vertical)."""
    areas = [sum(r.area for r in model.roofs if r.object == n) for n in model.names]
    if model.ground is not None:
        k = model.index(model.ground)
        areas[k] = sum(r.area for r in _roofs(model.ground, model.solids[k])) - sum(areas)
    return areas


def loads_table(
    surface: pv.PolyData, model: LoadModel, raster: pv.ImageData
) -> list[dict[str, float | str]]:
    """One row per object: its area (:func:`object_areas`), the mean load over it (bare
    parts count as 0) and the peak; the simulated drift on the lower roof of a step; the
    undisturbed ground (from ``raster``, the stage's depth raster) and the code's p_g."""
    area = point_areas(surface)
    owner = np.asarray(surface.point_data["object"]) if surface.n_points else np.zeros(0)
    load = np.asarray(surface.point_data["load"], dtype=float) if surface.n_points else area
    drifts: dict[str, tuple[float, float]] = {}
    for step in model.steps:
        profile = step_profile(surface, model, step) if surface.n_points else None
        old = drifts.get(step.lower.object, (-math.inf, math.nan))
        if profile is not None and profile.drift_height > old[0]:
            drifts[step.lower.object] = (profile.drift_height, profile.drift_length)
    rows: list[dict[str, float | str]] = []
    for k, (name, a) in enumerate(zip(model.names, object_areas(model), strict=True)):
        on = owner == k
        mean = float(np.sum(area[on] * load[on]) / a) if a > 0 else math.nan
        peak = float(load[on].max()) if on.any() else 0.0
        height, length = drifts.get(name, (math.nan, math.nan))
        rows.append(_row(name, a, mean, peak, model.reference_load, height, length))
    mean, a = undisturbed_ground(raster, model)
    rows.append(_row("undisturbed ground", a, mean, math.nan, model.reference_load))
    rows.append(_row("code ground load", math.nan, model.ground_load, math.nan, model.ground_load))
    return rows


def _row(
    name: str,
    area: float,
    mean: float,
    peak: float,
    reference: float,
    height: float = math.nan,
    length: float = math.nan,
) -> dict[str, float | str]:
    values = (area, mean, peak, mean / reference, peak / reference, height, length)
    return {"object": name, **dict(zip(CSV_COLUMNS[1:], values, strict=True))}


def csv_text(rows: list[dict[str, float | str]], columns: tuple[str, ...] = CSV_COLUMNS) -> str:
    """CSV with 4 significant digits; NaN (not applicable) as an empty cell."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c, "")
            if isinstance(value, float):
                value = "" if math.isnan(value) else f"{value:.4g}"
            cells.append(value)
        writer.writerow(cells)
    return out.getvalue()


def write_loads_csv(path: Path, rows: list[dict[str, float | str]]) -> None:
    with atomic_path(Path(path)) as tmp:
        tmp.write_text(csv_text(rows))


def read_loads_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
