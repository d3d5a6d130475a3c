"""Every snowProperties key, defined once: name, type and range (its check), default, unit, help.

Each section is a frozen dataclass; each of its fields is declared with :func:`key`, whose
metadata the rest derives from: validation and reading (:mod:`coupler.config.io`), the
dictionary ``snowdrift new`` writes (the dataclass defaults) and the docs' key table
(:func:`coupler.config.table.markdown`, ``snowdrift keys --markdown``).

Usage::

    from coupler.config.schema import Wind
    Wind().speed                          # 5.0, the default
    key_of(Wind, "reference_height")      # "referenceHeight"
"""

from __future__ import annotations

import math
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from typing import Any

from coupler.config.checks import (
    Choice,
    FileName,
    Integer,
    LevelPair,
    Real,
    Switch,
    Vector,
    VectorOf3,
)
from coupler.wind.turbulence import TURBULENCE_MODELS

SOLVERS = ("simpleFoam", "pisoFoam", "none")
DEPOSITION_LAWS = ("threshold", "tominaga")
DEPOSITIONS = ("flux", "package")
MAX_TARGET_ERROR = 0.5  # snowfall.targetError's bound, and a stage's


def key(name: str, default: Any, check: Any, unit: str = "", help: str = "") -> Any:
    """A field that is the snowProperties key ``name`` (``default`` MISSING: required)."""
    meta = {"key": name, "check": check, "unit": unit, "help": help}
    if default is MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def section(name: str, cls: type, help: str) -> Any:
    """A field that is the sub-dictionary ``name`` { … } of section ``cls``."""
    return field(default_factory=cls, metadata={"key": name, "section": cls, "help": help})


def keyed_fields(cls: type) -> list[Field]:
    """The fields of a section that are snowProperties keys, in file order."""
    return [f for f in fields(cls) if "key" in f.metadata]


def key_of(cls: type, attr: str) -> str:
    """The snowProperties name of the field ``attr`` of section ``cls``."""
    return next(f.metadata["key"] for f in fields(cls) if f.name == attr)


POSITIVE = Real(0.0, lo_open=True)


@dataclass(frozen=True)
class Source:
    """Spawn rectangle: points ``origin + s*u + t*v`` for s, t in [0, 1]."""

    origin: Vector = key("origin", (-10.0, -10.0, 8.0), VectorOf3(), "m", "a corner")
    u: Vector = key("u", (40.0, 0.0, 0.0), VectorOf3(nonzero=True), "m", "one edge")
    v: Vector = key("v", (0.0, 20.0, 0.0), VectorOf3(nonzero=True), "m", "the other edge")

    @property
    def area(self) -> float:
        ux, uy, uz = self.u
        vx, vy, vz = self.v
        return math.hypot(uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)


@dataclass(frozen=True)
class Erosion:
    enabled: bool = key("enabled", False, Switch(), "", "erode where u* > uStarThreshold")
    u_star_threshold: float = key(
        "uStarThreshold", 0.2, POSITIVE, "m/s", "threshold friction velocity u*t (fresh snow)"
    )
    a: float = key("A", 7e-4, POSITIVE, "s/m", "Naaim et al. (1998) erosion coefficient")
    bed_density: float = key(
        "bedDensity", 150.0, Real(0.0, 917.0, lo_open=True), "kg/m³", "density of the snow bed"
    )
    deposition: str = key(
        "deposition",
        "threshold",
        Choice(DEPOSITION_LAWS),
        "",
        "share of the snow landing where u* is high that settles: threshold none where "
        "u* > u*t; tominaga 1 − u*²/u*t² (Tominaga et al. 2011)",
    )


@dataclass(frozen=True)
class WindStage:
    speed: float = key("speed", MISSING, Real(0.0, 100.0), "m/s", "Uref of this stage")
    direction: Vector = key(
        "direction", MISSING, VectorOf3(nonzero=True), "", "wind direction of this stage"
    )


