"""Seeded random scenes through the snow core, with every invariant checked.

One scene: a ground slab with 1 to 3 objects on it (boxes, spheres, tilted plates,
overhangs on a post, bowls), temperature -40…0 °C, smoothness 0…1, package radius 1…20
voxels, wind calm, uniform log-law 0…40 m/s, or a precomputed CFD field scaled to 0…40 m/s,
and the deposition: per package (even indices) or by accumulated flux (odd), the flux's
batches, kernel radius and sub-steps drawn over the ranges its keys allow.
``scene_spec(seed, index)`` draws it, ``run_scene(spec, fields)`` meshes it (gmsh), runs one
core stage and returns the failed invariants (none expected):

- every stat finite and the snow level set NaN/Inf free at random probes;
- bookkeeping: emitted = deposited + left + discarded (+ in flight + sliding) to 1e-3;
- no snow made by the grid: discarded >= -1e-3 emitted (a level-set gain beyond what the
  packages brought is booked as negative discarded);
- nothing in flight or sliding at the end of the stage;
- the solid level set bit-for-bit unchanged at the probes;
- the free-snow slope under the angle-of-repose bound (90° - θ_AOR + 5°).

Used by tests/stress/test_stress_scenes.py (20 scenes) and ``python -m
benchmarks.bench_stress_scenes`` (1000).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

SLOPE_TOLERANCE_DEG = 5.0
BOOKKEEPING = 1e-3
KINDS = ("box", "sphere", "plate", "overhang", "bowl")
WINDS = ("calm", "uniform", "cfd")
DEPOSITIONS = ("package", "flux")
# The flux keys' ranges (coupler/config/schema.py: packages.batches, kernelRadius, subSteps).
BATCHES = (2, 64)
KERNEL_RADIUS = 3.0  # voxels, (0, 3]
SUB_STEPS = (1, 64)


@dataclass
class ObjectSpec:
    kind: str
    centre: tuple[float, float]
    size: float  # characteristic size [m]
    height: float  # top above the ground [m]
    tilt_deg: float
    smoothness: float


@dataclass
class SceneSpec:
    seed: int
    index: int
    voxel: float
    ground_half: float
    objects: list[ObjectSpec]
    ground_smoothness: float
    temperature: float
    radius_voxels: float
    packages: int  # about this many packages of the nominal radius
    wind: str
    speed: float
    direction_deg: float
    cfd_field: int
    deposition: str = "package"
    batches: int = 4  # the flux's keys (unused per package)
    kernel_radius: float = 2.0  # voxels
    sub_steps: int = 4
    extra: dict[str, Any] = field(default_factory=dict)

    def label(self) -> str:
        kinds = "+".join(o.kind for o in self.objects)
        flux = (
            f", flux {self.sub_steps} steps, {self.batches} batches, "
            f"kernel {self.kernel_radius:.2f} vox"
            if self.deposition == "flux"
            else ""
        )
        return (
            f"scene {self.seed}/{self.index}: {kinds}, T={self.temperature:.1f}, "
            f"r={self.radius_voxels:.1f} vox, wind {self.wind} {self.speed:.1f} m/s{flux}"
        )


def scene_spec(seed: int, index: int, n_fields: int = 0) -> SceneSpec:
    """The ``index``-th scene of the series ``seed`` (independent of every other index)."""
    rng = np.random.default_rng([seed, index])
    voxel = float(rng.uniform(0.04, 0.06))
    objects = []
    for _ in range(int(rng.integers(1, 4))):
        objects.append(
            ObjectSpec(
                kind=str(rng.choice(KINDS)),
                centre=(float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.4, 0.4))),
                size=float(rng.uniform(0.15, 0.5)),
                height=float(rng.uniform(0.15, 0.5)),
                tilt_deg=float(rng.uniform(0.0, 60.0)),
                smoothness=float(rng.uniform(0.0, 1.0)),
            )
        )
    winds = WINDS if n_fields else WINDS[:2]
    wind = str(rng.choice(winds, p=[0.2, 0.5, 0.3] if n_fields else [0.3, 0.7]))
    spec = SceneSpec(
        seed=seed,
        index=index,
        voxel=voxel,
        ground_half=float(rng.uniform(0.8, 1.0)),
        objects=objects,
        ground_smoothness=float(rng.uniform(0.0, 1.0)),
        temperature=float(rng.uniform(-40.0, 0.0)),
        radius_voxels=float(rng.uniform(1.0, 20.0)),
        packages=int(rng.integers(10, 60)),
        wind=wind,
        speed=0.0 if wind == "calm" else float(rng.uniform(0.0, 40.0)),
        direction_deg=float(rng.uniform(0.0, 360.0)),
        cfd_field=int(rng.integers(0, max(n_fields, 1))),
    )
    # Drawn after every other parameter, so a scene's geometry, weather and wind are those
    # the series drew before the deposition was one of its parameters.
    spec.deposition = DEPOSITIONS[index % 2]
    spec.batches = int(rng.integers(BATCHES[0], BATCHES[1] + 1))
    spec.kernel_radius = float(KERNEL_RADIUS - rng.uniform(0.0, KERNEL_RADIUS))  # (0, 3]
    spec.sub_steps = int(rng.integers(SUB_STEPS[0], SUB_STEPS[1] + 1))
    return spec


def object_mesh(obj: ObjectSpec, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed gmsh surface of one object standing on (or sunk into) the ground z = 0."""
    from coupler.case.scenes import Shape, mesh_object

    cx, cy = obj.centre
    s, h = obj.size, obj.height
    size = max(3 * voxel, s / 3)  # coarse: the level set, not the mesh, resolves it
    if obj.kind == "box":
        shapes = [Shape("box", (cx - s / 2, cy - s / 2, -0.1), (s, s, h + 0.1))]
    elif obj.kind == "sphere":
        r = s / 2
        shapes = [Shape("sphere", (cx, cy, h - r), r)]
    elif obj.kind == "plate":  # a thin tilted plate in the air (a canopy, a panel)
        t = max(1.5 * voxel, 0.04)
        shapes = [
            Shape(
                "box",
                (cx - s / 2, cy - s / 2, h + 0.1),
                (s, s, t),
                ((0.0, 1.0, 0.0), obj.tilt_deg),
            )
        ]
    elif obj.kind == "overhang":  # a slab on a post, wider than the post
        post = max(s / 4, 3 * voxel)
        shapes = [
            Shape("box", (cx - post / 2, cy - post / 2, -0.1), (post, post, h + 0.1)),
            Shape("box", (cx - s / 2, cy - s / 2, h), (s, s, max(2 * voxel, 0.06))),
        ]
    elif obj.kind == "bowl":
        r = s / 2
        block = Shape("box", (cx - 1.3 * r, cy - 1.3 * r, -0.1), (2.6 * r, 2.6 * r, h + 0.1))
        hollow = Shape("sphere", (cx, cy, h), r, subtract=True)
        shapes = [block, hollow]
    else:
        raise ValueError(f"unknown object kind {obj.kind!r}")
    return mesh_object(shapes, size)


