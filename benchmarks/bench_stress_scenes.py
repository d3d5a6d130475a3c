"""1000 seeded random scenes through the core, every invariant checked (stress_scenes.py).

Each scene runs in a worker process with a wall-time cap: a scene over the cap is killed
and counted as a failure ("timeout"), its worker replaced. ``--workers N`` runs N scenes at
once, each worker's core on cores/N threads (a scene's result does not depend on its thread
count). Results go to ``results/stress_scenes.jsonl`` (``--out``) one line per scene as they
finish, so an interrupted benchmark continues where it stopped (``--fresh`` starts over).
Progress and an estimate of the time left are printed every ``--every`` scenes.

    python -m benchmarks.bench_stress_scenes [--count 1000] [--seed 2026] [--cap 300]
        [--workers 2] [--quick] [--summary] [--fresh]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from multiprocessing.connection import wait
from pathlib import Path

from benchmarks.harness import RESULTS
from benchmarks.stress_scenes import coverage, scene_spec, tiny_cfd_fields

CFD_SPEEDS = (3.0, 8.0)  # two precomputed fields, each scaled to the scene's speed


def _worker(conn, work: str, threads: int) -> None:
    from benchmarks.stress_scenes import run_scene, tiny_cfd_fields

    fields = tiny_cfd_fields(Path(work), CFD_SPEEDS)
    conn.send("ready")
    while True:
        job = conn.recv()
        if job is None:
            return
        seed, index = job
        spec = scene_spec(seed, index, len(fields))
        try:
            result = run_scene(spec, fields, threads)
        except Exception as error:  # an exception is a failure to report, not to hide
            result = {"failures": [f"exception: {type(error).__name__}: {error}"], "seconds": 0}
        conn.send(result)


class Worker:
    """One scene process; ``start`` hands it a scene, its result is read from ``conn``."""

    def __init__(self, work: Path, threads: int) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, str(work), threads), daemon=True)
        self.proc.start()
        if not self.conn.poll(1800) or self.conn.recv() != "ready":
            raise RuntimeError("the scene worker did not start")
        self.index: int | None = None  # the scene it runs
        self.deadline = 0.0

    def start(self, seed: int, index: int, cap: float) -> None:
        self.conn.send((seed, index))
        self.index, self.deadline = index, time.monotonic() + cap

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join()

    def close(self) -> None:
        if self.proc.is_alive():
            self.conn.send(None)
            self.proc.join(10)


class Progress:
    """Scenes done, wall time and the time left at this run's rate."""

    def __init__(self, total: int, done: int, every: int) -> None:
        self.total, self.first, self.every = total, done, every
        self.start = time.perf_counter()

    def line(self, done: int) -> str:
        elapsed = time.perf_counter() - self.start
        ran = done - self.first
        left = (self.total - done) * elapsed / ran if ran else float("nan")
        eta = f"{left:.0f} s" if left < 120 else f"{left / 60:.0f} min"
        return f"{done}/{self.total} scenes ({ran} in this run), {elapsed:.0f} s, ETA {eta}"

    def show(self, done: int) -> None:
        if (done - self.first) % self.every == 0 or done == self.total:
            print(self.line(done), flush=True)


