"""The members of a study: one ordinary case directory per (direction, seed, variant).

Each member is a copy of the base case's inputs with its own snowProperties edits: the
variant's overrides, its seed, and for a wind-rose sector the wind's speed and direction.
The spawn rectangle is turned about the scene's vertical centre line by the angle between
the base wind and the member's, so a source placed upwind in the base case stays upwind;
the CFD box follows ``wind.direction`` by itself (the wind case orients its inlet and
padding to it). Every member receives the base case's whole snowfall; its sector's share of
the snowfall hours is its weight in the frequency-weighted map (``combine.py``), so that map
holds exactly the base case's snow volume, while the envelope compares directions at the
same snowfall, as a design check does.

Usage::

    members = prepare_members(Path("mystudy"))   # writes/validates STUDY/members/*
    [m.name for m in members]                    # ['dir270_seed1', 'dir270_seed2', …]
"""

from __future__ import annotations

import filecmp
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyvista as pv

from coupler.study.dictionary import STUDY_DICT, Sector, StudyError, StudySpec, flatten
from coupler.study.project import (
    PROPERTIES_FILE,
    TRI_SURFACE_DIR,
    SnowProperties,
    SnowPropertiesError,
    edit_properties,
    generated_paths,
    is_case,
    load_properties,
    read_stats,
    stage_dir,
    write_json,
)

MEMBERS_DIR = "members"
RESULTS_DIR = "results"
MEMBER_FILE = "member.json"
# What a study adds to its base case; never copied into a member.
STUDY_ENTRIES = (MEMBERS_DIR, RESULTS_DIR, "log.study")


@dataclass(frozen=True)
class Member:
    name: str
    path: Path
    variant: str
    sector: Sector | None  # None: the base case's wind
    seed: int
    share: float  # the sector's share of the snowfall hours (1 without a wind rose)

    @property
    def bearing(self) -> float | None:
        return None if self.sector is None else self.sector.bearing


def bearing_label(bearing: float) -> str:
    """``dir270``, ``dir022.5``: a member name's direction part."""
    return f"dir{int(bearing):03d}" if float(bearing).is_integer() else f"dir{bearing:05.1f}"


def base_bearing(props: SnowProperties) -> float:
    """Compass bearing the base case's wind blows from [°]."""
    dx, dy, _ = props.wind.direction
    if math.hypot(dx, dy) == 0.0:
        raise StudyError(f"{PROPERTIES_FILE}: wind.direction has no horizontal component")
    return math.degrees(math.atan2(-dx, -dy)) % 360.0


def plan_members(study_dir: Path, spec: StudySpec, base: SnowProperties) -> list[Member]:
    """Every member of the study, named after what varies (directions, seeds, variants)."""
    study_dir = Path(study_dir)
    sectors: list[Sector | None] = list(spec.sectors) or [None]
    shares = spec.shares() if spec.sectors else [1.0]
    seeds = list(spec.seeds) or [base.seed]
    members = []
    for variant in spec.variants:
        for sector, share in zip(sectors, shares, strict=True):
            for seed in seeds:
                parts = []
                if sector is not None and len(sectors) > 1:
                    parts.append(bearing_label(sector.bearing))
                if len(seeds) > 1:
                    parts.append(f"seed{seed}")
                if len(spec.variants) > 1 or variant != "base":
                    parts.append(variant)
                name = "_".join(parts) or "base"
                path = study_dir / MEMBERS_DIR / name
                members.append(Member(name, path, variant, sector, seed, share))
    return members


def scene_centre(case_dir: Path, props: SnowProperties) -> tuple[float, float]:
    """Centre (x, y) of the bounding box of every object's surface."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for obj in props.objects.values():
        bounds = np.asarray(pv.read(Path(case_dir) / TRI_SURFACE_DIR / obj.surface).bounds)
        lo = np.minimum(lo, bounds[0::2])
        hi = np.maximum(hi, bounds[1::2])
    return float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2


def turn(vector: tuple[float, ...], angle: float) -> list[float]:
    """``vector`` turned by ``angle`` [rad] about the vertical (anticlockwise seen from above)."""
    c, s = math.cos(angle), math.sin(angle)
    x, y, z = vector
    return [_round(c * x - s * y), _round(s * x + c * y), float(z)]


def _round(x: float) -> float:
    return float(round(x, 9))  # keep 90° turns exact in the written dictionary


def sector_edits(
    props: SnowProperties, sector: Sector, centre: tuple[float, float]
) -> dict[str, object]:
    """snowProperties edits that turn a case to ``sector``'s wind (source kept upwind)."""
    d0 = np.array(props.wind.direction[:2], dtype=float)
    d1 = np.array(sector.direction[:2], dtype=float)
    d0 /= np.linalg.norm(d0)
    angle = math.atan2(d0[0] * d1[1] - d0[1] * d1[0], float(d0 @ d1))
    source = props.snowfall.source
    cx, cy = centre
    ox, oy, oz = source.origin
    origin = turn((ox - cx, oy - cy, oz), angle)
    origin[0] += cx
    origin[1] += cy
    return {
        "wind.speed": sector.speed,
        "wind.direction": [_round(c) for c in sector.direction],
        "snowfall.source.origin": [_round(c) for c in origin],
        "snowfall.source.u": turn(source.u, angle),
        "snowfall.source.v": turn(source.v, angle),
    }


