"""Falling-snowflake animation over a case's final snow (thesis §3.3.3, §3.4.1, §4.4).

``snowdrift flakes CASE --frames N --fps F --count M`` loads the last complete stage's snow
(``snow/stage_NNNN/snow.vdb``), moves M flakes with snow_core's FlakeSystem (the same movement
model as the snow packages) frame by frame through the wind, and streams the frames to
``CASE/flakes/``:

=====================  =================================================================
``templates.vtp``      the 256 template meshes (§3.3.3), cell arrays ``template``, ``part``
``frame_NNNN.vtp``     one point per flake, point data ``orientation`` (quaternion w,x,y,z),
                       ``rotation`` (degrees, VTK's Z-X-Y order), ``scale``, ``template``,
                       ``radius``, ``velocity``: ready for ParaView's Glyph / 3D Glyphs
``flakes.pvd``         the frames as a time series (time = frame / fps)
``merged_NNNN.vtp``    with ``--merged``: the flakes' triangles in world space, cell arrays
                       ``part`` (0 opaque, 1 translucent) and ``flake``
``flakes.json``        what ran: the wind used (``still``, ``frozen`` or ``transient``), counts
=====================  =================================================================

The wind: ``wind.solver none`` (or speed 0) is still air. Otherwise pisoFoam runs on the final
snow surface and writes one field per frame (:mod:`coupler.wind.transient`); ``--frozen``
uses the last stage's steady ``wind.vti`` for every frame instead.

Usage::

    from coupler.flakes.animate import run_flakes
    summary = run_flakes(Path("mycase"), frames=300, fps=30.0, count=10000, seed=1)
"""

from __future__ import annotations

import logging
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyvista as pv
from tqdm import tqdm

import snow_core
from coupler.case.layout import FLAKES_DIR, SNOW_DIR, SNOW_SURFACE, atomic_path, stage_dir
from coupler.config import SnowProperties, load_properties
from coupler.flakes.meshes import FlakeTemplate, build_templates, write_templates
from coupler.output.files import read_stats, surface_mesh, write_json, write_mesh

log = logging.getLogger("snowdrift")

SERIES_FILE = "flakes.pvd"
SUMMARY_FILE = "flakes.json"
TEMPLATES_FILE = "templates.vtp"
TEMPLATE_COUNT = 256


