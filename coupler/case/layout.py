"""The layout of a Snowdrift case directory: every path a run reads or writes, and cleaning.

A case is also an OpenFOAM case (the template's system/, constant/ and 0.orig/)::

    CASE/constant/snowProperties       the snow inputs (coupler.config)
    CASE/constant/triSurface/*.stl     the object surfaces, and the generated snowSurface.stl
    CASE/snow/stage_NNNN/              one stage's outputs; snow/stats.json lists complete ones
    CASE/flakes/, CASE/render/         the snowflake animation and the pictures
    CASE/wind/stage_NNNN/              one stage's OpenFOAM working case and its logs
    CASE/<k+1>/                        stage k's wind, with its own polyMesh (time k + 1)
    CASE/case.foam                     what ParaView / pyvista open

Time directories are found with foamlib's :class:`~foamlib.FoamCase` (a name that reads as
a number). Stage folders are named and parsed here only. Files and folders are written
atomically: under a temporary dot-name first (:func:`is_temporary`), then renamed, so a killed
run leaves the old entry or the new one, never half of one.

Usage::

    from coupler.case import layout
    layout.stage_dir(case, 3)                 # CASE/snow/stage_0003
    layout.stage_of(Path("stage_0003"))       # 3
    with layout.atomic_path(case / "x.json") as tmp:
        tmp.write_text("{}")
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from foamlib import FoamCase

import coupler

PROPERTIES_FILE = Path("constant") / "snowProperties"
TRI_SURFACE_DIR = Path("constant") / "triSurface"
SURFACE_NAME = "snowSurface.stl"  # the snow surface the CFD meshes, made by the stage loop
SNOW_SURFACE = TRI_SURFACE_DIR / SURFACE_NAME
SNOW_DIR = "snow"
STATS_FILE = "stats.json"  # in SNOW_DIR: the complete stages
WIND_DIR = "wind"
FLAKES_DIR = "flakes"
RENDER_DIR = "render"
REPORT_DIR = "report"  # snowdrift report: loads beside the codes
FOAM_MARKER = "case.foam"
TEMPLATE_PARTS = ("system", "constant", "0.orig")
OUTPUT_DIRS = (
    SNOW_DIR,
    "0",
    WIND_DIR,
    "postProcessing",
    "dynamicCode",
    FLAKES_DIR,
    RENDER_DIR,
    REPORT_DIR,
)
_STAGE = re.compile(r"^stage_(\d{4,})$")


# --- stages ------------------------------------------------------------------------------


def stage_name(stage: int) -> str:
    """``stage_NNNN``: the folder name of one stage (outputs and wind work alike)."""
    return f"stage_{stage:04d}"


def stage_of(path: Path) -> int | None:
    """The stage a ``stage_NNNN`` folder belongs to; None for any other name."""
    match = _STAGE.match(Path(path).name)
    return int(match.group(1)) if match else None


def stage_dir(case_dir: Path, stage: int) -> Path:
    """``CASE/snow/stage_NNNN``: the outputs of one stage."""
    return Path(case_dir) / SNOW_DIR / stage_name(stage)


def wind_work_dir(case_dir: Path, stage: int) -> Path:
    """``CASE/wind/stage_NNNN``: the OpenFOAM working case of one stage's wind solve."""
    return Path(case_dir) / WIND_DIR / stage_name(stage)


def stage_dirs(folder: Path) -> dict[int, Path]:
    """The ``stage_NNNN`` folders in ``folder`` by stage number (empty if it does not exist)."""
    folder = Path(folder)
    if not folder.is_dir():
        return {}
    found = {stage_of(entry): entry for entry in folder.iterdir() if entry.is_dir()}
    return {stage: path for stage, path in sorted(found.items()) if stage is not None}


# --- OpenFOAM times ----------------------------------------------------------------------


def time_name(stage: int) -> str:
    """The case-root time directory of stage ``stage``'s wind: ``str(stage + 1)``."""
    return str(stage + 1)


