"""``snowdrift bench``: run the scripts in ``benchmarks/`` (each writes benchmarks/results/*.json).

Benchmarks are repository files, not part of the installed package: run from a checkout.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from pathlib import Path

log = logging.getLogger("snowdrift")

QUICK_BUDGET_S = 15 * 60  # `snowdrift bench --quick` must finish in 15 minutes on 2 cores


def find_benchmarks(start: Path | None = None) -> Path:
    """The ``benchmarks/`` folder of the checkout containing ``start`` (default: cwd)."""
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / "benchmarks").is_dir() and (folder / "pyproject.toml").is_file():
            return folder / "benchmarks"
    raise FileNotFoundError(
        f"no benchmarks/ folder above {here}: run `snowdrift bench` from a Snowdrift checkout"
    )


def run_benchmarks(quick: bool = False, stress: bool = False, only: str | None = None) -> int:
    """Run every ``benchmarks/bench_*.py`` (``--quick`` is passed on); returns failures."""
    bench_dir = find_benchmarks()
    root = bench_dir.parent
    failures = 0
    suite_start = time.perf_counter()
    scripts = sorted(bench_dir.glob("bench_*.py"))
    if only:
        scripts = [s for s in scripts if only in s.stem]
    for script in scripts:
        start = time.perf_counter()
        # As a module from the checkout's top, so `benchmarks` and `tests` import as packages.
        args = [sys.executable, "-m", f"benchmarks.{script.stem}"] + (["--quick"] if quick else [])
        log.info("benchmark %s", script.name)
        status = subprocess.run(args, cwd=root).returncode
        log.info(
            "benchmark %s: %s in %.0f s",
            script.name,
            "ok" if status == 0 else f"FAILED ({status})",
            time.perf_counter() - start,
        )
        failures += status != 0
    total = time.perf_counter() - suite_start
    log.info("benchmarks: %d script(s) in %.0f s", len(scripts), total)
    if quick and not only and total > QUICK_BUDGET_S:
        log.warning(
            "benchmarks --quick took %.0f s, over the %d s budget (load average %.1f): "
            "shorten the slowest script's --quick plan",
            total,
            QUICK_BUDGET_S,
            os.getloadavg()[0],
        )
    if stress:
        log.info("stress tests: every condition (pytest -m stress)")
        status = subprocess.run(
            [sys.executable, "-m", "pytest", "-m", "stress", "--stress-all"], cwd=root
        ).returncode
        failures += status != 0
    return failures