# --- orientation -------------------------------------------------------------------------


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) given as (w, x, y, z)."""
    w, x, y, z = (q[:, i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def vtk_rotation_degrees(q: np.ndarray) -> np.ndarray:
    """Angles (N, 3) [deg] about x, y, z in VTK's order (RotateZ, RotateX, RotateY), as
    vtkGlyph3DMapper's ROTATION orientation mode and vtkProp3D's Orientation expect."""
    m = quaternion_matrices(q)
    # M = Rz(c) Rx(a) Ry(b): M[2,1] = sin a, M[2,0] = -cos a sin b, M[2,2] = cos a cos b,
    # M[0,1] = -sin c cos a, M[1,1] = cos c cos a.
    a = np.arcsin(np.clip(m[:, 2, 1], -1.0, 1.0))
    b = np.arctan2(-m[:, 2, 0], m[:, 2, 2])
    c = np.arctan2(-m[:, 0, 1], m[:, 1, 1])
    return np.degrees(np.column_stack([a, b, c]))


# --- frames ------------------------------------------------------------------------------


def frame_points(flakes: snow_core.FlakeSystem) -> pv.PolyData:
    """One vertex per flake with its orientation, scale, template id, radius and velocity."""
    cloud = pv.PolyData(np.asarray(flakes.positions, dtype=np.float32))
    q = np.asarray(flakes.orientations)
    cloud.point_data["orientation"] = q.astype(np.float32)
    cloud.point_data["rotation"] = vtk_rotation_degrees(q).astype(np.float32)
    cloud.point_data["scale"] = np.asarray(flakes.scales, dtype=np.float32)
    cloud.point_data["template"] = np.asarray(flakes.template_ids, dtype=np.int32)
    cloud.point_data["radius"] = np.asarray(flakes.radii, dtype=np.float32)
    cloud.point_data["velocity"] = np.asarray(flakes.velocities, dtype=np.float32)
    return cloud


def merged_mesh(flakes: snow_core.FlakeSystem, templates: list[FlakeTemplate]) -> pv.PolyData:
    """Every flake's two template meshes scaled, rotated and moved into world space."""
    positions = np.asarray(flakes.positions)
    rot = quaternion_matrices(np.asarray(flakes.orientations))
    scale = np.asarray(flakes.scales)
    ids = np.asarray(flakes.template_ids)
    points, faces, part, flake_id = [], [], [], []
    offset = 0
    for t in np.unique(ids):
        members = np.flatnonzero(ids == t)
        for kind, mesh in enumerate((templates[t].opaque, templates[t].translucent)):
            local = np.asarray(mesh.points, dtype=np.float64)
            world = np.einsum("nij,pj->npi", rot[members], local) * scale[members, None, None]
            world += positions[members, None, :]
            n_pts, n_tri = len(local), len(mesh.triangles)
            tri = (
                mesh.triangles[None, :, :]
                + (offset + n_pts * np.arange(len(members)))[:, None, None]
            )
            points.append(world.reshape(-1, 3))
            faces.append(np.concatenate([np.full((*tri.shape[:2], 1), 3), tri], axis=2).ravel())
            part.append(np.full(len(members) * n_tri, kind, dtype=np.uint8))
            flake_id.append(np.repeat(members.astype(np.int32), n_tri))
            offset += len(members) * n_pts
    mesh = pv.PolyData(np.concatenate(points).astype(np.float32), np.concatenate(faces))
    mesh.cell_data["part"] = np.concatenate(part)
    mesh.cell_data["flake"] = np.concatenate(flake_id)
    return mesh


def write_frame_series(out_dir: Path, frames: int, fps: float) -> None:
    """``flakes.pvd``: frames 0 .. frames-1 at time (k + 1) / fps."""
    root = ET.Element("VTKFile", type="Collection", version="0.1")
    collection = ET.SubElement(root, "Collection")
    for k in range(frames):
        ET.SubElement(
            collection, "DataSet", timestep=f"{(k + 1) / fps:.6g}", part="0", file=frame_name(k)
        )
    ET.indent(root)
    with atomic_path(out_dir / SERIES_FILE) as tmp:
        ET.ElementTree(root).write(tmp, xml_declaration=True, encoding="utf-8")


def frame_name(k: int) -> str:
    return f"frame_{k:04d}.vtp"


# --- case --------------------------------------------------------------------------------


def last_stage(case_dir: Path) -> int:
    """The last complete stage listed in ``snow/stats.json``."""
    stats = read_stats(Path(case_dir) / SNOW_DIR)
    if not stats or not stats["stages"]:
        raise FileNotFoundError(
            f"{Path(case_dir) / SNOW_DIR}: no complete stage; run `snowdrift run` first"
        )
    return int(stats["stages"][-1]["stage"])


def flake_params(props: SnowProperties, threads: int = 0) -> snow_core.FlakeParams:
    params = snow_core.FlakeParams()
    params.temperature = props.temperature
    params.gravity = props.gravity
    params.air_density = props.air_density
    source = props.snowfall.source
    params.source_origin, params.source_u, params.source_v = source.origin, source.u, source.v
    params.turbulent_dispersion = props.wind.turbulent_dispersion
    params.templates = TEMPLATE_COUNT
    params.threads = threads
    return params


