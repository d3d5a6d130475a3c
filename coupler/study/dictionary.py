"""Read ``system/studyDict``: the wind rose, the seeds and the named variants of a study.

The dictionary is OpenFOAM syntax, parsed by foamlib, like ``constant/snowProperties``::

    windRose                 // (direction speed hours) per sector, or a CSV file name
    (
        (270 3 40)           // from the west, 3 m/s, 40 snowfall hours
        (0   3 20)           // from the north
    );
    seeds (1 2);
    variants
    {
        base  {}
        heavy { snowfall { depth 0.2; } }   // any snowProperties keys, nested as there
    }

``direction`` is the compass bearing the wind blows *from* [°], clockwise from north, with
north +y and east +x (the wind-rose convention of weather stations); ``speed`` [m/s] is at
``wind.referenceHeight``; ``hours`` are the snowfall hours of the sector (any positive
frequency will do: only the shares count). A CSV has the header ``direction,speed,hours``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from foamlib import FoamFile

from coupler.study.project import RunError

STUDY_DICT = Path("system") / "studyDict"
CSV_COLUMNS = ("direction", "speed", "hours")
KEYS = ("windRose", "seeds", "variants")


class StudyError(RunError):
    """The study dictionary or a member is wrong; the message says how to fix it."""


@dataclass(frozen=True)
class Sector:
    """One wind-rose sector: the wind blows from ``bearing`` [°] at ``speed`` [m/s]."""

    bearing: float
    speed: float
    hours: float

    @property
    def direction(self) -> tuple[float, float, float]:
        """Unit flow vector (where the wind goes): from the north (0°) it blows towards -y."""
        b = math.radians(self.bearing)
        return (_clean(-math.sin(b)), _clean(-math.cos(b)), 0.0)


@dataclass(frozen=True)
class StudySpec:
    sectors: tuple[Sector, ...]  # empty: the base case's own wind only
    seeds: tuple[int, ...]  # empty: the base case's own seed only
    variants: dict[str, dict[str, Any]]  # name -> nested snowProperties overrides

    def shares(self) -> list[float]:
        """Each sector's share of the snowfall hours (they sum to 1)."""
        total = sum(s.hours for s in self.sectors)
        return [s.hours / total for s in self.sectors]


def _clean(x: float) -> float:
    return 0.0 if abs(x) < 1e-12 else x


def _fail(key: str, reason: str, fix: str) -> StudyError:
    return StudyError(f"{STUDY_DICT}: {key}: {reason}. {fix}")


