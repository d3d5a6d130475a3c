"""Combine a study's members on one depth raster: ``STUDY/results/``.

Per variant, from the members' final ``depth.vti`` (resampled onto one shared raster when
their rasters differ):

- ``weighted``: the frequency-weighted depth, Σ_direction share × depth, averaged over the
  seeds (each member carries the whole snowfall, so the map holds the base snowfall once);
- ``std``: the standard deviation over the seeds of that frequency-weighted depth;
- ``mean_<dir>``, ``std_<dir>``: mean and standard deviation over the seeds per direction;
- ``envelope``: the maximum over every member (directions and seeds), what design uses.

Written: ``VARIANT.vti`` (every map as a point array), a PNG of each map, ``windrose.png``,
``roofs.csv`` (one row per roof and variant) and ``summary.json``.

Usage::

    from coupler.study.combine import write_results
    write_results(Path("mystudy"))
"""

from __future__ import annotations

import csv
import io
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv

from coupler.study.dictionary import StudyError, load_study
from coupler.study.members import (
    RESULTS_DIR,
    Member,
    bearing_label,
    is_complete,
    plan_members,
    stages_total,
)
from coupler.study.project import (
    TRI_SURFACE_DIR,
    atomic_path,
    load_properties,
    stage_dir,
    write_json,
    write_mesh,
)

ROOF_NORMAL_Z = 0.7  # faces within ~45° of horizontal, facing up
ROOF_MIN_HEIGHT = 0.05  # [m] above the ground's top (z = 0): not the ground itself


def member_depth(member: Member) -> pv.ImageData:
    """The member's final depth raster (``snow/stage_<last>/depth.vti``)."""
    path = stage_dir(member.path, stages_total(member) - 1) / "depth.vti"
    return pv.read(path)


def _same_grid(a: pv.ImageData, b: pv.ImageData) -> bool:
    return (
        tuple(a.dimensions) == tuple(b.dimensions)
        and np.allclose(a.origin[:2], b.origin[:2])
        and np.allclose(a.spacing[:2], b.spacing[:2])
    )


def shared_raster(images: list[pv.ImageData]) -> pv.ImageData:
    """One raster for all: the first one when all agree, else their union at the finest
    spacing."""
    first = images[0]
    if all(_same_grid(first, image) for image in images[1:]):
        return first.copy()
    lo = np.min([image.bounds[0::2] for image in images], axis=0)
    hi = np.max([image.bounds[1::2] for image in images], axis=0)
    spacing = min(float(image.spacing[0]) for image in images)
    nx, ny = (int(n) for n in np.floor((hi[:2] - lo[:2]) / spacing) + 1)
    grid = pv.ImageData(dimensions=(nx, ny, 1), spacing=(spacing, spacing, 1.0))
    grid.origin = (float(lo[0]), float(lo[1]), float(hi[2]))
    return grid


def on_raster(image: pv.ImageData, grid: pv.ImageData) -> np.ndarray:
    """``image``'s depth at ``grid``'s points (VTK's probe; 0 outside ``image``)."""
    if _same_grid(image, grid):
        return np.asarray(image.point_data["depth"], dtype=float)
    flat = image.copy()
    flat.origin = (image.origin[0], image.origin[1], grid.origin[2])
    sampled = grid.sample(flat)
    depth = np.asarray(sampled.point_data["depth"], dtype=float)
    return np.where(np.asarray(sampled.point_data["vtkValidPointMask"]) > 0, depth, 0.0)


