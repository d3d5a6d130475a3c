"""Read, validate and write ``constant/snowProperties`` (OpenFOAM syntax, parsed by foamlib).

Validation walks the key definitions of :mod:`coupler.config.schema`: unknown keys, wrong
types and out-of-range values are rejected before any work starts, with the key path and how
to fix it; then the keys that depend on each other are checked together.

Usage::

    props = load_properties(Path("mycase"))
    write_properties(Path("other"), props)               # every key, defaults included
    edit_properties(Path("mycase"), {"snowfall.depth": 0.1})
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

from foamlib import FoamFile

from coupler.case.layout import PROPERTIES_FILE, atomic_path
from coupler.config.checks import SnowPropertiesError, fail
from coupler.config.schema import SnowObject, SnowProperties, WindStage, keyed_fields


def _section(cls: type, data: Any, path: str) -> Any:
    if not isinstance(data, dict):
        raise fail(
            path or "file", f"expected a dictionary {{ … }}, got {data!r}", "Use { key value; }"
        )
    by_key = {f.metadata["key"]: f for f in keyed_fields(cls)}
    values: dict[str, Any] = {}
    for name, value in data.items():
        key_path = f"{path}.{name}" if path else name
        if name not in by_key:
            if not path and name == "FoamFile":
                continue
            raise fail(key_path, "unknown key", f"Known keys here: {', '.join(by_key)}")
        meta = by_key[name].metadata
        if "objects" in meta:
            values[by_key[name].name] = _objects(value, key_path)
        elif "schedule" in meta:
            values[by_key[name].name] = _wind_schedule(value, key_path)
        elif "section" in meta:
            values[by_key[name].name] = _section(meta["section"], value, key_path)
        else:
            values[by_key[name].name] = meta["check"](value, key_path)
    try:
        return cls(**values)
    except TypeError as error:  # a required key (no default) is missing
        required = [f.metadata["key"] for f in keyed_fields(cls) if f.name not in values]
        raise fail(path, f"missing {', '.join(required)}", "Add the key") from error


def _objects(data: Any, path: str) -> dict[str, SnowObject]:
    if not isinstance(data, dict) or not data:
        raise fail(
            path,
            "expected a non-empty dictionary of objects",
            "Add e.g. ground { surface ground.stl; }",
        )
    return {name: _section(SnowObject, entry, f"{path}.{name}") for name, entry in data.items()}


def _wind_schedule(data: Any, path: str) -> tuple[WindStage, ...]:
    if not isinstance(data, list):
        raise fail(path, "expected a list ( { speed …; direction …; } … )", "One entry per stage")
    names = {f.metadata["key"] for f in keyed_fields(WindStage)}
    stages = []
    for i, entry in enumerate(data):
        entry_path = f"{path}[{i}]"
        if not isinstance(entry, dict) or set(entry) != names:
            raise fail(
                entry_path, f"expected {{ speed …; direction …; }}, got {entry!r}", "Give both keys"
            )
        stages.append(_section(WindStage, entry, entry_path))
    return tuple(stages)


def _check_consistency(props: SnowProperties) -> None:
    p = props.packages
    if p.min_slide_radius > p.radius:
        raise fail(
            "packages.minSlideRadius",
            f"{p.min_slide_radius:g} > radius {p.radius:g}",
            "Use minSlideRadius ≤ radius",
        )
    if p.min_slide_radius < props.level_set.voxel_size:
        raise fail(
            "packages.minSlideRadius",
            f"{p.min_slide_radius:g} is below levelSet.voxelSize {props.level_set.voxel_size:g}: "
            "such a package touches no grid point",
            "Raise minSlideRadius or refine voxelSize",
        )
    w = props.wind
    if w.near_cell_size > 0.0:
        # snappy halves cells: only cellSize / 2**n can be made exactly.
        ratio = w.cell_size / w.near_cell_size
        level = round(math.log2(ratio)) if ratio >= 1.0 else 0
        if level < 1 or not math.isclose(ratio, 2**level, rel_tol=1e-6):
            sizes = ", ".join(f"{w.cell_size / 2**n:g}" for n in (1, 2, 3, 4))
            raise fail(
                "wind.nearCellSize",
                f"{w.near_cell_size:g} is not wind.cellSize {w.cell_size:g} / 2^n (n ≥ 1)",
                f"Use one of {sizes} …, or 0 for no near box",
            )
    schedule = props.snowfall.wind_schedule
    if schedule and len(schedule) != props.snowfall.stages:
        raise fail(
            "snowfall.windSchedule",
            f"{len(schedule)} entries for {props.snowfall.stages} stages",
            "Give one entry per stage",
        )
    if props.snowfall.source.area <= 0.0:
        raise fail(
            "snowfall.source",
            "u and v are parallel: the rectangle has no area",
            "Use two independent vectors",
        )


def parse_properties(data: dict[str, Any]) -> SnowProperties:
    """Validate a parsed snowProperties dictionary (as foamlib returns it)."""
    props = _section(SnowProperties, data, "")
    if not props.objects:
        raise fail("objects", "missing", "Add objects { ground { surface ground.stl; } }")
    _check_consistency(props)
    return props


def load_properties(case_dir: Path) -> SnowProperties:
    """Read and validate ``CASE/constant/snowProperties``; surfaces are checked separately."""
    path = Path(case_dir) / PROPERTIES_FILE
    if not path.is_file():
        raise SnowPropertiesError(
            f"{path}: no such file. Create a case with `snowdrift new {case_dir} --scene NAME`"
        )
    try:
        data = FoamFile(path).as_dict()
    except Exception as error:  # foamlib raises its own parse errors
        raise SnowPropertiesError(f"{path}: not a valid OpenFOAM dictionary: {error}") from error
    return parse_properties(dict(data))


def to_dict(obj: Any) -> Any:
    """The snowProperties dictionary for ``obj`` (a section dataclass), with OpenFOAM key names."""
    if isinstance(obj, SnowObject):
        return {"surface": f'"{obj.surface}"', "smoothness": obj.smoothness}
    if is_dataclass(obj):
        out = {}
        for f in fields(obj):
            value = getattr(obj, f.name)
            if "schedule" in f.metadata and not value:
                continue
            out[f.metadata["key"]] = to_dict(value)
        return out
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    if isinstance(obj, tuple) and obj and is_dataclass(obj[0]):
        return [to_dict(entry) for entry in obj]
    if isinstance(obj, tuple):
        return list(obj)
    return obj


def write_properties(case_dir: Path, props: SnowProperties) -> Path:
    """Write ``CASE/constant/snowProperties`` with foamlib (every key, defaults included)."""
    path = Path(case_dir) / PROPERTIES_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        foam = FoamFile(tmp)
        with foam:  # one write for all keys
            for key, value in to_dict(props).items():
                foam[key] = value
            foam["FoamFile"]["object"] = path.name
    return path


def edit_properties(case_dir: Path, overrides: dict[str, Any]) -> Path:
    """Set dotted keys (``"snowfall.depth"``) in ``CASE/constant/snowProperties`` as a user
    would edit them, leaving every other entry as it is."""
    path = Path(case_dir) / PROPERTIES_FILE
    props = FoamFile(path)
    with props:  # one write for all keys
        for dotted, value in overrides.items():
            *parents, key = dotted.split(".")
            node = props
            for parent in parents:
                node = node[parent]
            node[key] = value
    return path
