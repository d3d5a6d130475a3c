"""1000 seeded random scenes through the core, every invariant checked (stress_scenes.py).

Each scene runs in a worker process with a wall-time cap: a scene over the cap is killed
and counted as a failure ("timeout"), the next scene gets a fresh worker. Results go to
``results/stress_scenes.jsonl`` one line per scene as they finish, so an interrupted
benchmark continues where it stopped (``--fresh`` starts over).

    python benchmarks/bench_stress_scenes.py [--count 1000] [--seed 2026] [--cap 300] [--quick]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.stress_scenes import (  # noqa: E402
    coverage,
    known_gaps,
    scene_spec,
    tiny_cfd_fields,
)

RESULTS = Path(__file__).resolve().parent / "results"
CFD_SPEEDS = (3.0, 8.0)  # two precomputed fields, each scaled to the scene's speed


def _worker(conn, work: str) -> None:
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
            result = run_scene(spec, fields)
        except Exception as error:  # an exception is a failure to report, not to hide
            result = {"failures": [f"exception: {type(error).__name__}: {error}"], "seconds": 0}
        conn.send(result)


class Worker:
    def __init__(self, work: Path) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, str(work)), daemon=True)
        self.proc.start()
        if not self.conn.poll(1800) or self.conn.recv() != "ready":
            raise RuntimeError("the scene worker did not start")

    def run(self, seed: int, index: int, cap: float) -> dict | None:
        self.conn.send((seed, index))
        if self.conn.poll(cap):
            return self.conn.recv()
        self.proc.kill()
        self.proc.join()
        return None

    def close(self) -> None:
        if self.proc.is_alive():
            self.conn.send(None)
            self.proc.join(10)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--cap", type=float, default=300.0, help="wall seconds per scene")
    parser.add_argument("--fresh", action="store_true")
    parser.add_argument("--quick", action="store_true", help="the first 50 scenes only")
    parser.add_argument("--summary", action="store_true", help="summarise the scenes run so far")
    parser.add_argument("--work", default=str(RESULTS.parent / "work" / "stress_scenes"))
    args = parser.parse_args()
    if args.quick:
        args.count = min(args.count, 50)
    RESULTS.mkdir(parents=True, exist_ok=True)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "stress_scenes.jsonl"
    if args.fresh:
        out.unlink(missing_ok=True)
    done = {}
    if out.is_file():
        for line in out.read_text().splitlines():
            row = json.loads(line)
            if row["seed"] == args.seed:
                done[row["index"]] = row
    if args.summary:
        write_summary(args.seed, done)
        return 0
    tiny_cfd_fields(work, CFD_SPEEDS)  # solve the fields once, before the clock starts
    start = time.perf_counter()
    worker = Worker(work)
    with open(out, "a") as log:
        for index in range(args.count):
            if index in done:
                continue
            result = worker.run(args.seed, index, args.cap)
            if result is None:
                result = {"failures": [f"timeout: over {args.cap:g} s"], "seconds": args.cap}
                worker = Worker(work)
            spec = scene_spec(args.seed, index, len(CFD_SPEEDS))
            row = {"seed": args.seed, "index": index, "label": spec.label(), **result}
            done[index] = row
            log.write(json.dumps(row) + "\n")
            log.flush()
            if row["failures"]:
                print(f"FAIL {row['label']}: {row['failures']}", flush=True)
            elif index % 50 == 0:
                print(f"{len(done)} scenes, {time.perf_counter() - start:.0f} s", flush=True)
    worker.close()
    write_summary(args.seed, done)
    return 1 if any(known_gaps(r["failures"])[0] for r in done.values()) else 0


def write_summary(seed: int, done: dict) -> dict:
    rows = [done[i] for i in sorted(done)]
    failed = [r for r in rows if known_gaps(r["failures"])[0]]
    gaps = [r for r in rows if known_gaps(r["failures"])[1]]
    specs = [scene_spec(seed, r["index"], len(CFD_SPEEDS)) for r in rows]
    summary = {
        "seed": seed,
        "scenes": len(rows),
        "failures": len(failed),
        "failed": [{"label": r["label"], "failures": r["failures"]} for r in failed],
        "slopeGaps": len(gaps),
        "gaps": [{"label": r["label"], "gaps": known_gaps(r["failures"])[1]} for r in gaps],
        "sceneSeconds": {
            "total": sum(r.get("seconds", 0.0) for r in rows),
            "max": max((r.get("seconds", 0.0) for r in rows), default=0.0),
        },
        "coverage": coverage(specs),
    }
    (RESULTS / "stress_scenes.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k not in ("failed", "gaps")}, indent=2))
    return summary


if __name__ == "__main__":
    sys.exit(main())
