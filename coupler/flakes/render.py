"""``snowdrift render CASE --flakes``: PNG frames of the snowy scene with the falling flakes.

Reads ``CASE/flakes/frame_NNNN.vtp`` (written by ``snowdrift flakes``) and the last stage's
snow surface, renders off screen with pyvista into ``CASE/render/flakes/frame_NNNN.png`` and
assembles ``CASE/render/flakes.gif`` (and ``flakes.mp4`` when imageio's ffmpeg plugin is
installed). Flakes are millimetres across and the scene metres, so they are drawn as small
white sprites; the instanced meshes are in the frames for renderers that need them.

Usage::

    from coupler.flakes.render import render_flakes
    written = render_flakes(Path("mycase"))
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pyvista as pv
from tqdm import tqdm

from coupler.case.layout import TRI_SURFACE_DIR, stage_dir
from coupler.config import load_properties
from coupler.flakes.animate import FLAKES_DIR, SUMMARY_FILE, last_stage
from coupler.output.render import RENDER_DIR, SNOW_WHITE, SOLID_GREY, _plotter

log = logging.getLogger("snowdrift")


def render_flakes(
    case_dir: Path, size: tuple[int, int] = (960, 600), point_size: float = 3.0
) -> list[Path]:
    """Render every flake frame; returns the PNGs and the animations written."""
    case_dir = Path(case_dir)
    frames = sorted((case_dir / FLAKES_DIR).glob("frame_*.vtp"))
    if not frames:
        raise FileNotFoundError(
            f"{case_dir / FLAKES_DIR}: no flake frames; run `snowdrift flakes {case_dir}` first"
        )
    fps = 30.0
    summary_file = case_dir / FLAKES_DIR / SUMMARY_FILE
    if summary_file.is_file():
        import json

        fps = float(json.loads(summary_file.read_text()).get("fps", fps))
    out_dir = case_dir / RENDER_DIR / "flakes"
    out_dir.mkdir(parents=True, exist_ok=True)
    props = load_properties(case_dir)
    plotter = _plotter(size)
    for obj in props.objects.values():
        plotter.add_mesh(pv.read(case_dir / TRI_SURFACE_DIR / obj.surface), color=SOLID_GREY)
    surface = pv.read(stage_dir(case_dir, last_stage(case_dir)) / "surface.vtp")
    if surface.n_points:
        plotter.add_mesh(surface, color=SNOW_WHITE, smooth_shading=True, specular=0.2)
    cloud = pv.read(frames[0])
    points = pv.PolyData(np.asarray(cloud.points).copy())
    plotter.add_mesh(points, color="white", point_size=point_size, render_points_as_spheres=True)
    plotter.camera_position = "iso"
    plotter.camera.zoom(1.2)
    pngs: list[Path] = []
    for k, path in enumerate(tqdm(frames, desc="render", unit="frame")):
        cloud = pv.read(path)
        if cloud.n_points == points.n_points:
            points.points = np.asarray(cloud.points)
        else:  # a frame from another run: rebuild the cloud
            points.copy_from(pv.PolyData(np.asarray(cloud.points)))
        text = f"{path.stem}: {cloud.n_points} flakes, t = {(k + 1) / fps:.2f} s"
        plotter.add_text(text, font_size=9, name="label")
        png = out_dir / f"{path.stem}.png"
        plotter.screenshot(png)
        pngs.append(png)
    plotter.close()
    written = pngs + assemble_animation(pngs, case_dir / RENDER_DIR, fps)
    log.info("wrote %d PNG frames to %s", len(pngs), out_dir)
    return written


def assemble_animation(pngs: list[Path], out_dir: Path, fps: float) -> list[Path]:
    """``flakes.gif`` (half size) and, with PyAV, ``flakes.mp4`` from the PNGs, if imageio can.

    The MP4 is streamed frame by frame; the GIF writer holds its (half-size) frames.
    """
    try:
        import imageio.v3 as iio
    except ImportError:
        log.warning("imageio is not installed: PNG frames only, no GIF/MP4")
        return []
    written: list[Path] = []
    gif = out_dir / "flakes.gif"
    iio.imwrite(gif, [iio.imread(p)[::2, ::2, :3] for p in pngs], duration=1000.0 / fps, loop=0)
    written.append(gif)
    try:
        import av  # noqa: F401  (PyAV: imageio's video plugin)
    except ImportError:
        log.info("PyAV is not installed: no MP4, the GIF is %s", gif)
    else:
        mp4 = out_dir / "flakes.mp4"
        with iio.imopen(mp4, "w", plugin="pyav") as video:
            video.init_video_stream("libx264", fps=fps)
            for p in pngs:
                image = iio.imread(p)[..., :3]
                h, w = (image.shape[0] // 2) * 2, (image.shape[1] // 2) * 2
                video.write_frame(np.ascontiguousarray(image[:h, :w]))
        written.append(mp4)
    for path in written:
        log.info("wrote %s", path)
    return written
