"""Pictures of a case with pyvista off screen: the snowy scene, a depth map, wind streamlines.

Usage::

    from coupler.output.render import render_case
    pngs = render_case(Path("mycase"))   # CASE/render/*.png
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pyvista as pv

from coupler.case.layout import RENDER_DIR, SNOW_DIR, TRI_SURFACE_DIR, stage_dir
from coupler.config import load_properties
from coupler.output.files import read_stats

log = logging.getLogger("snowdrift")

SOLID_GREY = "#8c8c8c"
SNOW_WHITE = "#f4f7fb"


def _plotter(size: tuple[int, int] = (1400, 900)) -> pv.Plotter:
    plotter = pv.Plotter(off_screen=True, window_size=size)
    plotter.set_background("#cfd8e3", top="#6f8fb3")
    return plotter


def _solids(case_dir: Path) -> list[pv.PolyData]:
    props = load_properties(case_dir)
    return [pv.read(case_dir / TRI_SURFACE_DIR / obj.surface) for obj in props.objects.values()]


def render_scene(case_dir: Path, stage: int, out: Path) -> Path:
    """Snow in white over the solids in grey, from a default three-quarter view."""
    plotter = _plotter()
    for solid in _solids(case_dir):
        plotter.add_mesh(solid, color=SOLID_GREY, smooth_shading=False)
    surface = pv.read(stage_dir(case_dir, stage) / "surface.vtp")
    if surface.n_points:
        plotter.add_mesh(surface, color=SNOW_WHITE, smooth_shading=True, specular=0.2)
    plotter.camera_position = "iso"
    plotter.camera.zoom(1.3)
    plotter.add_text(f"stage {stage}: snow (white) on solids (grey)", font_size=10)
    plotter.screenshot(out)
    plotter.close()
    return out


def render_depth(
    case_dir: Path,
    stage: int,
    out: Path,
    clim: tuple[float, float] | None = None,
    region: tuple[float, float, float, float] | None = None,
    title: str | None = None,
) -> Path:
    """Snow depth seen from above with a colour map, solids in grey.

    ``clim`` fixes the colour range [m] (default: 0 to the 99th percentile of the depth),
    so that pictures of two runs compare; ``region`` = (x0, x1, y0, y1) crops the view.
    """
    plotter = _plotter((1400, 1000))
    depth = pv.read(stage_dir(case_dir, stage) / "depth.vti")
    top = float(depth.origin[2]) + 0.01
    for solid in _solids(case_dir):
        plotter.add_mesh(solid, color=SOLID_GREY)
    raster = depth.copy()
    raster.origin = (depth.origin[0], depth.origin[1], top)
    if region is not None:
        x0, x1, y0, y1 = region
        raster = raster.clip_box((x0, x1, y0, y1, top - 1.0, top + 1.0), invert=False)
    values = raster.point_data["depth"]
    raster.point_data["depth [m]"] = values
    positive = values[values > 0]
    if clim is None:
        clim = (0.0, float(np.percentile(positive, 99)) if positive.size else 1.0)
    plotter.add_mesh(
        raster.threshold(1e-4, scalars="depth [m]") if positive.size else raster,
        scalars="depth [m]",
        cmap="viridis",
        clim=clim,
        scalar_bar_args={"title": "snow depth [m]", "vertical": True},
    )
    plotter.view_xy()
    if region is not None:
        x0, x1, y0, y1 = region
        plotter.reset_camera(bounds=(x0, x1, y0, y1, top - 0.01, top + 0.01))
    plotter.add_text(title or f"stage {stage}: snow depth from above", font_size=10)
    plotter.screenshot(out)
    plotter.close()
    return out


def render_loads(case_dir: Path, stage: int, out: Path) -> Path | None:
    """Snow load [kPa] on the upward-facing snow, from a three-quarter view (None without
    load point data: a stage written before loads were)."""
    surface = pv.read(stage_dir(case_dir, stage) / "surface.vtp")
    if not surface.n_points or "load" not in surface.point_data:
        return None
    plotter = _plotter()
    for solid in _solids(case_dir):
        plotter.add_mesh(solid, color=SOLID_GREY)
    surface.point_data["load [kPa]"] = surface.point_data["load"]
    loaded = surface.point_data["object"] >= 0
    clim = (
        0.0,
        float(np.percentile(surface.point_data["load"][loaded], 99)) if loaded.any() else 1.0,
    )
    plotter.add_mesh(
        surface,
        scalars="load [kPa]",
        cmap="plasma",
        clim=clim,
        scalar_bar_args={"title": "snow load [kPa]", "vertical": True},
    )
    plotter.camera_position = "iso"
    plotter.camera.zoom(1.3)
    plotter.add_text(f"stage {stage}: snow load (rho g depth)", font_size=10)
    plotter.screenshot(out)
    plotter.close()
    return out


def render_streamlines(case_dir: Path, stage: int, out: Path) -> Path | None:
    """Wind streamlines through the sampled field of one stage (thesis figs. 4.8–4.9)."""
    wind_file = stage_dir(case_dir, stage) / "wind.vti"
    if not wind_file.is_file():
        return None
    wind = pv.read(wind_file)
    props = load_properties(case_dir)
    direction = np.asarray(props.wind_for_stage(stage).direction, dtype=float)
    direction /= np.linalg.norm(direction)
    lo = np.array(wind.bounds[0::2])
    hi = np.array(wind.bounds[1::2])
    centre = (lo + hi) / 2
    # Seed on a vertical rake across the upstream side of the sampled box.
    across = np.cross([0.0, 0.0, 1.0], direction)
    start = centre - direction * 0.45 * float(np.dot(hi - lo, np.abs(direction)))
    half_width = 0.45 * float(np.dot(hi - lo, np.abs(across)))
    height = float(hi[2] - max(lo[2], 0.0))
    seeds = pv.Plane(
        center=(start[0], start[1], max(lo[2], 0.0) + 0.3 * height),
        direction=direction,
        i_size=2 * half_width,
        j_size=0.5 * height,
        i_resolution=14,
        j_resolution=4,
    )
    lines = wind.streamlines_from_source(seeds, vectors="U", max_length=4 * float(np.max(hi - lo)))
    plotter = _plotter()
    for solid in _solids(case_dir):
        plotter.add_mesh(solid, color=SOLID_GREY)
    surface = pv.read(stage_dir(case_dir, stage) / "surface.vtp")
    if surface.n_points:
        plotter.add_mesh(surface, color=SNOW_WHITE)
    if lines.n_points:
        lines.point_data["|U| [m/s]"] = np.linalg.norm(lines.point_data["U"], axis=1)
        plotter.add_mesh(
            lines.tube(radius=0.004 * float(np.max(hi - lo))), scalars="|U| [m/s]", cmap="coolwarm"
        )
    plotter.camera_position = "iso"
    plotter.add_text(f"stage {stage}: wind streamlines", font_size=10)
    plotter.screenshot(out)
    plotter.close()
    return out


def render_case(case_dir: Path) -> list[Path]:
    """Write CASE/render/{scene,depth,loads}.png for the last stage and wind_first/last.png."""
    case_dir = Path(case_dir)
    stats = read_stats(case_dir / SNOW_DIR)
    if not stats or not stats["stages"]:
        raise FileNotFoundError(
            f"{case_dir / SNOW_DIR}: no complete stage to render; run the case first"
        )
    out_dir = case_dir / RENDER_DIR
    out_dir.mkdir(exist_ok=True)
    first, last = stats["stages"][0]["stage"], stats["stages"][-1]["stage"]
    written = [
        render_scene(case_dir, last, out_dir / "scene.png"),
        render_depth(case_dir, last, out_dir / "depth.png"),
    ]
    loads = render_loads(case_dir, last, out_dir / "loads.png")
    if loads is not None:
        written.append(loads)
    for name, stage in (("wind_first.png", first), ("wind_last.png", last)):
        path = render_streamlines(case_dir, stage, out_dir / name)
        if path is not None:
            written.append(path)
    for path in written:
        log.info("wrote %s", path)
    return written