def run_scenes(args: argparse.Namespace, out: Path, done: dict) -> None:
    """Run the scenes of ``range(args.count)`` not in ``done`` on ``args.workers`` workers,
    appending each result to ``out`` as it arrives."""
    work = Path(args.work)
    todo = [i for i in range(args.count) if i not in done]
    threads = max(1, (os.cpu_count() or 1) // args.workers) if args.workers > 1 else 0
    tiny_cfd_fields(work, CFD_SPEEDS)  # solve the fields once, before the workers start
    progress = Progress(args.count, sum(1 for i in range(args.count) if i in done), args.every)
    print(f"{len(todo)} scenes to run on {args.workers} worker(s)", flush=True)
    workers = [Worker(work, threads) for _ in range(min(args.workers, len(todo)))]
    with open(out, "a") as log:

        def record(index: int, result: dict) -> None:
            spec = scene_spec(args.seed, index, len(CFD_SPEEDS))
            row = {"seed": args.seed, "index": index, "label": spec.label(), **result}
            # Finished, but over the cap (its result was read late, while a worker started).
            if row["seconds"] > args.cap and not row["failures"]:
                row["failures"] = [f"timeout: {row['seconds']:.1f} s, over {args.cap:g} s"]
            done[index] = row
            log.write(json.dumps(row) + "\n")
            log.flush()
            if row["failures"]:
                print(f"FAIL {row['label']}: {row['failures']}", flush=True)
            progress.show(sum(1 for i in range(args.count) if i in done))

        for worker in workers:
            worker.start(args.seed, todo.pop(0), args.cap)
        while any(w.index is not None for w in workers):
            busy = [w for w in workers if w.index is not None]
            timeout = max(0.0, min(w.deadline for w in busy) - time.monotonic())
            ready = wait([w.conn for w in busy], timeout)
            for i, worker in enumerate(workers):
                if worker.index is None:
                    continue
                if worker.conn in ready:
                    try:
                        record(worker.index, worker.conn.recv())
                    except EOFError:  # the scene crashed its process (a core bug to report)
                        worker.kill()
                        crash = f"crash: the worker exited with code {worker.proc.exitcode}"
                        record(worker.index, {"failures": [crash], "seconds": 0})
                        worker = workers[i] = Worker(work, threads)
                elif time.monotonic() >= worker.deadline:
                    worker.kill()
                    timeout_row = {"failures": [f"timeout: over {args.cap:g} s"]}
                    record(worker.index, {**timeout_row, "seconds": args.cap})
                    worker = workers[i] = Worker(work, threads)
                else:
                    continue
                worker.index = None
                if todo:
                    worker.start(args.seed, todo.pop(0), args.cap)
    for worker in workers:
        worker.close()


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--cap", type=float, default=300.0, help="wall seconds per scene")
    parser.add_argument("--workers", type=int, default=1, help="scenes run at once")
    parser.add_argument("--every", type=int, default=10, help="progress every N scenes")
    parser.add_argument("--fresh", action="store_true")
    parser.add_argument("--quick", action="store_true", help="the first 50 scenes only")
    parser.add_argument("--summary", action="store_true", help="summarise the scenes run so far")
    parser.add_argument("--out", default=str(RESULTS / "stress_scenes.jsonl"))
    parser.add_argument("--work", default=str(RESULTS.parent / "work" / "stress_scenes"))
    args = parser.parse_args()
    if args.quick:
        args.count = min(args.count, 50)
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    Path(args.work).mkdir(parents=True, exist_ok=True)
    if args.fresh:
        out.unlink(missing_ok=True)
    done = {}
    if out.is_file():
        for line in out.read_text().splitlines():
            row = json.loads(line)
            if row["seed"] == args.seed:
                done[row["index"]] = row
    run = None
    if not args.summary:
        start = time.perf_counter()
        run_scenes(args, out, done)
        run = {"workers": args.workers, "wallSeconds": round(time.perf_counter() - start, 1)}
    summary = write_summary(args.seed, done, out.with_suffix(".json"), run)
    return 1 if summary["failures"] else 0


def write_summary(seed: int, done: dict, path: Path, run: dict | None = None) -> dict:
    """Counts, failures, seconds and coverage of the scenes in ``done``; ``run``:
    this invocation's workers and wall seconds (the scenes it ran, not earlier ones)."""
    rows = [done[i] for i in sorted(done)]
    failed = [r for r in rows if r["failures"]]
    specs = [scene_spec(seed, r["index"], len(CFD_SPEEDS)) for r in rows]
    summary = {
        "seed": seed,
        "scenes": len(rows),
        "failures": len(failed),
        "failed": [{"label": r["label"], "failures": r["failures"]} for r in failed],
        "sceneSeconds": {
            "total": sum(r.get("seconds", 0.0) for r in rows),
            "max": max((r.get("seconds", 0.0) for r in rows), default=0.0),
        },
        "coverage": coverage(specs),
        "lastRun": run,
    }
    path.write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "failed"}, indent=2))
    return summary


if __name__ == "__main__":
    sys.exit(main())
