"""Resume a run after its last complete stage, exactly as an uninterrupted run would go on.

A stage is complete once ``snow/stats.json`` lists it. Resuming checks that the listed stages
come from the same inputs (a fingerprint of snowProperties and every object surface) and that
the last stage's ``snow.vdb`` is the file the run wrote (its SHA-1), then removes whatever a
killed run left beyond that stage.

Usage::

    stats = completed_stages(case_dir, fingerprint, resume=True)   # RunStats or None
    discard_incomplete(case_dir, len(stats.stages) if stats else 0)
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from coupler.case import layout
from coupler.case.checks import check_case_format
from coupler.config import SnowProperties
from coupler.errors import RunError
from coupler.loop.record import RunStats
from coupler.output.files import STATS_FILE, read_stats


def file_sha1(path: Path) -> str:
    digest = hashlib.sha1()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def inputs_fingerprint(case_dir: Path, props: SnowProperties) -> str:
    """SHA-1 of what a run depends on: snowProperties and every object surface."""
    digest = hashlib.sha1((Path(case_dir) / layout.PROPERTIES_FILE).read_bytes())
    for obj in props.objects.values():
        digest.update(file_sha1(Path(case_dir) / layout.TRI_SURFACE_DIR / obj.surface).encode())
    return digest.hexdigest()


def completed_stages(case_dir: Path, fingerprint: str, resume: bool) -> RunStats | None:
    """The stages ``stats.json`` lists, checked for resuming; None when there are none.

    Raises RunError when stages exist and ``resume`` is off, when the inputs changed since
    they ran, or when the last stage's snow is not the file the run wrote.
    """
    snow_dir = Path(case_dir) / layout.SNOW_DIR
    data = read_stats(snow_dir)
    if data:
        check_case_format(data, str(snow_dir / STATS_FILE))
    done = len(data["stages"]) if data else 0
    if not done:
        return None
    if not resume:
        raise RunError(
            f"{snow_dir / STATS_FILE} already lists {done} complete stage(s). "
            f"Continue with `snowdrift run {case_dir} --resume`, or start over after "
            f"`snowdrift clean {case_dir}`"
        )
    if data.get("inputs") != fingerprint:
        raise RunError(
            f"{snow_dir / STATS_FILE}: the case inputs (snowProperties or a surface) "
            "changed since those stages were run, so they cannot be continued. "
            f"Start over with `snowdrift clean {case_dir}`"
        )
    try:
        stats = RunStats.from_json(data)
    except (KeyError, TypeError) as error:
        raise RunError(
            f"{snow_dir / STATS_FILE}: not the stage list this version writes ({error!r}). "
            f"Start over with `snowdrift clean {case_dir}`"
        ) from error
    last = stats.stages[-1]
    vdb = layout.stage_dir(case_dir, last.stage) / "snow.vdb"
    if not vdb.is_file() or file_sha1(vdb) != last.snowSha1:
        raise RunError(
            f"{vdb}: missing or not the file this run wrote (checksum differs), e.g. a "
            f".vdb copied from another case. Restore it, or start over with "
            f"`snowdrift clean {case_dir}`"
        )
    return stats


def discard_incomplete(case_dir: Path, done: int) -> None:
    """Remove what a killed run left beyond its last complete stage (``done`` stages)."""
    case_dir = Path(case_dir)
    snow_dir = case_dir / layout.SNOW_DIR
    if snow_dir.is_dir():
        for entry in snow_dir.iterdir():
            if entry.name.startswith("."):
                layout.remove(entry)
    for folder in (snow_dir, case_dir / layout.WIND_DIR):
        for stage, entry in layout.stage_dirs(folder).items():
            if stage >= done:
                layout.remove(entry)
    # OpenFOAM times are stage + 1; a killed solve leaves only its work folder.
    for entry in layout.time_dirs(case_dir):
        if entry.name.isdigit() and int(entry.name) > done:
            layout.remove(entry)
    for entry in case_dir.iterdir():
        if entry.is_dir() and layout.is_temporary(entry):
            layout.remove(entry)