def combine(members: list[Member], rasters: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The maps of one variant from its members' depth rasters (same raster for all)."""
    by_seed: dict[int, np.ndarray] = {}
    by_direction: dict[str, list[np.ndarray]] = defaultdict(list)
    for member in members:
        depth = rasters[member.name]
        by_seed[member.seed] = by_seed.get(member.seed, 0.0) + member.share * depth
        label = "base" if member.bearing is None else bearing_label(member.bearing)
        by_direction[label].append(depth)
    seeds = np.stack(list(by_seed.values()))
    maps = {
        "weighted": seeds.mean(axis=0),
        # Sample standard deviation over the seeds (0 with a single seed).
        "std": seeds.std(axis=0, ddof=1) if len(seeds) > 1 else np.zeros_like(seeds[0]),
        "envelope": np.max(np.stack([rasters[m.name] for m in members]), axis=0),
    }
    for label, depths in by_direction.items():
        stack = np.stack(depths)
        maps[f"mean_{label}"] = stack.mean(axis=0)
        maps[f"std_{label}"] = stack.std(axis=0, ddof=1) if len(stack) > 1 else 0.0 * stack[0]
    return maps


def roof_masks(case_dir: Path, grid: pv.ImageData) -> dict[str, np.ndarray]:
    """Raster points under each roof: the connected upward faces of each object above the
    ground, named ``OBJECT`` or ``OBJECT-1``, ``OBJECT-2`` … (west to east, then south to
    north)."""
    props = load_properties(case_dir)
    points = np.asarray(grid.points, dtype=float).copy()
    points[:, 2] = 0.0
    masks: dict[str, np.ndarray] = {}
    for name, obj in props.objects.items():
        solid = pv.PolyData(pv.read(Path(case_dir) / TRI_SURFACE_DIR / obj.surface))
        solid = solid.compute_normals(
            cell_normals=True, point_normals=False, auto_orient_normals=True
        )
        up = (solid.cell_data["Normals"][:, 2] > ROOF_NORMAL_Z) & (
            solid.cell_centers().points[:, 2] > ROOF_MIN_HEIGHT
        )
        if not up.any():
            continue
        regions = solid.extract_cells(np.flatnonzero(up)).connectivity()
        ids = np.asarray(regions.cell_data["RegionId"])
        found = []
        for region in np.unique(ids):
            roof = regions.extract_cells(np.flatnonzero(ids == region))
            roof.points[:, 2] = 0.0
            x0, x1, y0, y1 = roof.bounds[:4]
            near = np.flatnonzero(
                (points[:, 0] >= x0)
                & (points[:, 0] <= x1)
                & (points[:, 1] >= y0)
                & (points[:, 1] <= y1)
            )
            mask = np.zeros(len(points), dtype=bool)
            if near.size:
                mask[near[roof.find_containing_cell(points[near]) >= 0]] = True
            if mask.any():
                found.append((roof.center[0], roof.center[1], mask))
        found.sort(key=lambda f: (round(f[0], 3), round(f[1], 3)))
        for k, (_, _, mask) in enumerate(found, start=1):
            masks[name if len(found) == 1 else f"{name}-{k}"] = mask
    return masks


ROOF_COLUMNS = (
    "variant",
    "roof",
    "area_m2",
    "weighted_mean_m",
    "weighted_max_m",
    "std_mean_m",
    "envelope_mean_m",
    "envelope_max_m",
    "weighted_mean_kPa",
    "envelope_max_kPa",
    "envelope_max_mu",
)


def load_factors(case_dir: Path) -> tuple[float, float]:
    """(kPa per metre of snow, the code's reference roof load [kPa]) of a member's ``loads``."""
    props = load_properties(case_dir)
    loads = props.loads
    kpa_per_m = loads.snow_density * float(np.linalg.norm(props.gravity)) / 1000.0
    ground = loads.ground_snow_load or kpa_per_m * props.snowfall.depth
    factors = loads.exposure_factor * loads.thermal_factor * loads.importance_factor
    return kpa_per_m, ground * factors


def roof_rows(
    variant: str,
    maps: dict[str, np.ndarray],
    masks: dict[str, np.ndarray],
    cell_area: float,
    factors: tuple[float, float],
) -> list[dict[str, Any]]:
    """One row per roof: depths, and loads as the roof-load table (loads.csv) defines them."""
    kpa_per_m, reference = factors
    rows = []
    for roof, mask in masks.items():
        rows.append(
            {
                "variant": variant,
                "roof": roof,
                "area_m2": round(float(mask.sum()) * cell_area, 3),
                "weighted_mean_m": float(maps["weighted"][mask].mean()),
                "weighted_max_m": float(maps["weighted"][mask].max()),
                "std_mean_m": float(maps["std"][mask].mean()),
                "envelope_mean_m": float(maps["envelope"][mask].mean()),
                "envelope_max_m": float(maps["envelope"][mask].max()),
                "weighted_mean_kPa": kpa_per_m * float(maps["weighted"][mask].mean()),
                "envelope_max_kPa": kpa_per_m * float(maps["envelope"][mask].max()),
                "envelope_max_mu": kpa_per_m * float(maps["envelope"][mask].max()) / reference,
            }
        )
    return rows


def write_results(study_dir: Path, pictures: bool = True) -> dict[str, Any]:
    """Combine every variant into ``STUDY/results/``; returns the summary written there.

    Every member must be complete: a map over part of the wind rose would not hold the
    snowfall it claims to.
    """
    from coupler.study import plots

    study_dir = Path(study_dir)
    spec = load_study(study_dir)
    members = plan_members(study_dir, spec, load_properties(study_dir))
    missing = [m.name for m in members if not m.path.is_dir() or not is_complete(m)]
    if missing:
        raise StudyError(
            f"{study_dir}: member(s) {', '.join(missing)} not complete, so the maps cannot be "
            f"combined. Run `snowdrift study run {study_dir}` first (it runs only those)"
        )
    out = study_dir / RESULTS_DIR
    out.mkdir(exist_ok=True)
    images = {m.name: member_depth(m) for m in members}
    grid = shared_raster(list(images.values()))
    rasters = {name: on_raster(image, grid) for name, image in images.items()}
    cell_area = float(grid.spacing[0] * grid.spacing[1])
    summary: dict[str, Any] = {
        "raster": {
            "origin": list(grid.origin[:2]),
            "spacing": float(grid.spacing[0]),
            "dimensions": list(grid.dimensions[:2]),
        },
        "members": {
            m.name: {
                "variant": m.variant,
                "direction": m.bearing,
                "seed": m.seed,
                "share": m.share,
                "volume_m3": float(rasters[m.name].sum() * cell_area),
            }
            for m in members
        },
        "variants": {},
    }
    rows: list[dict[str, Any]] = []
    for variant in spec.variants:
        group = [m for m in members if m.variant == variant]
        maps = combine(group, rasters)
        image = grid.copy()
        image.clear_data()
        for key, values in maps.items():
            image.point_data[key] = np.asarray(values, dtype=np.float32)
        write_mesh(image, out / f"{variant}.vti")
        summary["variants"][variant] = {
            "members": [m.name for m in group],
            "weighted_volume_m3": float(maps["weighted"].sum() * cell_area),
            "weighted_max_m": float(maps["weighted"].max()),
            "envelope_max_m": float(maps["envelope"].max()),
        }
        masks = roof_masks(group[0].path, grid)
        rows += roof_rows(variant, maps, masks, cell_area, load_factors(group[0].path))
        if pictures:
            for key in ("weighted", "std", "envelope"):
                plots.depth_map(grid, maps[key], out / f"{variant}_{key}.png", variant, key)
    if pictures and spec.sectors:
        plots.wind_rose(spec, out / "windrose.png")
    write_table(out / "roofs.csv", rows)
    summary["roofs"] = rows
    write_json(out / "summary.json", summary)
    return summary


def write_table(path: Path, rows: list[dict[str, Any]]) -> None:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=ROOF_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
    with atomic_path(path) as tmp:
        tmp.write_text(text.getvalue())


def format_table(rows: list[dict[str, Any]]) -> str:
    """The roofs table as aligned text for the terminal."""
    header = ("variant", "roof", "area m²", "weighted mean", "max", "std", "envelope max")
    keys = ("variant", "roof", "area_m2", "weighted_mean_m", "weighted_max_m", "std_mean_m")
    lines = [header]
    for row in rows:
        cells = [row[k] if isinstance(row[k], str) else f"{row[k]:.3g}" for k in keys]
        lines.append((*cells, f"{row['envelope_max_m']:.3g}"))
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(str(c).ljust(w) for c, w in zip(line, widths, strict=True)) for line in lines
    )
