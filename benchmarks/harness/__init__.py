"""The run-time-against-error benchmarks' harness.

Each ``benchmarks/bench_*.py`` sweeps one knob: it writes a case per setting from a built-in
scene (snowProperties edited with foamlib, as a user would; :mod:`.cases`), runs it end to end
through the stage loop in a fresh subprocess, so every point also reports its own peak RSS
(:mod:`.runner`, giving a :class:`.record.Run`), measures an error against an analytic answer
or against the finest run (:mod:`.metrics`, :mod:`.sweeps`), prints a table and writes
``benchmarks/results/<name>.json`` (:mod:`.results`) and ``<name>.png``: run time against
error, Pareto front marked (:mod:`.plots`).

Usage, from the top of the checkout (``python -m benchmarks.bench_levelset``)::

    from benchmarks.harness.runner import run_point
    from benchmarks.harness.metrics import flat_rms
    point = run_point("flat", {"levelSet.voxelSize": 0.02}, work)   # one subprocess run
    error = flat_rms(point, margin=0.35)

Run one case by hand (what :func:`.runner.run_point` does in its subprocess)::

    python -m benchmarks.harness.runner run CASE_DIR
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