def ground_mesh(half: float) -> tuple[np.ndarray, np.ndarray]:
    from coupler.case.scenes import Shape, mesh_object

    return mesh_object([Shape("box", (-half, -half, -0.3), (2 * half, 2 * half, 0.3))], half / 2)


@dataclass
class CfdField:
    """A sampled steady wind (coupler.wind.sample.SampledWind) solved at ``speed``."""

    wind: Any
    speed: float
    reference_height: float
    roughness: float


def core_wind(spec: SceneSpec, fields: list[CfdField]) -> Any:
    import snow_core as sc

    a = math.radians(spec.direction_deg)
    direction = (math.cos(a), math.sin(a), 0.0)
    if spec.wind == "calm":
        return sc.Wind(speed=0.0)
    if spec.wind == "uniform":
        return sc.Wind(speed=spec.speed, direction=direction, roughness=0.01, reference_height=1.0)
    f = fields[spec.cfd_field % len(fields)]
    scale = spec.speed / f.speed  # a steady RANS field scales with the inlet speed: U ~ Uref
    return sc.Wind(
        speed=spec.speed,
        direction=(1.0, 0.0, 0.0),
        roughness=f.roughness,
        reference_height=f.reference_height,
        velocity=np.ascontiguousarray(f.wind.velocity * np.float32(scale)),
        origin=f.wind.origin,
        spacing=float(f.wind.spacing[0]),
        fluid_mask=f.wind.fluid_mask,
        k=np.ascontiguousarray(f.wind.k * np.float32(scale**2)),  # k ~ Uref²
    )


def run_scene(
    spec: SceneSpec, fields: list[CfdField] | None = None, threads: int = 0
) -> dict[str, Any]:
    """Mesh and run one scene; returns {'failures': [...], 'stats': {...}, 'seconds': ...}.

    ``threads`` caps the core's threads (0: all cores); the result does not depend on it.
    """
    import snow_core as sc

    start = time.perf_counter()
    fields = fields or []
    scene = sc.Scene(voxel_size=spec.voxel, half_width=3)
    scene.add_object("ground", *ground_mesh(spec.ground_half), spec.ground_smoothness)
    for i, obj in enumerate(spec.objects):
        scene.add_object(f"{obj.kind}{i}", *object_mesh(obj, spec.voxel), obj.smoothness)
    meshed = time.perf_counter()

    p = sc.StageParams()
    p.temperature = spec.temperature
    radius = spec.radius_voxels * spec.voxel
    p.package_radius = radius
    p.min_slide_radius = max(min(radius, 0.03), 0.9 * spec.voxel)
    lo, hi = (np.asarray(b, dtype=float) for b in scene.bounds())
    half = 0.8 * spec.ground_half
    p.source_origin = (-half, -half, float(hi[2]) + 0.3)
    p.source_u, p.source_v = (2 * half, 0.0, 0.0), (0.0, 2 * half, 0.0)
    area = (2 * half) ** 2
    p.volume = float(min(spec.packages * 4.0 / 3.0 * math.pi * radius**3, 0.01 * area))
    p.domain_min = tuple(lo - [0.5, 0.5, 0.0])
    p.domain_max = tuple(hi + [0.5, 0.5, 2.0])
    p.seed = spec.seed * 100003 + spec.index
    p.threads = threads
    p.deposition = spec.deposition
    if spec.deposition == "flux":
        p.batches, p.kernel_radius, p.sub_steps = spec.batches, spec.kernel_radius, spec.sub_steps

    probes = lo + np.random.default_rng(spec.index).random((3000, 3)) * (hi - lo)
    solid_before = scene.sample_solid_phi(probes)
    stats = scene.run_stage(core_wind(spec, fields), p)
    failures = check_invariants(scene, stats, p, probes, solid_before)
    return {
        "failures": failures,
        "stats": {k: v for k, v in stats.as_dict().items() if isinstance(v, int | float)},
        "seconds": time.perf_counter() - start,
        "meshSeconds": meshed - start,
    }