def _sample_grid(
    flakes: snow_core.FlakeSystem, spacing: float, cfd_lo: Any, cfd_hi: Any
) -> tuple[tuple[float, float, float], float, tuple[int, int, int]]:
    lo = np.maximum(np.asarray(flakes.domain_min), np.asarray(cfd_lo))
    hi = np.minimum(np.asarray(flakes.domain_max), np.asarray(cfd_hi))
    shape = tuple(int(n) for n in np.ceil((hi - lo) / spacing).astype(int) + 1)
    return (float(lo[0]), float(lo[1]), float(lo[2])), spacing, shape  # type: ignore[return-value]


def _frame_winds(
    case_dir: Path,
    props: SnowProperties,
    stage: int,
    flakes: snow_core.FlakeSystem,
    frames: int,
    fps: float,
    spinup: float,
    np_ranks: int,
    frozen: bool,
    timing: dict[str, float],
) -> tuple[dict[str, Any], Iterator[snow_core.Wind], Any]:
    """The wind of every frame (still, frozen or transient), what it is for flakes.json, and
    the TransientWind that makes it (None unless transient)."""
    from coupler.loop.core import build_scene, core_wind, raised_objects
    from coupler.wind.sample import read_wind_vti

    vdb = stage_dir(case_dir, stage) / "snow.vdb"
    wind_info: dict[str, Any]
    winds: Iterator[snow_core.Wind]
    transient = None
    if not props.wind.enabled:
        wind_info = {"mode": "still", "reason": f"wind.solver {props.wind.solver}, still air"}
        if props.wind.solver != "none":
            wind_info["reason"] = "wind.speed 0: still air"
        still = core_wind(props.wind, None)
        winds = (still for _ in range(frames))
    elif frozen:
        wind_file = stage_dir(case_dir, stage) / "wind.vti"
        if not wind_file.is_file():
            raise FileNotFoundError(f"{wind_file}: no steady wind to freeze (the stage has none)")
        steady = core_wind(props.wind, read_wind_vti(wind_file))
        wind_info = {
            "mode": "frozen",
            "reason": f"--frozen: the steady {props.wind.solver} wind of stage {stage}",
            "file": str(wind_file.relative_to(case_dir)),
        }
        winds = (steady for _ in range(frames))
    else:
        from coupler.wind.transient import TransientWind

        t1 = time.perf_counter()
        solids = build_scene(case_dir, props)
        lo, hi = solids.bounds()  # the stage loop's background box comes from the solids
        scene = build_scene(case_dir, props)
        scene.load(str(vdb))
        cfd_voxel = max(props.level_set.voxel_size, props.wind.surface_cell_size / 2)
        points, triangles = scene.mesh_surface(cfd_voxel)
        surface = case_dir / SNOW_SURFACE
        surface.parent.mkdir(parents=True, exist_ok=True)
        write_mesh(surface_mesh(points, triangles), surface)
        transient = TransientWind(case_dir, props.wind, np=np_ranks)
        transient.case.objects = raised_objects(case_dir, props)  # as the stages' winds
        info = transient.prepare(surface, tuple(lo), tuple(hi), frames, fps, spinup)
        timing["cfdSetup"] = time.perf_counter() - t1
        origin, spacing, shape = _sample_grid(
            flakes, props.wind.sample_spacing, transient.case.domain_min, transient.case.domain_max
        )
        wind_info = {
            "mode": "transient",
            "reason": "pisoFoam on the final snow surface, one field per frame",
            "solver": "pisoFoam",
            "cells": info.cells,
            "deltaT": info.delta_t,
            "stepsPerFrame": info.steps_per_frame,
            "spinupFrames": info.spinup_frames,
            "warmStart": info.warm_start,
            "sampleGrid": {"origin": origin, "spacing": spacing, "shape": shape},
            "work": str(info.work.relative_to(case_dir)),
        }
        winds = (core_wind(props.wind, s) for s in transient.frames(origin, spacing, shape))
    return wind_info, winds, transient


