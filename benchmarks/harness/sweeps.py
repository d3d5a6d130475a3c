"""One knob swept over settings, errors against the finest setting, the seed-to-seed floor."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from benchmarks.harness.metrics import l1_vs_reference
from benchmarks.harness.record import Run
from benchmarks.harness.runner import run_point


def sweep(
    scene: str,
    base: dict[str, Any],
    knob: str,
    settings: list[tuple[str, dict[str, Any]]],
    work: Path,
    error: Any = None,
    cell: float | None = None,
) -> tuple[list[dict[str, Any]], list[Run]]:
    """Run ``scene`` with ``base`` plus each setting's overrides (label, overrides).

    ``error(run, runs)`` gives a dict with at least ``error``; without it, ``error`` is
    :func:`l1_vs_reference` against the last setting (list the finest last) on a common grid
    of ``cell`` [m] (the drift pattern), and ``errorRaster`` the same on the coarser raster
    (package-scale bumps included). Returns the table rows (in order) and the runs."""
    runs: list[Run] = []
    for label, overrides in settings:
        run = run_point(scene, {**base, **overrides}, work, name=f"{knob}-{label}")
        run.extra["label"] = label
        runs.append(run)
        print(
            f"  {scene} {knob}={label}: {run.seconds:.1f} s, {run.voxels} voxels,"
            f" {run.packages} packages",
            flush=True,
        )
    rows = []
    for run in runs:
        if error:
            measured = error(run, runs)
        else:
            measured = {
                "error": l1_vs_reference(run, runs[-1], cell),
                "errorRaster": l1_vs_reference(run, runs[-1]),
                "compareCell": cell,
            }
        rows.append(
            {
                "setting": run.extra["label"],
                "knob": knob,
                **measured,
                **run.summary(),
            }
        )
    return rows, runs


def seed_noise(
    ref: Run, work: Path, cell: float | None = None, seed: int = 2
) -> tuple[dict[str, float], Run]:
    """L1 error (as :func:`l1_vs_reference`, on ``cell`` and on the raster) of the
    reference's own settings with another seed: the floor below which an "error against the
    finest run" means nothing."""
    other = run_point(ref.scene, {**ref.overrides, "seed": seed}, work, name=f"seed{seed}")
    noise = {
        "error": l1_vs_reference(other, ref, cell),
        "errorRaster": l1_vs_reference(other, ref),
        "seconds": other.seconds,
    }
    print(f"  seed-to-seed noise of {ref.extra.get('label', '')}: {noise}", flush=True)
    return noise, other


SWEEP_COLUMNS = [
    ("setting", "setting", ""),
    ("seconds", "seconds", ".1f"),
    ("error", "error", ".4f"),
    ("raster err", "errorRaster", ".4f"),
    ("voxels", "voxels", "d"),
    ("cells", "cells", "d"),
    ("packages", "packages", "d"),
    ("vol.err", "volumeError", ".3%"),
    ("discarded", "discardedShare", ".2%"),
    ("peak MiB", "peakRssMiB", ".0f"),
]