def check_invariants(scene, stats, p, probes, solid_before) -> list[str]:
    import snow_core as sc

    failures = []
    numbers = {k: v for k, v in stats.as_dict().items() if isinstance(v, int | float)}
    bad = [k for k, v in numbers.items() if not math.isfinite(v)]
    if bad:
        failures.append(f"non-finite stats {bad}")
    if not np.isfinite(scene.sample_phi(probes)).all():
        failures.append("NaN/Inf in the snow level set")
    out = stats.deposited + stats.left + stats.discarded + stats.inFlight + stats.sliding
    if abs(stats.emitted - out) > BOOKKEEPING * stats.emitted:
        failures.append(f"bookkeeping: emitted {stats.emitted:.6g} vs accounted {out:.6g}")
    if stats.discarded < -BOOKKEEPING * stats.emitted:
        failures.append(f"the grid made {-stats.discarded:.3g} m³ of snow (discarded < 0)")
    if stats.inFlight != 0.0 or stats.sliding != 0.0:
        failures.append(f"in flight {stats.inFlight:.3g}, sliding {stats.sliding:.3g}")
    if not np.array_equal(scene.sample_solid_phi(probes), solid_before):
        failures.append("solid level set changed")
    bound = 90.0 - sc.theta_aor_deg(p.temperature) + SLOPE_TOLERANCE_DEG
    slope = scene.max_slope_deg() if stats.deposited > 0 else 0.0
    if slope > bound:
        failures.append(f"slope {slope:.1f}° > bound {bound:.1f}°")
    return failures


def tiny_cfd_fields(work: Path, speeds: tuple[float, ...] = (5.0,)) -> list[CfdField]:
    """Steady winds over the test cube (the tests' tiny snappy case, ~10k cells), one per
    inlet speed, solved once and cached as ``work/cfd_<speed>.vti``."""
    from coupler.wind.sample import read_wind_vti, write_wind_vti
    from tests.helpers.wind import CUBE_WIND, cube_case, cube_stl

    out = []
    for speed in speeds:
        path = Path(work) / f"cfd_{speed:g}.vti"
        if not path.is_file():
            case = Path(work) / f"cfd_{speed:g}"
            wc = cube_case(case, speed=speed, iterations=40)
            wc.solve(cube_stl(Path(work) / f"cube_{speed:g}.stl"), 0)
            # Over the slab (x -1…2, y -1…1), up to 1.6 m: where the scenes stand.
            wind = wc.sample(0, (-1.6, -1.6, 0.0), 0.08, (46, 41, 21))
            write_wind_vti(wind, path)
        out.append(
            CfdField(read_wind_vti(path), speed, CUBE_WIND.reference_height, CUBE_WIND.roughness)
        )
    return out


def coverage(specs: list[SceneSpec]) -> dict[str, Any]:
    """How the drawn scenes cover each parameter range (for the report)."""
    kinds = [o.kind for s in specs for o in s.objects]
    flux = [s for s in specs if s.deposition == "flux"]

    def span(values: list) -> list:
        return [min(values), max(values)] if values else []

    return {
        "scenes": len(specs),
        "objects": {k: kinds.count(k) for k in KINDS},
        "winds": {w: sum(s.wind == w for s in specs) for w in WINDS},
        "depositions": {d: sum(s.deposition == d for s in specs) for d in DEPOSITIONS},
        "flux": {
            "batches": span([s.batches for s in flux]),
            "kernelRadius": span([s.kernel_radius for s in flux]),
            "subSteps": span([s.sub_steps for s in flux]),
            "winds": {w: sum(s.wind == w for s in flux) for w in WINDS},
        },
        "temperature": [min(s.temperature for s in specs), max(s.temperature for s in specs)],
        "radiusVoxels": [
            min(s.radius_voxels for s in specs),
            max(s.radius_voxels for s in specs),
        ],
        "speed": [min(s.speed for s in specs), max(s.speed for s in specs)],
        "smoothness": [
            min(o.smoothness for s in specs for o in s.objects),
            max(o.smoothness for s in specs for o in s.objects),
        ],
        "voxel": [min(s.voxel for s in specs), max(s.voxel for s in specs)],
    }


def spec_dict(spec: SceneSpec) -> dict[str, Any]:
    return asdict(spec)