@dataclass(frozen=True)
class Wind:
    solver: str = key("solver", "simpleFoam", Choice(SOLVERS), "", "none: still air, no CFD")
    speed: float = key("speed", 5.0, Real(0.0, 100.0), "m/s", "Uref at referenceHeight")
    direction: Vector = key("direction", (1.0, 0.0, 0.0), VectorOf3(nonzero=True), "", "z is up")
    reference_height: float = key("referenceHeight", 10.0, POSITIVE, "m", "Zref")
    roughness: float = key(
        "roughness",
        0.01,
        Real(0.0, 10.0, lo_open=True),
        "m",
        "aerodynamic roughness z0 of the terrain: the inlet profile and the ground's wall faces",
    )
    snow_roughness: float = key(
        "snowRoughness",
        0.0005,
        Real(0.0, 10.0, lo_open=True),
        "m",
        "z0 of the wall faces on the objects above the ground (roofs, walls, the snow on them); "
        "snow is 0.1-1 mm",
    )
    cell_size: float = key("cellSize", 0.5, POSITIVE, "m", "background (blockMesh) cell")
    surface_level: tuple[int, int] = key(
        "surfaceLevel", (2, 3), LevelPair(), "", "snappyHexMesh refinement at the snow surface"
    )
    iterations: int = key("iterations", 300, Integer(1), "", "solver iterations (time steps)")
    sample_spacing: float = key(
        "sampleSpacing", 0.25, POSITIVE, "m", "spacing of the Cartesian grid the core reads"
    )
    remesh_tolerance: float = key(
        "remeshTolerance",
        0.5,
        Real(0.0),
        "surface cells",
        "re-solve the wind once the snow surface moved more than this since the last solve",
    )
    turbulent_dispersion: bool = key(
        "turbulentDispersion",
        False,
        Switch(),
        "",
        "random turbulent velocity from k added to the packages' wind",
    )
    near_cell_size: float = key(
        "nearCellSize",
        0.0,
        Real(0.0),
        "m",
        "cells of this size (cellSize / 2^n) in a box around the objects above the ground, "
        "bare ground included; 0: no such box",
    )
    near_distance: float = key(
        "nearDistance", 1.0, POSITIVE, "m", "how far that box reaches beyond the objects"
    )
    turbulence_model: str = key(
        "turbulenceModel", "kEpsilon", Choice(TURBULENCE_MODELS), "", "RAS model of the solve"
    )

    @property
    def near_level(self) -> int:
        """snappy refinement level of the near box (0 without one): cellSize / 2**level."""
        if self.near_cell_size <= 0.0:
            return 0
        return round(math.log2(self.cell_size / self.near_cell_size))

    @property
    def finest_cell_size(self) -> float:
        """Smallest cell snappy makes: the surface's maximum level or the near box."""
        finest = self.cell_size / 2 ** self.surface_level[1]
        return min(finest, self.near_cell_size) if self.near_cell_size > 0.0 else finest

    @property
    def enabled(self) -> bool:
        """True when a CFD solve is needed at all."""
        return self.solver != "none" and self.speed > 0.0

    @property
    def surface_cell_size(self) -> float:
        """Cell size at the snow surface after snappy's minimum surface refinement."""
        return self.cell_size / 2 ** self.surface_level[0]


@dataclass(frozen=True)
class Snowfall:
    depth: float = key(
        "depth", 0.3, POSITIVE, "m", "fresh snow depth equivalent over the source area"
    )
    duration: float = key("duration", 24.0, POSITIVE, "h", "physical time the snowfall covers")
    stages: int = key("stages", 5, Integer(1), "", "snow stages (a wind solve each at most)")
    max_stage_change: float = key(
        "maxStageChange",
        0.0,
        Real(0.0),
        "surface cells",
        "split a stage into pieces (each may re-solve the wind) so that none moves the snow "
        "surface by more than this × the CFD surface cell; 0: never split",
    )
    source: Source = section("source", Source, "spawn rectangle")
    erosion: Erosion = section("erosion", Erosion, "wind erosion of the snow")
    target_error: float = key(
        "targetError",
        0.05,
        Real(0.0, MAX_TARGET_ERROR),
        "",
        "flux deposition: relative standard error of the final depth over 1 m cells (each of S "
        "stages aims at it × √S, from a Poisson guess of the count measured again after each "
        "sub-step but the last, up to packages.maxCount); 0: packages.count",
    )
    wind_schedule: tuple[WindStage, ...] = field(
        default=(),
        metadata={
            "key": "windSchedule",
            "schedule": WindStage,
            "help": "optional, one { speed; direction; } per stage: overrides the wind's",
        },
    )

    @property
    def volume(self) -> float:
        """Total snow volume emitted over the whole run [m³]."""
        return self.depth * self.source.area