def time_dirs(case: Path) -> list[Path]:
    """Every time directory of the OpenFOAM case ``case`` in time order, ``0`` included."""
    return [Path(case) / time.name for time in FoamCase(case)]


def latest_time(case: Path) -> str | None:
    """The name of the latest time after 0 in ``case``; None when there is none."""
    later = [path for path in time_dirs(case) if float(path.name) > 0]
    return later[-1].name if later else None


def published_stages(case_dir: Path) -> list[int]:
    """Stage times present in the case root, each with its mesh and U (times k + 1 > 0)."""
    times = []
    for path in time_dirs(case_dir):
        if path.name.isdigit() and int(path.name) > 0:
            if (path / "polyMesh" / "points").is_file() and (path / "U").is_file():
                times.append(int(path.name))
    return times


# --- atomic writes -----------------------------------------------------------------------


def is_temporary(path: Path) -> bool:
    """True for what :func:`atomic_path` writes before the rename (left over by a killed run)."""
    name = Path(path).name
    return name.startswith(".") and ".tmp" in name


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary sibling of ``path``; on success rename it over ``path``.

    A directory replaces an existing one in two renames (the old one aside, the new one in),
    so readers see the old directory or the new one, never half of either.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        yield tmp
        if tmp.is_dir() and path.exists():
            old = path.with_name(f".{path.name}.tmp{os.getpid()}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    except OSError as error:
        if error.filename is None and error.errno is not None:  # write(): name the file
            raise OSError(error.errno, error.strerror, str(path)) from error
        raise
    finally:
        remove(tmp)


def remove(path: Path) -> None:
    """Delete a file or a directory tree if it exists."""
    path = Path(path)
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def link_or_copy(src: str, dst: str) -> None:
    """Hard-link ``src`` as ``dst`` (a copy where the file system cannot link)."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


# --- the case as a whole -----------------------------------------------------------------


def is_case(case_dir: Path) -> bool:
    return (Path(case_dir) / PROPERTIES_FILE).is_file()


def template_dir() -> Path:
    """``foam_case/``: inside the installed package, else at the top of the source tree."""
    for candidate in (
        Path(coupler.__file__).parent / "foam_case",
        Path(coupler.__file__).parent.parent / "foam_case",
    ):
        if (candidate / "system" / "controlDict").is_file():
            return candidate
    raise FileNotFoundError("foam_case/ template not found next to the coupler package")


def install_template(case_dir: Path) -> None:
    """Copy the OpenFOAM template (system/, constant/, 0.orig/) into ``case_dir``.

    Template files overwrite their namesakes; the case's own files (snowProperties,
    triSurface/*) are kept. Also writes the empty ``case.foam`` that ParaView opens.
    Usage: ``install_template(Path("mycase"))``.
    """
    case_dir = Path(case_dir)
    source = template_dir()
    for part in TEMPLATE_PARTS:
        shutil.copytree(
            source / part,
            case_dir / part,
            dirs_exist_ok=True,
            ignore=shutil.ignore_patterns(".gitkeep", "__pycache__"),
        )
    (case_dir / FOAM_MARKER).touch()


def generated_paths(case_dir: Path) -> list[Path]:
    """Everything a run writes into a case; the inputs (snowProperties, object surfaces,
    system/, constant/ dictionaries, 0.orig/) are not listed."""
    case_dir = Path(case_dir)
    found = [path for path in time_dirs(case_dir) if path.name != "0"]
    for entry in case_dir.iterdir():
        name = entry.name
        if is_temporary(entry) or name.startswith(("processor", "log.")) or name in OUTPUT_DIRS:
            found.append(entry)
    for generated in (
        "constant/polyMesh",
        "constant/extendedFeatureEdgeMesh",
        str(SNOW_SURFACE),
        str(SNOW_SURFACE.with_suffix(".eMesh")),
    ):
        if (case_dir / generated).exists():
            found.append(case_dir / generated)
    return sorted(set(found))


def clean_case(case_dir: Path) -> list[Path]:
    """Remove what runs wrote, keep the inputs; returns what was removed."""
    removed = generated_paths(case_dir)
    for path in removed:
        remove(path)
    return removed
