"""Snowflake template meshes built in layers (thesis §3.3.3, after Aagaard & Lerche 2004).

A flake of radius r has ``n_layers = ceil(r / r_layer)`` rings; every ring holds the same
number of triangles (10 for dry snow, 40 for wet), so triangles crowd toward the centre.
Ring 0 is a fan around the centre; every triangle of ring i > 0 is anchored on a vertex of
ring i - 1, so no triangle floats free. Each template has two meshes: the second is meant
for a semi-transparent material that makes the flake look soft.

Usage::

    templates = build_templates(temperature=-3.0, count=256, seed=1)
    write_templates(templates, Path("flakes/templates.vtp"))
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv

import snow_core

LAYER_RADIUS = 1.0e-3  # [m] r_layer: constant for all layers


def flake_radius(temperature: float) -> float:
    """Eq. 3.1 (Aagaard & Lerche after Jung 2000): mean flake radius [m], from snow_core."""
    return float(snow_core.flake_radius(temperature))


def triangles_per_layer(temperature: float) -> int:
    """10 triangles per layer for dry snow, 40 for wet (snow_core.is_dry_snow: below −1 °C)."""
    return 10 if snow_core.is_dry_snow(temperature) else 40


@dataclass(frozen=True)
class FlakeMesh:
    points: np.ndarray  # (N, 3) float32, flake in its own frame, centred at 0, in the xy plane
    triangles: np.ndarray  # (M, 3) int32


@dataclass(frozen=True)
class FlakeTemplate:
    radius: float
    opaque: FlakeMesh
    translucent: FlakeMesh


def _layered_mesh(radius: float, per_layer: int, rng: np.random.Generator) -> FlakeMesh:
    layers = max(1, math.ceil(radius / LAYER_RADIUS - 1e-9))
    ring = radius / layers
    points = [np.zeros((1, 3))]
    triangles = []
    count = 1
    anchors_from = np.zeros(1, dtype=np.int64)  # outer vertices of the last ring
    anchor_angle = np.zeros(1)
    for layer in range(layers):
        r_in, r_out = layer * ring, (layer + 1) * ring
        pick = rng.integers(0, len(anchors_from), per_layer)
        anchor = anchors_from[pick]
        if layer == 0:  # a fan around the centre
            centre, spread = rng.uniform(0, 2 * math.pi, per_layer), 0.75
        else:  # grow outward from a vertex of the ring inside
            centre, spread = anchor_angle[pick] + rng.normal(0, 0.35, per_layer), 0.5
        angles = centre[:, None] + np.array([-1, 1]) * rng.uniform(0.05, spread, (per_layer, 2))
        r = rng.uniform(max(r_in, 0.3 * r_out), r_out, (per_layer, 2))
        z = rng.normal(0, 0.05 * ring, (per_layer, 2))
        new = np.stack([r * np.cos(angles), r * np.sin(angles), z], axis=-1).reshape(-1, 3)
        ids = count + np.arange(2 * per_layer).reshape(per_layer, 2)
        triangles.append(np.column_stack([anchor, ids]))
        points.append(new)
        count += len(new)
        anchors_from, anchor_angle = ids.ravel(), angles.ravel()
    return FlakeMesh(
        np.concatenate(points).astype(np.float32), np.concatenate(triangles).astype(np.int32)
    )


def build_templates(temperature: float, count: int = 256, seed: int = 1) -> list[FlakeTemplate]:
    """``count`` template flakes for one temperature, at the eq. 3.1 mean radius."""
    rng = np.random.default_rng([seed, 0x5F1A])
    radius = flake_radius(temperature)
    per_layer = triangles_per_layer(temperature)
    return [
        FlakeTemplate(
            radius, _layered_mesh(radius, per_layer, rng), _layered_mesh(radius, per_layer, rng)
        )
        for _ in range(count)
    ]


def connected_components(mesh: FlakeMesh) -> int:
    """Number of vertex-connected pieces of the triangles (1 means nothing floats free)."""
    parent = np.arange(len(mesh.points))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in mesh.triangles:
        for u, v in ((a, b), (b, c)):
            ru, rv = find(u), find(v)
            if ru != rv:
                parent[ru] = rv
    used = np.unique(mesh.triangles)
    return len({find(int(i)) for i in used})


def templates_polydata(templates: list[FlakeTemplate]) -> pv.PolyData:
    """All templates in one PolyData with cell arrays ``template`` (id) and ``part`` (0/1)."""
    points, faces, template_id, part = [], [], [], []
    offset = 0
    for index, template in enumerate(templates):
        for kind, mesh in enumerate((template.opaque, template.translucent)):
            points.append(mesh.points)
            faces.append(
                np.column_stack([np.full(len(mesh.triangles), 3), mesh.triangles + offset])
            )
            template_id.append(np.full(len(mesh.triangles), index, dtype=np.int32))
            part.append(np.full(len(mesh.triangles), kind, dtype=np.uint8))
            offset += len(mesh.points)
    poly = pv.PolyData(np.concatenate(points), np.concatenate(faces).ravel())
    poly.cell_data["template"] = np.concatenate(template_id)
    poly.cell_data["part"] = np.concatenate(part)
    return poly


def write_templates(templates: list[FlakeTemplate], path: Path) -> None:
    from coupler.output.files import write_mesh

    write_mesh(templates_polydata(templates), path)