@dataclass(frozen=True)
class Packages:
    radius: float = key("radius", 0.1, POSITIVE, "m", "snow package radius")
    min_slide_radius: float = key(
        "minSlideRadius", 0.03, POSITIVE, "m", "smallest sliding package; ≥ levelSet.voxelSize"
    )
    slide_split: int = key("slideSplit", 4, Integer(1), "", "pieces a sliding package splits in")
    update_every: int = key(
        "updateEvery", 200, Integer(1), "", "valid collisions between local level-set updates"
    )
    slide_acceleration: float = key(
        "slideAcceleration",
        0.5,
        Real(0.0, 1.0, lo_open=True),
        "",
        "factor on the downslope gravity of a sliding package (thesis eq. 3.11-3.13)",
    )
    deposition: str = key(
        "deposition",
        "package",
        Choice(DEPOSITIONS),
        "",
        "flux: what settles in a sub-step grows the snow as one layer spread over kernelRadius; "
        "package: every settling package writes its own stable shape (the thesis' method)",
    )
    count: int = key(
        "count",
        0,
        Integer(0),
        "",
        "flux: packages a stage, at least (snowfall.targetError may trace more); 0: volume / "
        "package volume",
    )
    max_count: int = key(
        "maxCount", 4_000_000, Integer(1), "", "flux: most packages a stage may trace"
    )
    batches: int = key(
        "batches", 4, Integer(2, 64), "", "flux: independent package batches of the error estimate"
    )
    kernel_radius: float = key(
        "kernelRadius",
        2.0,
        Real(0.0, 3.0, lo_open=True),
        "voxels",
        "flux: radius of the kernel the settled snow is spread over",
    )
    sub_steps: int = key(
        "subSteps",
        4,
        Integer(1, 64),
        "",
        "flux: level-set growths a stage, at least (more when the snowfall is over half a voxel "
        "a growth)",
    )


@dataclass(frozen=True)
class LevelSet:
    voxel_size: float = key("voxelSize", 0.02, POSITIVE, "m", "snow level-set voxel")
    half_width: int = key("halfWidth", 3, Integer(2), "voxels", "narrow-band half width")


@dataclass(frozen=True)
class SnowObject:
    surface: str = key("surface", MISSING, FileName(), "", "closed surface file (STL, OBJ)")
    smoothness: float = key("smoothness", 0.8, Real(0.0, 1.0), "", "C_smooth of the snow on it")


@dataclass(frozen=True)
class Loads:
    """Snow loads on the roofs (docs/loads.md): load = ρ_snow g depth, μ = load / s_ref with
    s_ref = C_e C_t I_s p_g (EN 1991-1-3 s = μ C_e C_t s_k; ASCE 7 I_s, C_e, C_t)."""

    snow_density: float = key(
        "snowDensity",
        150.0,
        Real(0.0, 917.0, lo_open=True),
        "kg/m³",
        "density of the settled snow that turns depth into load (as snowfall.erosion.bedDensity)",
    )
    ground_snow_load: float = key(
        "groundSnowLoad",
        0.0,
        Real(0.0),
        "kPa",
        "the code's characteristic ground snow load p_g (s_k); 0: the snowfall's own, "
        "snowDensity g snowfall.depth",
    )
    exposure_factor: float = key(
        "exposureFactor", 1.0, POSITIVE, "", "C_e (ASCE 7 Table 7.3-1, EN 1991-1-3 Table 5.1)"
    )
    thermal_factor: float = key(
        "thermalFactor", 1.0, POSITIVE, "", "C_t (ASCE 7 Table 7.3-2, EN 1991-1-3 §5.2(8))"
    )
    importance_factor: float = key(
        "importanceFactor", 1.0, POSITIVE, "", "I_s (ASCE 7-16 Table 1.5-2); EN has none: 1"
    )


@dataclass(frozen=True)
class SnowProperties:
    temperature: float = key("temperature", -3.0, Real(-60.0, 0.0), "°C", "air temperature")
    gravity: Vector = key("gravity", (0.0, 0.0, -9.81), VectorOf3(nonzero=True), "m/s²", "z is up")
    seed: int = key("seed", 1, Integer(0), "", "random seed: a run is reproducible")
    air_density: float = key("airDensity", 1.29, POSITIVE, "kg/m³", "ρ_air, of drag and erosion")
    wind: Wind = section("wind", Wind, "the wind and its CFD")
    snowfall: Snowfall = section("snowfall", Snowfall, "how much snow falls, where and when")
    packages: Packages = section("packages", Packages, "the snow packages the core moves")
    level_set: LevelSet = section("levelSet", LevelSet, "the snow level sets")
    loads: Loads = section("loads", Loads, "snow loads on the roofs and the codes' inputs")
    objects: dict[str, SnowObject] = field(
        default_factory=dict,
        metadata={
            "key": "objects",
            "objects": SnowObject,
            "help": "NAME { surface FILE; smoothness C; } per solid, at least one",
        },
    )

    def wind_for_stage(self, stage: int) -> Wind:
        """The wind of one stage: ``windSchedule`` overrides speed and direction."""
        if not self.snowfall.wind_schedule:
            return self.wind
        entry = self.snowfall.wind_schedule[stage]
        return replace(self.wind, speed=entry.speed, direction=entry.direction)
