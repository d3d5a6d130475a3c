"""The loads table per roof (``snow/stage_NNNN/loads.csv``) and the snow across each step.

One row per object (its area, mean and max load and μ, the drift on the lower roof of a
step), the undisturbed ground and the code's ground load, all from the depth raster's
columns split by object (:mod:`coupler.output.columns`).

Usage::

    raster.point_data[OBJECT_DEPTH] = object_depths(scene, raster, model)
    rows = loads_table(raster, model)
    write_loads_csv(folder / LOADS_FILE, rows)
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv

from coupler.case.layout import atomic_path
from coupler.output.columns import OBJECT_DEPTH
from coupler.output.loads import LoadModel
from coupler.output.roofs import Step, roofs_of

LOADS_FILE = "loads.csv"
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
class Profile:
    """Snow across a step: strips at s [m] with their mean depth [m] and load [kPa]."""

    s: np.ndarray
    depth: np.ndarray
    load: np.ndarray
    drift_height: float  # above the lower roof's undrifted depth [m]
    drift_length: float  # from the step to where the drift meets that depth [m]
    base_depth: float  # the undrifted depth of the lower roof [m]
    peak_load: float  # [kPa]


def step_profile(raster: pv.ImageData, model: LoadModel, step: Step) -> Profile:
    """Mean snow per strip parallel to the step (its snow volume over its roof area) over the
    middle half of its edge, on the upper roof (s < 0) and the lower one (s > 0), from the
    depth raster's columns of each roof's object (``objectDepth``); the drift is measured on
    the lower roof against the median of its strips at 0.5–0.9 of its length."""
    nx, ny = int(raster.dimensions[0]), int(raster.dimensions[1])
    ox, oy, _ = raster.origin
    spacing = float(raster.spacing[0])
    xy = np.column_stack(
        [np.tile(ox + spacing * np.arange(nx), ny), np.repeat(oy + spacing * np.arange(ny), nx)]
    )
    columns = object_columns(raster, model)
    s, t = step.coordinates(xy)
    t0, t1 = step.edge
    middle = (t > t0 + 0.25 * (t1 - t0)) & (t < t1 - 0.25 * (t1 - t0))
    depth = np.where(
        s < 0,
        columns[:, model.index(step.upper.object)],
        columns[:, model.index(step.lower.object)],
    )
    keep = middle & (s > -step.upper_length) & (s < step.lower_length)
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
    volume = np.bincount(which, depth[keep] * spacing**2, minlength=len(edges))[: len(edges) - 1]
    strip = np.diff(edges) * 0.5 * (t1 - t0)  # roof area; bare parts count 0
    sc, dc = 0.5 * (edges[:-1] + edges[1:]), volume / strip
    lc = model.density * model.gravity * dc / 1000.0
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


def object_columns(raster: pv.ImageData, model: LoadModel) -> np.ndarray:
    """The raster's snow per object, (n_points, n_objects) [m] (:mod:`coupler.output.columns`)."""
    if OBJECT_DEPTH not in raster.point_data:
        raise KeyError(
            f"the depth raster has no point data {OBJECT_DEPTH!r} (written by an older version)"
        )
    columns = np.asarray(raster.point_data[OBJECT_DEPTH], dtype=float).reshape(raster.n_points, -1)
    if columns.shape[1] != len(model.names):
        raise ValueError(
            f"{OBJECT_DEPTH} has {columns.shape[1]} objects, the case {len(model.names)}"
        )
    return columns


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
        areas[k] = sum(r.area for r in roofs_of(model.ground, model.solids[k])) - sum(areas)
    return areas


def loads_table(raster: pv.ImageData, model: LoadModel) -> list[dict[str, float | str]]:
    """One row per object: its area (:func:`object_areas`), the mean load over it (its snow's
    weight on the raster's columns over that area, bare parts counting as 0) and the largest
    column load; the simulated drift on the lower roof of a step; the undisturbed ground and
    the code's p_g. ``raster`` is the stage's depth raster with ``objectDepth``."""
    columns = object_columns(raster, model)
    cell = float(raster.spacing[0] * raster.spacing[1])
    to_load = model.density * model.gravity / 1000.0
    drifts: dict[str, tuple[float, float]] = {}
    for step in model.steps:
        profile = step_profile(raster, model, step)
        old = drifts.get(step.lower.object, (-math.inf, math.nan))
        if profile.drift_height > old[0]:
            drifts[step.lower.object] = (profile.drift_height, profile.drift_length)
    rows: list[dict[str, float | str]] = []
    for k, (name, a) in enumerate(zip(model.names, object_areas(model), strict=True)):
        weight = to_load * float(columns[:, k].sum()) * cell  # [kN]
        mean = weight / a if a > 0 else math.nan
        peak = to_load * float(columns[:, k].max(initial=0.0))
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