def run_flakes(
    case_dir: Path,
    frames: int = 300,
    fps: float = 30.0,
    count: int = 10000,
    seed: int = 1,
    merged: bool = False,
    frozen: bool = False,
    np_ranks: int = 1,
    spinup: float = 0.0,
    show_progress: bool = True,
) -> dict[str, Any]:
    """Simulate and write the animation; returns the summary written to ``flakes.json``."""

    if frames < 1 or not fps > 0 or count < 1:
        raise ValueError("need frames >= 1, fps > 0 and count >= 1")
    case_dir = Path(case_dir)
    props = load_properties(case_dir)
    stage = last_stage(case_dir)
    vdb = stage_dir(case_dir, stage) / "snow.vdb"
    out_dir = case_dir / FLAKES_DIR
    out_dir.mkdir(exist_ok=True)
    for old in list(out_dir.glob("frame_*.vtp")) + list(out_dir.glob("merged_*.vtp")):
        old.unlink()
    timing = {"setup": 0.0, "cfdSetup": 0.0, "wind": 0.0, "flakes": 0.0, "write": 0.0}
    t0 = time.perf_counter()
    templates = build_templates(props.temperature, count=TEMPLATE_COUNT, seed=seed)
    write_templates(templates, out_dir / TEMPLATES_FILE)
    flakes = snow_core.FlakeSystem(str(vdb), flake_params(props), count, seed)
    timing["setup"] = time.perf_counter() - t0

    wind_info, winds, transient = _frame_winds(
        case_dir, props, stage, flakes, frames, fps, spinup, np_ranks, frozen, timing
    )
    log.info(
        "flakes: %d flakes, %d frames at %g fps, wind %s", count, frames, fps, wind_info["mode"]
    )
    log.info("flakes: wind: %s", wind_info["reason"])

    summary: dict[str, Any] = {
        "case": case_dir.name,
        "stage": stage,
        "frames": 0,
        "fps": fps,
        "count": count,
        "seed": seed,
        "temperature": props.temperature,
        "meanRadius": flakes.mean_radius,
        "dry": snow_core.is_dry_snow(props.temperature),
        "wind": wind_info,
        "domain": {"min": list(flakes.domain_min), "max": list(flakes.domain_max)},
    }
    dt = 1.0 / fps
    with tqdm(total=frames, desc="flakes", unit="frame", disable=not show_progress) as bar:
        wind_iter = iter(winds)
        for k in range(frames):
            t1 = time.perf_counter()
            wind = next(wind_iter)
            t2 = time.perf_counter()
            flakes.step_frame(wind, dt)
            t3 = time.perf_counter()
            write_mesh(frame_points(flakes), out_dir / frame_name(k))
            if merged:
                write_mesh(merged_mesh(flakes, templates), out_dir / f"merged_{k:04d}.vtp")
            write_frame_series(out_dir, k + 1, fps)
            t4 = time.perf_counter()
            timing["wind"] += t2 - t1
            timing["flakes"] += t3 - t2
            timing["write"] += t4 - t3
            bar.update(1)
            bar.set_postfix(respawned=flakes.respawned)
        close = getattr(wind_iter, "close", None)
        if close is not None:
            close()
    summary["frames"] = frames
    summary["counters"] = dict(flakes.counters)
    summary["seconds"] = {k: round(v, 3) for k, v in timing.items()}
    summary["secondsPerFrame"] = {
        "flakes": round(timing["flakes"] / frames, 5),
        "wind": round(timing["wind"] / frames, 5),
    }
    if transient is not None:
        summary["seconds"]["cfd"] = round(transient.seconds_cfd, 3)
    write_json(out_dir / SUMMARY_FILE, summary)
    log.info(
        "flakes: wrote %d frames to %s (%.3f s/frame flakes, %.3f s/frame wind; %d respawned)",
        frames,
        out_dir,
        summary["secondsPerFrame"]["flakes"],
        summary["secondsPerFrame"]["wind"],
        flakes.respawned,
    )
    return summary