def _ignore_for(base: Path):  # noqa: ANN202 (a shutil.copytree ignore callable)
    skip = {p.resolve() for p in generated_paths(base)}
    skip |= {(base / e).resolve() for e in STUDY_ENTRIES}
    skip.add((base / STUDY_DICT).resolve())

    def ignore(directory: str, names: list[str]) -> set[str]:
        here = Path(directory).resolve()
        return {n for n in names if here / n in skip}

    return ignore


def _same_inputs(new: Path, old: Path) -> bool:
    """``old`` has ``new``'s snowProperties and object surfaces, byte for byte: what a run
    depends on (the OpenFOAM dictionaries are the template, which runs edit themselves)."""
    inputs = [PROPERTIES_FILE, *(p.relative_to(new) for p in (new / TRI_SURFACE_DIR).iterdir())]
    for relative in inputs:
        other = old / relative
        if not other.is_file() or not filecmp.cmp(new / relative, other, shallow=False):
            return False
    return True


def _write_inputs(
    study_dir: Path, member: Member, spec: StudySpec, centre: tuple[float, float], tmp: Path
) -> None:
    shutil.copytree(study_dir, tmp, ignore=_ignore_for(study_dir))
    where = f"{STUDY_DICT}: variants.{member.variant}"
    try:
        overrides = flatten(spec.variants[member.variant])
        if overrides:
            edit_properties(tmp, overrides)
        props = load_properties(tmp)
    except (SnowPropertiesError, KeyError, TypeError) as error:
        raise StudyError(f"{where}: {error}. Override only keys snowProperties knows") from error
    edits: dict[str, object] = {"seed": member.seed}
    if member.sector is not None:
        if not props.wind.enabled and props.wind.solver == "none":
            raise StudyError(
                f"{STUDY_DICT}: windRose: the base case (variant {member.variant}) has "
                "wind.solver none. Set a wind solver in its snowProperties, or remove windRose"
            )
        if props.snowfall.wind_schedule:
            raise StudyError(
                f"{STUDY_DICT}: windRose: variant {member.variant} has a snowfall.windSchedule, "
                "which sets the wind per stage. Use one or the other"
            )
        edits.update(sector_edits(props, member.sector, centre))
    edit_properties(tmp, edits)
    try:
        load_properties(tmp)
    except SnowPropertiesError as error:
        raise StudyError(f"member {member.name}: {error}") from error


def member_info(member: Member) -> dict[str, object]:
    return {
        "name": member.name,
        "variant": member.variant,
        "direction": member.bearing,
        "speed": None if member.sector is None else member.sector.speed,
        "hours": None if member.sector is None else member.sector.hours,
        "share": member.share,
        "seed": member.seed,
    }


def write_member(
    study_dir: Path, member: Member, spec: StudySpec, centre: tuple[float, float]
) -> str:
    """Write (or check) one member's inputs: returns 'new', 'kept' or 'rewritten'.

    A member whose inputs the studyDict no longer gives is rewritten only while it has no
    results; otherwise this is an error (its results would not match the dictionary).
    """
    member.path.parent.mkdir(parents=True, exist_ok=True)
    tmp = member.path.with_name(f".{member.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        _write_inputs(study_dir, member, spec, centre, tmp)
        status = "new"
        if member.path.exists():
            if _same_inputs(tmp, member.path):
                write_json(member.path / MEMBER_FILE, member_info(member))
                return "kept"
            if read_stats(member.path / "snow") is not None:
                raise StudyError(
                    f"{member.path}: its inputs differ from what {STUDY_DICT} (or the base case) "
                    "now gives, and it has results. Remove the member directory to run it "
                    "again, or restore the dictionary"
                )
            shutil.rmtree(member.path)
            status = "rewritten"
        write_json(tmp / MEMBER_FILE, member_info(member))
        os.replace(tmp, member.path)
        return status
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def prepare_members(study_dir: Path) -> list[Member]:
    """Read the study, write every member's inputs (keeping up-to-date ones), return them."""
    from coupler.study.dictionary import load_study

    study_dir = Path(study_dir)
    if not is_case(study_dir):
        raise StudyError(
            f"{study_dir}: not a study (no {PROPERTIES_FILE}). Create one with "
            f"`snowdrift study new {study_dir} --scene NAME`"
        )
    spec = load_study(study_dir)
    base = load_properties(study_dir)
    members = plan_members(study_dir, spec, base)
    centre = scene_centre(study_dir, base)
    for member in members:
        write_member(study_dir, member, spec, centre)
    return members


def stages_done(member: Member) -> int:
    """Stages listed complete in the member's ``snow/stats.json`` (0 before any run)."""
    stats = read_stats(member.path / "snow")
    return len(stats["stages"]) if stats else 0


def stages_total(member: Member) -> int:
    return load_properties(member.path).snowfall.stages


def is_complete(member: Member) -> bool:
    total = stages_total(member)
    return (
        stages_done(member) >= total and (stage_dir(member.path, total - 1) / "depth.vti").is_file()
    )
