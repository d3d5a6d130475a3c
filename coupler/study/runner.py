"""Run a study's members on a Dask cluster, each in its own process.

Each member runs as ``python -m coupler.study.member_run MEMBER`` (``snowdrift run MEMBER
--resume`` without progress bars: the stage loop's ``run_case`` in a fresh process). Why a
subprocess per member rather than calling the stage loop inside the worker:

- clean logs: each member's whole output (the stage loop's log lines, OpenFOAM's errors)
  goes to its own ``MEMBER/log.snowdrift``, not into one worker's interleaved log;
- kill-safety: a crash in the core or OpenFOAM ends that process only, never the Dask
  worker, and the member's process tree can be stopped as a whole;
- resumability: it resumes as ``snowdrift run --resume`` does; a killed member continues
  after its last complete stage, and a complete one is never submitted again.

The stage loop holds the member's case lock while it runs, so two studies never run one
member at once (the second reports it as failed, naming the process), and OpenFOAM dies
with the run that started it, so a killed study leaves nothing running in its members.

Cores: a member's CFD ranks and its core threads run one after the other within a stage
(the loop waits for the solver), so a member needs ``np`` cores. A LocalCluster gets
``cores // np`` single-threaded workers, and worker k's members are pinned to cores
``k*np … k*np + np - 1`` (the core's TBB threads follow the affinity mask), so ranks and
threads never oversubscribe the machine.

Usage::

    from coupler.study.runner import run_study
    report = run_study(Path("mystudy"), np=1)              # LocalCluster on this machine
    report = run_study(Path("mystudy"), scheduler="tcp://head:8786")
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from coupler.study.dictionary import StudyError
from coupler.study.hosts import hostfile_env
from coupler.study.members import (
    MEMBERS_DIR,
    Member,
    is_complete,
    prepare_members,
    stages_done,
    stages_total,
)
from coupler.study.project import check_ranks, write_json

log = logging.getLogger("snowdrift")

MEMBER_LOG = "log.snowdrift"
STATUS_FILE = "status.json"
TAIL_LINES = 30


@dataclass
class StudyReport:
    skipped: list[str] = field(default_factory=list)  # complete before this run
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # name -> reason and log tail
    seconds: dict[str, float] = field(default_factory=dict)  # wall time of each member run
    wall: float = 0.0
    workers: int = 0


def machine_cores() -> list[int]:
    """The CPUs this process may use (its affinity mask, as cgroups and Slurm set it)."""
    return sorted(os.sched_getaffinity(0))


def local_workers(np: int, workers: int | None, cores: int) -> int:
    """Workers of a LocalCluster whose members (np cores each) fit the machine."""
    per_member = min(np, cores)
    fit = max(1, cores // per_member)
    if workers is None:
        return fit
    if workers < 1:
        raise StudyError(f"--workers {workers}: need at least one worker")
    if workers * per_member > cores:
        raise StudyError(
            f"--workers {workers} with --np {np} needs {workers * per_member} cores, this "
            f"machine has {cores}: that would oversubscribe them. Use --workers {fit} or less"
        )
    return workers


def _tail(path: Path, lines: int = TAIL_LINES) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def run_member(
    case: str, np: int, env: dict[str, str], slots: dict[str, list[int]] | None
) -> dict[str, Any]:
    """Dask task: ``snowdrift run CASE --resume --np N`` with its output in log.snowdrift.

    Never raises for a failing member: the result says what failed and shows the log tail.
    """
    path = Path(case)
    log_path = path / MEMBER_LOG
    start = time.perf_counter()
    result: dict[str, Any] = {"case": case, "ok": False, "log": str(log_path)}
    if slots is not None:
        from distributed import get_worker

        cpus = slots.get(str(get_worker().name))
        if cpus:  # this thread's mask is inherited by the member and its ranks
            os.sched_setaffinity(0, cpus)
    cmd = [sys.executable, "-m", "coupler.study.member_run", str(path), "--np", str(np)]
    with open(log_path, "a") as out:
        out.write(f"// {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(cmd)}\n")
        out.flush()
        proc = subprocess.Popen(
            cmd,
            stdout=out,
            stderr=subprocess.STDOUT,
            env={**os.environ, **env, "PYTHONUNBUFFERED": "1"},
        )
        try:
            code = proc.wait()
        finally:
            if proc.poll() is None:  # the worker is being torn down: OpenFOAM dies with it
                proc.kill()
                proc.wait()
    result.update(ok=code == 0, returncode=code, seconds=time.perf_counter() - start)
    if code != 0:
        result["reason"] = f"the member's run exited with code {code}"
        result["tail"] = _tail(log_path)
    return result


def _client(scheduler: str | None, workers: int):  # noqa: ANN202 (a dask Client)
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)  # its INFO lines are noise here
    if scheduler is not None:
        return Client(scheduler), None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # any free port: never clash with a dashboard already running
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def run_study(
    study_dir: Path,
    np: int = 1,
    hosts: Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    show_progress: bool = True,
) -> StudyReport:
    """Run every member that is not complete yet; the rest are skipped.

    ``np`` CFD ranks per member (``hosts``: an Open MPI hostfile for them); ``scheduler`` the
    address of a running Dask scheduler (default: a LocalCluster sized to the machine).
    """
    from distributed import wait

    if np < 1:
        raise StudyError(f"--np {np}: need at least one MPI rank")
    env = hostfile_env(hosts, np) if hosts is not None else {}
    if not env:
        check_ranks(np)  # more ranks than cores only with a hostfile, as `snowdrift run`
    if scheduler is not None and workers is not None:
        raise StudyError(
            "--workers sizes the LocalCluster; with --scheduler the cluster's own workers run "
            "the members. Drop one of the two"
        )
    study_dir = Path(study_dir)
    members = prepare_members(study_dir)
    report = StudyReport()
    todo: list[Member] = []
    for member in members:
        if is_complete(member):
            report.skipped.append(member.name)
        else:
            todo.append(member)
    if report.skipped:
        log.info("%d of %d members already complete, skipped", len(report.skipped), len(members))
    total = {m.name: stages_total(m) for m in members}
    status_path = study_dir / MEMBERS_DIR / STATUS_FILE
    earlier = json.loads(status_path.read_text()) if status_path.is_file() else {}
    # Complete members keep what the run that completed them recorded (its time).
    status: dict[str, dict[str, Any]] = {
        m: earlier[m] if earlier.get(m, {}).get("status") == "complete" else {"status": "complete"}
        for m in report.skipped
    }
    if not todo:
        write_json(status_path, status)
        return report

    cores = machine_cores()
    slots = None
    if scheduler is None:
        report.workers = local_workers(np, workers, len(cores))
        per = min(np, len(cores))
        if hosts is None:  # with a hostfile mpirun places the ranks itself
            slots = {str(k): cores[k * per : (k + 1) * per] for k in range(report.workers)}
    start = time.perf_counter()
    client, cluster = _client(scheduler, report.workers)
    try:
        if scheduler is not None:
            report.workers = len(client.scheduler_info()["workers"])
        log.info("running %d member(s) on %d Dask worker(s)", len(todo), report.workers)
        futures = {
            client.submit(
                run_member,
                str(m.path.resolve()),
                np,
                env,
                slots,
                key=f"member-{m.name}",
                pure=False,
            ): m
            for m in todo
        }
        pending = set(futures)
        with tqdm(
            total=sum(total.values()),
            initial=sum(stages_done(m) for m in members),
            unit="stage",
            desc=f"study {study_dir.name}",
            disable=not show_progress,
        ) as bar:
            while pending:
                try:
                    finished, pending = wait(pending, timeout=2.0, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    finished = set()
                for future in finished:
                    member = futures[future]
                    try:
                        result = future.result()
                    except Exception as error:  # the worker itself died
                        result = {"ok": False, "reason": f"{type(error).__name__}: {error}"}
                    _record(report, status, member, result)
                bar.n = sum(min(stages_done(m), total[m.name]) for m in members)
                bar.set_postfix_str(
                    f"{len(report.done) + len(report.skipped)}/{len(members)} members"
                    + (f", {len(report.failed)} failed" if report.failed else "")
                )
                bar.refresh()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    report.wall = time.perf_counter() - start
    write_json(status_path, status)
    return report


def _record(
    report: StudyReport, status: dict[str, Any], member: Member, result: dict[str, Any]
) -> None:
    seconds = float(result.get("seconds", 0.0))
    report.seconds[member.name] = seconds
    if result.get("ok") and is_complete(member):
        report.done.append(member.name)
        status[member.name] = {"status": "complete", "seconds": round(seconds, 2)}
        log.info("member %s complete (%.0f s)", member.name, seconds)
        return
    reason = result.get("reason", "the run ended before its last stage")
    log_path = member.path / MEMBER_LOG
    message = f"{reason}\nlog: {log_path}"
    if result.get("tail"):
        message += f"\n--- last {TAIL_LINES} lines ---\n{result['tail']}"
    report.failed[member.name] = message
    status[member.name] = {"status": "failed", "reason": reason, "log": str(log_path)}
    log.error("member %s failed: %s", member.name, message)