def _positive(value: Any, key: str, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(key, f"expected a number, got {value!r}", "Write a plain number")
    if value < 0 or (value == 0 and not allow_zero):
        raise _fail(key, f"{value:g} is out of range", "Use a positive number")
    return float(value)


def _sector(row: Any, key: str) -> Sector:
    if not isinstance(row, list | tuple) or len(row) != 3:
        raise _fail(key, f"expected (direction speed hours), got {row!r}", "Write e.g. (270 3 40)")
    bearing = row[0]
    if isinstance(bearing, bool) or not isinstance(bearing, int | float):
        raise _fail(f"{key}.direction", f"expected degrees, got {bearing!r}", "Write e.g. 270")
    if not 0.0 <= bearing < 360.0:
        raise _fail(f"{key}.direction", f"{bearing:g} is out of range", "Use 0 ≤ direction < 360")
    speed = _positive(row[1], f"{key}.speed", allow_zero=True)
    if speed > 100.0:
        raise _fail(f"{key}.speed", f"{speed:g} m/s is out of range", "Use a speed ≤ 100 m/s")
    return Sector(float(bearing), speed, _positive(row[2], f"{key}.hours"))


def read_rose_csv(path: Path) -> tuple[Sector, ...]:
    """Sectors from a CSV with the header ``direction,speed,hours`` (one row per sector)."""
    if not path.is_file():
        raise StudyError(
            f"{STUDY_DICT}: windRose: {path} not found. Put the CSV next to the study "
            "(paths are relative to the study directory)"
        )
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        columns = [c.strip() for c in reader.fieldnames or []]
        if columns != list(CSV_COLUMNS):
            raise StudyError(
                f"{path}: header {','.join(columns) or '(none)'}: expected "
                f"{','.join(CSV_COLUMNS)}. Write that header line first"
            )
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                values = [float(row[c]) for c in reader.fieldnames or []]
            except (TypeError, ValueError) as error:
                raise StudyError(f"{path}: line {line}: {error}. Write three numbers") from error
            rows.append(_sector(values, f"windRose ({path.name} line {line})"))
    if not rows:
        raise StudyError(f"{path}: no sectors. Add one row per sector")
    return tuple(rows)


def parse_study(data: dict[str, Any], study_dir: Path) -> StudySpec:
    """Validate a parsed studyDict (as foamlib returns it)."""
    for key in data:
        if key not in KEYS and key != "FoamFile":
            raise _fail(key, "unknown key", f"Known keys: {', '.join(KEYS)}")
    rose = data.get("windRose")
    sectors: tuple[Sector, ...] = ()
    if isinstance(rose, str):
        sectors = read_rose_csv(Path(study_dir) / rose.strip('"'))
    elif rose is not None:
        if not isinstance(rose, list) or not rose:
            raise _fail("windRose", f"expected a list of sectors, got {rose!r}", "See the header")
        sectors = tuple(_sector(row, f"windRose[{i}]") for i, row in enumerate(rose))
    bearings = [s.bearing for s in sectors]
    if len(set(bearings)) != len(bearings):
        raise _fail("windRose", f"a direction appears twice in {bearings}", "Merge the sectors")

    seeds_raw = data.get("seeds", [])
    if not isinstance(seeds_raw, list):
        seeds_raw = [seeds_raw]
    seeds = []
    for i, seed in enumerate(seeds_raw):
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise _fail(f"seeds[{i}]", f"expected an integer ≥ 0, got {seed!r}", "e.g. (1 2 3)")
        seeds.append(int(seed))
    if len(set(seeds)) != len(seeds):
        raise _fail("seeds", f"a seed appears twice in {seeds}", "List each seed once")

    variants_raw = data.get("variants", {"base": {}})
    if not isinstance(variants_raw, dict) or not variants_raw:
        raise _fail("variants", "expected a dictionary of named overrides", "e.g. { base {} }")
    variants: dict[str, dict[str, Any]] = {}
    for name, overrides in variants_raw.items():
        if not isinstance(overrides, dict):
            raise _fail(f"variants.{name}", f"expected {{ … }}, got {overrides!r}", "Use {}")
        if not name.replace("-", "").replace("_", "").isalnum():
            raise _fail(f"variants.{name}", "the name is used as a directory", "Use [A-Za-z0-9_-]")
        variants[name] = dict(overrides)
    return StudySpec(sectors, tuple(seeds), variants)


def load_study(study_dir: Path) -> StudySpec:
    """Read and validate ``STUDY/system/studyDict``."""
    path = Path(study_dir) / STUDY_DICT
    if not path.is_file():
        raise StudyError(
            f"{path}: no such file. Create a study with `snowdrift study new {study_dir} "
            "--scene NAME`"
        )
    try:
        data = FoamFile(path).as_dict()
    except Exception as error:  # foamlib raises its own parse errors
        raise StudyError(f"{path}: not a valid OpenFOAM dictionary: {error}") from error
    return parse_study(dict(data), Path(study_dir))


def flatten(overrides: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{snowfall: {depth: 0.2}}`` -> ``{"snowfall.depth": 0.2}`` (dotted snowProperties keys)."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flatten(value, dotted + "."))
        else:
            out[dotted] = value
    return out


TEMPLATE = """\
FoamFile
{{
    version     2.0;
    format      ascii;
    class       dictionary;
    object      studyDict;
}}

// Wind rose of the snowfall hours, one (direction speed hours) per sector: direction is the
// compass bearing the wind blows from [deg] (0 north = +y, 90 east = +x), speed [m/s] at
// wind.referenceHeight, hours the sector's snowfall hours. Or a CSV file with the header
// direction,speed,hours:   windRose "windrose.csv";
{rose}

// One member per seed (snowProperties seed).
seeds ({seeds});

// Named variants: snowProperties keys to override, nested as in constant/snowProperties.
variants
{{
    base {{}}
    // heavy {{ snowfall {{ depth 0.2; }} }}
}}
"""


def template_text(bearing: float, speed: float, seed: int, windy: bool) -> str:
    """A starting studyDict: four sectors around the base wind, two seeds."""
    if windy:
        rows = "\n".join(
            f"    ({(bearing + 90 * k) % 360:g} {speed:g} {h})"
            for k, h in enumerate((40, 20, 20, 20))
        )
        rose = f"windRose\n(\n{rows}\n);"
    else:
        rose = "// windRose ( (270 3 40) (0 3 20) );   (the base case has no wind)"
    return TEMPLATE.format(rose=rose, seeds=f"{seed} {seed + 1}")
