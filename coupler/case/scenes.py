"""Built-in scenes: closed solids made with gmsh's OpenCASCADE kernel, written as STL by meshio.

Each scene is a function returning its objects (gmsh shapes per object) and its
snowProperties. The ground is always a slab whose top face is z = 0.

Usage::

    from coupler.case.scenes import write_scene
    write_scene(Path("mycase"), "houses")
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import gmsh
import meshio
import numpy as np

from coupler.case.layout import TRI_SURFACE_DIR
from coupler.config import (
    Erosion,
    LevelSet,
    Packages,
    Snowfall,
    SnowObject,
    SnowProperties,
    Source,
    Wind,
    write_properties,
)

NO_WIND = Wind(solver="none", speed=0.0)


@dataclass
class Shape:
    """One gmsh OCC solid: a box, a sphere, optionally rotated about an axis through its centre."""

    kind: str  # "box" | "sphere"
    at: tuple[float, float, float]  # box: min corner; sphere: centre
    size: tuple[float, float, float] | float  # box: extents; sphere: radius
    rotate: tuple[tuple[float, float, float], float] | None = None  # (axis, degrees)
    subtract: bool = False  # cut this shape out of the others (bowls, cavities)


@dataclass
class Scene:
    description: str
    objects: dict[str, list[Shape]]
    properties: SnowProperties
    mesh_size: dict[str, float] = field(
        default_factory=dict
    )  # per object, default: scene scale / 8


def ground(x0: float, y0: float, x1: float, y1: float, thickness: float = 1.0) -> list[Shape]:
    return [Shape("box", (x0, y0, -thickness), (x1 - x0, y1 - y0, thickness))]


def box(x0: float, y0: float, x1: float, y1: float, height: float, sink: float = 0.2) -> Shape:
    """A building on the ground; its base sinks into the slab so the union is watertight."""
    return Shape("box", (x0, y0, -sink), (x1 - x0, y1 - y0, height + sink))


def sphere_scene() -> Scene:
    return Scene(
        "Thesis §4.1: a sphere of radius 1 m on the ground, no wind, T = −2 °C",
        {"ground": ground(-2.5, -2.5, 2.5, 2.5), "sphere": [Shape("sphere", (0, 0, 0.98), 1.0)]},
        SnowProperties(
            temperature=-2.0,
            wind=NO_WIND,
            snowfall=Snowfall(
                depth=0.3,
                stages=3,
                source=Source((-1.5, -1.5, 2.6), (3, 0, 0), (0, 3, 0)),
            ),
            packages=Packages(radius=0.05, min_slide_radius=0.03, update_every=100),
            level_set=LevelSet(voxel_size=0.025, half_width=3),
            objects={
                "ground": SnowObject("ground.stl", 0.8),
                "sphere": SnowObject("sphere.stl", 0.8),
            },
        ),
        {"sphere": 0.1},
    )


def houses_scene() -> Scene:
    # Feldman & O'Brien (2002), as in thesis §4.2 fig. 4.7: box houses on open ground.
    houses = [
        box(-6, -7, 0, -2, 4.0),
        box(-6, 2, -1, 7, 3.5),
        box(4, -3, 9, 3, 4.5),
    ]
    return Scene(
        "Thesis §4.2 (Feldman–O'Brien): three box houses, wind 5 m/s, T = −3 °C",
        {"ground": ground(-15, -12, 25, 12), "houses": houses},
        SnowProperties(
            temperature=-3.0,
            wind=Wind(
                speed=5.0,
                reference_height=10.0,
                roughness=0.01,
                cell_size=2.0,
                surface_level=(1, 2),
                iterations=200,
                sample_spacing=0.25,
            ),
            # Over the whole fetch: a flake falls from 6 m at 0.5-1.5 m/s and drifts about
            # 10-47 m downwind (less near the ground than the log law says), so the ground from
            # x = -15 to 25 sees an even snowfall only from a source reaching from -62 to 15 m
            # (docs/validation-houses.md).
            # A 3 % error at 1 m: the open ground's 1 m blocks then scatter under 5 % (5 % read
            # 6-7 %, docs/validation-houses.md).
            snowfall=Snowfall(
                depth=0.1,
                stages=3,
                source=Source((-65, -12, 6), (80, 0, 0), (0, 24, 0)),
                target_error=0.03,
            ),
            # Light packages grown as a layer: a snow cover, with its error (docs/deposition.md).
            packages=Packages(radius=0.1, min_slide_radius=0.05, deposition="flux", sub_steps=3),
            level_set=LevelSet(voxel_size=0.05, half_width=3),
            objects={
                "ground": SnowObject("ground.stl", 0.8),
                "houses": SnowObject("houses.stl", 0.5),
            },
        ),
    )


def cube_scene() -> Scene:
    # Oikawa's 1 m cube in Sapporo, as modelled by Tominaga et al. (2011) and driftScalarDyFoam.
    return Scene(
        "1 m cube on a 10 m × 10 m ground, wind 3 m/s at 1 m, z0 = 0.0002 m (Oikawa/Tominaga)",
        {"ground": ground(-5, -5, 5, 5), "cube": [box(-0.5, -0.5, 0.5, 0.5, 1.0)]},
        SnowProperties(
            temperature=-5.0,
            wind=Wind(
                speed=3.0,
                reference_height=1.0,
                roughness=0.0002,
                cell_size=0.25,
                sample_spacing=0.05,
            ),
            snowfall=Snowfall(
                depth=0.05,
                duration=4.0,
                stages=3,
                source=Source((-6, -5, 1.6), (9, 0, 0), (0, 10, 0)),
                # As driftScalarDyFoam's snowAroundBuilding (Tominaga et al. 2011): u*t 0.15
                # m/s, and deposition 1 − u*²/u*t² of what lands.
                erosion=Erosion(enabled=False, u_star_threshold=0.15, deposition="tominaga"),
            ),
            packages=Packages(radius=0.02, min_slide_radius=0.01),
            level_set=LevelSet(voxel_size=0.01, half_width=3),
            objects={
                "ground": SnowObject("ground.stl", 0.8),
                "cube": SnowObject("cube.stl", 0.5),
            },
        ),
    )


def roof_step_scene(upper_length: float = 10.0, lower_length: float = 12.0) -> Scene:
    """A 6 m building upwind of a 3 m one; ``upper_length`` is ASCE 7's l_u (EN 1991-1-3's
    b1), the upper roof's length along the wind [m], ``lower_length`` the lower roof's (b2)."""
    # A high building upwind of a lower one: the leeward roof-step drift of ASCE 7 §7.7 and
    # EN 1991-1-3 §5.3.6 forms on the lower roof against the step.
    if not (upper_length > 0 and lower_length > 0):
        raise ValueError("roof-step: upper_length and lower_length must be > 0 [m]")
    lu, step = float(upper_length), float(upper_length) + float(lower_length)
    return Scene(
        f"Roof step: a 6 m building ({lu:g} m long) upwind of a 3 m one (leeward drift on the "
        "lower roof)",
        {
            "ground": ground(-20, -12, step + 23, 12),
            "high": [box(0, -6, lu, 6, 6.0)],
            "low": [box(lu, -6, step, 6, 3.0)],
        },
        SnowProperties(
            temperature=-5.0,
            wind=Wind(speed=5.0, reference_height=10.0, roughness=0.03, cell_size=1.0),
            snowfall=Snowfall(
                depth=0.3,
                stages=3,
                source=Source((-15, -8, 10), (step + 13, 0, 0), (0, 16, 0)),
            ),
            packages=Packages(radius=0.1, min_slide_radius=0.05),
            level_set=LevelSet(voxel_size=0.05, half_width=3),
            objects={
                "ground": SnowObject("ground.stl", 0.8),
                "high": SnowObject("high.stl", 0.5),
                "low": SnowObject("low.stl", 0.5),
            },
        ),
    )


def overhang_scene() -> Scene:
    # Snow must rest in several intervals along one vertical line: on top of the floating
    # sphere and on the ground beneath it, with a dry shadow under the sphere.
    return Scene(
        "A sphere floating 1.5 m above the ground and a tilted plate, no wind",
        {
            "ground": ground(-3, -3, 5, 3),
            "sphere": [Shape("sphere", (0, 0, 2.5), 1.0)],
            "plate": [Shape("box", (2.0, -1.0, 1.45), (2.0, 2.0, 0.1), ((0, 1, 0), 25.0))],
        },
        SnowProperties(
            temperature=-3.0,
            wind=NO_WIND,
            snowfall=Snowfall(
                depth=0.2,
                stages=2,
                source=Source((-2, -2, 4), (6, 0, 0), (0, 4, 0)),
            ),
            packages=Packages(radius=0.05, min_slide_radius=0.03, update_every=100),
            level_set=LevelSet(voxel_size=0.025, half_width=3),
            objects={
                "ground": SnowObject("ground.stl", 0.8),
                "sphere": SnowObject("sphere.stl", 0.8),
                "plate": SnowObject("plate.stl", 0.5),
            },
        ),
        {"sphere": 0.1},
    )


def flat_scene() -> Scene:
    return Scene(
        "Bare ground, no wind: the depth must be uniform and equal to the snowfall depth",
        {"ground": ground(-1.5, -1.5, 1.5, 1.5, thickness=0.5)},
        SnowProperties(
            temperature=-5.0,
            wind=NO_WIND,
            snowfall=Snowfall(
                depth=0.1,
                stages=2,
                # Inside the slab's edges, so the lift circles (R ≤ 0.2 m) keep every flake on it.
                source=Source((-1.25, -1.25, 0.8), (2.5, 0, 0), (0, 2.5, 0)),
            ),
            packages=Packages(radius=0.03, min_slide_radius=0.02),
            level_set=LevelSet(voxel_size=0.015, half_width=3),
            objects={"ground": SnowObject("ground.stl", 0.8)},
        ),
    )


SCENES: dict[str, Callable[[], Scene]] = {
    "sphere": sphere_scene,
    "houses": houses_scene,
    "cube": cube_scene,
    "roof-step": roof_step_scene,
    "overhang": overhang_scene,
    "flat": flat_scene,
}


def _add_shape(shape: Shape) -> tuple[int, int]:
    occ = gmsh.model.occ
    if shape.kind == "box":
        tag = occ.addBox(*shape.at, *shape.size)
        centre = np.add(shape.at, np.multiply(shape.size, 0.5))
    elif shape.kind == "sphere":
        tag = occ.addSphere(*shape.at, shape.size)
        centre = np.asarray(shape.at)
    else:
        raise ValueError(f"unknown shape kind {shape.kind!r}")
    if shape.rotate:
        axis, degrees = shape.rotate
        occ.rotate([(3, tag)], *centre, *axis, math.radians(degrees))
    return 3, tag


def mesh_object(shapes: list[Shape], mesh_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed triangle surface of the union of ``shapes``: points (N, 3), triangles (M, 3)."""
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("object")
        volumes = [_add_shape(s) for s in shapes if not s.subtract]
        holes = [_add_shape(s) for s in shapes if s.subtract]
        if len(volumes) > 1:
            volumes, _ = gmsh.model.occ.fuse(volumes[:1], volumes[1:])
        if holes:
            gmsh.model.occ.cut(volumes, holes)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", mesh_size / 4)
        gmsh.model.mesh.generate(2)
        node_tags, coords, _ = gmsh.model.mesh.getNodes()
        points = coords.reshape(-1, 3)
        index = np.full(int(node_tags.max()) + 1, -1, dtype=np.int64)
        index[node_tags.astype(np.int64)] = np.arange(len(node_tags))
        _, _, elem_nodes = gmsh.model.mesh.getElements(dim=2)
        triangles = index[np.concatenate(elem_nodes).astype(np.int64)].reshape(-1, 3)
    finally:
        gmsh.finalize()
    return points, triangles.astype(np.int32)


def scene_names() -> list[str]:
    return list(SCENES)


def write_scene(case_dir: Path, name: str, **params: float) -> Scene:
    """Write a built-in scene's surfaces and snowProperties into ``case_dir``.

    ``params`` go to the scene's generator, e.g.
    ``write_scene(Path("c"), "roof-step", upper_length=20.0)``.
    """
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}: choose one of {', '.join(SCENES)}")
    scene = SCENES[name](**params)
    surface_dir = Path(case_dir) / TRI_SURFACE_DIR
    surface_dir.mkdir(parents=True, exist_ok=True)
    for obj_name, shapes in scene.objects.items():
        extent = max(max(s.size) if isinstance(s.size, tuple) else 2 * s.size for s in shapes)
        size = scene.mesh_size.get(obj_name, extent / 8)
        points, triangles = mesh_object(shapes, size)
        path = surface_dir / scene.properties.objects[obj_name].surface
        meshio.write(path, meshio.Mesh(points, [("triangle", triangles)]), binary=True)
    write_properties(case_dir, scene.properties)
    return scene
