"""Run OpenFOAM applications and read their logs: the project's own RunFunctions.

Debian's OpenFOAM v1912 ships no ``bin/tools/RunFunctions``, so this module does what
``runApplication`` / ``runParallel`` do in the tutorials: source the environment once, run
an application in a case with its output kept in ``log.<app>``, and fail loudly. Every
failure is a :class:`FoamError` naming the step, the case, the log and the log's tail.

Usage::

    from coupler.wind.foam_run import run_app, check_mesh, DivergenceWatch

    run_app(case, "blockMesh")                                # -> case/log.blockMesh
    run_app(case, "snappyHexMesh", ["-overwrite"], np=2)      # mpirun -np 2 ... -parallel
    run_app(case, "simpleFoam", watch=DivergenceWatch(u_limit=250.0))
    report = check_mesh(case)                                 # raises on a broken mesh
    summary = solver_summary(case / "log.simpleFoam")
"""

from __future__ import annotations

import errno
import functools
import io
import math
import os
import re
import signal
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

FOAM_BASHRC = Path(os.environ.get("SNOWDRIFT_FOAM_BASHRC", "/usr/share/openfoam/etc/bashrc"))
TAIL_LINES = 30

# A watch sees every output line of a running application; a returned string is the reason
# to stop it (e.g. divergence), None means carry on.
Watch = Callable[[str], "str | None"]


class FoamError(RuntimeError):
    """An OpenFOAM step failed. The message names the step, case and log and shows its tail.

    Attributes ``step``, ``case``, ``reason`` and ``log`` (``None`` when no application ran)
    let callers react without parsing the message.
    """

    def __init__(self, step: str, case: Path, reason: str, log: Path | None = None) -> None:
        self.step = step
        self.case = Path(case)
        self.reason = reason
        self.log = Path(log) if log is not None else None
        message = f"{step} failed in {self.case}: {reason}"
        if self.log is not None:
            message += f"\nlog: {self.log}\n--- last {TAIL_LINES} lines ---\n{log_tail(self.log)}"
        super().__init__(message)


def log_tail(log: Path, lines: int = TAIL_LINES) -> str:
    """The last ``lines`` lines of a log file ('' when it does not exist)."""
    try:
        text = Path(log).read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.splitlines()[-lines:])


@functools.cache
def foam_env() -> dict[str, str]:
    """The environment after sourcing OpenFOAM's bashrc (computed once per process).

    Raises FoamError when the bashrc is missing or does not set up OpenFOAM.
    """
    if not FOAM_BASHRC.is_file():
        raise FoamError(
            "OpenFOAM environment",
            Path.cwd(),
            f"{FOAM_BASHRC} not found: install Debian's 'openfoam' package or set "
            "SNOWDRIFT_FOAM_BASHRC to your OpenFOAM etc/bashrc",
        )
    # The Debian bashrc complains about missing helper scripts on stderr; harmless.
    out = subprocess.run(
        ["bash", "-c", f'. "{FOAM_BASHRC}" >/dev/null 2>&1; env -0'],
        capture_output=True,
        check=True,
    ).stdout
    env = dict(
        item.split("=", 1) for item in out.decode(errors="replace").split("\0") if "=" in item
    )
    if "WM_PROJECT_DIR" not in env:
        raise FoamError("OpenFOAM environment", Path.cwd(), f"sourcing {FOAM_BASHRC} set nothing")
    return env


def mpirun_prefix(np: int) -> list[str]:
    """``mpirun -np N`` with the flags this machine needs (root, fewer cores than ranks)."""
    cmd = ["mpirun"]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    if np > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    return [*cmd, "-np", str(np)]


def _die_with_parent(parent: int) -> None:
    """In the child before exec: the kernel sends it SIGKILL when snowdrift dies. Its own
    session keeps it out of snowdrift's process group, so without this a killed run would
    leave a solver writing into the case while the next run resumes."""
    import ctypes

    pr_set_pdeathsig = 1
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent already died before prctl took effect
        os._exit(1)


def _write_all(out: io.RawIOBase, text: str) -> None:
    """Write all of ``text``: a short write (a disk filling up) is retried, so the error
    (ENOSPC) is raised rather than the log's tail silently lost."""
    data = memoryview(text.encode())
    while data:
        written = out.write(data)
        if not written:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), getattr(out, "name", None))
        data = data[written:]


def disk_error(error: OSError) -> str:
    """``error``'s reason, with what to do when it is a full or read-only filesystem."""
    reason = error.strerror or str(error)
    if error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS):
        reason += (
            "; outputs of completed stages are intact: free space (or make the filesystem "
            "writable) and continue with `snowdrift run CASE --resume`"
        )
    return reason


def fatal_message(text: str) -> str | None:
    """The first ``FOAM FATAL`` block of a log, condensed to one line, or None."""
    start = text.find("FOAM FATAL")
    if start < 0:
        return None
    block = text[start:].split("\n\n\n")[0].split("\nFOAM exiting")[0]
    lines = [line.strip() for line in block.splitlines() if line.strip()]
    return " ".join(lines[:8])[:600]


def run_app(
    case: Path,
    app: str,
    args: Sequence[str] = (),
    *,
    np: int = 1,
    log_name: str | None = None,
    watch: Watch | None = None,
    step: str | None = None,
) -> Path:
    """Run ``app`` in ``case``, keep its output in ``case/log.<app>``, return the log path.

    ``np > 1`` runs it under ``mpirun -np N`` with ``-parallel`` (the case must be
    decomposed). ``log_name`` overrides the log's name (for repeated runs of one app).
    ``watch`` sees every output line; when it returns a reason the run is stopped at once.
    Raises FoamError on a non-zero exit, a ``FOAM FATAL`` message or a watch's reason.
    """
    case = Path(case)
    step = step or app
    log = case / (log_name or f"log.{app}")
    cmd = [*mpirun_prefix(np), app, *args, "-parallel"] if np > 1 else [app, *args]
    stopped: str | None = None
    # Unbuffered: a write that fails (a full disk) fails at once, not at a later flush.
    with open(log, "wb", buffering=0) as out:
        _write_all(out, f"// {' '.join(cmd)}\n")
        # Own session: a watch can stop mpirun and all its ranks with one killpg.
        proc = subprocess.Popen(
            cmd,
            cwd=case,
            env={**foam_env(), "PWD": str(case.resolve())},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            errors="replace",
            start_new_session=True,
            preexec_fn=functools.partial(_die_with_parent, os.getpid()),
        )
        assert proc.stdout is not None
        try:
            for line in proc.stdout:
                _write_all(out, line)
                if watch is not None and stopped is None:
                    stopped = watch(line)
                    if stopped is not None:
                        _write_all(out, f"// snowdrift: stopped: {stopped}\n")
                        os.killpg(proc.pid, signal.SIGTERM)
        except OSError as error:  # the log itself cannot be written: stop the application
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait()
            raise FoamError(step, case, f"writing {log.name}: {disk_error(error)}", log) from None
        code = proc.wait()
    if stopped is not None:
        raise FoamError(step, case, stopped, log)
    text = log.read_text(errors="replace")
    fatal = fatal_message(text)
    if fatal is not None:
        raise FoamError(step, case, fatal + full_disk_note(case), log)
    # Every log names sigFpe in its header; only a trapped exception prints the handler.
    if "sigFpe::sigHandler" in text:
        reason = "floating point exception (the run diverged)"
        courant = [line for line in text.splitlines() if line.startswith("Courant Number")]
        if courant:
            reason += f"; last {courant[-1].strip()} (is deltaT too large?)"
        raise FoamError(step, case, reason, log)
    if code != 0:
        raise FoamError(step, case, f"{app} exited with code {code}{full_disk_note(case)}", log)
    return log


FULL_DISK_BYTES = 1 << 20  # less free than this after a failed write: the disk is full


def full_disk_note(case: Path) -> str:
    """Why an application failed when it is the filesystem's fault: OpenFOAM reports a failed
    write as an IOstream error naming the file, not the errno. '' when there is room."""
    try:
        fs = os.statvfs(case)
    except OSError:
        return ""
    if fs.f_flag & os.ST_RDONLY:
        cause = OSError(errno.EROFS, os.strerror(errno.EROFS))
    elif fs.f_bavail * fs.f_frsize < FULL_DISK_BYTES:
        cause = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    else:
        return ""
    free = fs.f_bavail * fs.f_frsize // 1024
    return f" [the filesystem of {case} has {free} kB free: {disk_error(cause)}]"


_NUMBER = r"([-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|nan|inf|-nan))"
_RESIDUAL = re.compile(rf"Solving for (\w+), Initial residual = {_NUMBER}, Final residual = ")
_UMAX = re.compile(rf"min/max\(mag\(U\)\) = {_NUMBER} {_NUMBER}")
_CONTINUITY = re.compile(rf"time step continuity errors : sum local = {_NUMBER}")


@dataclass
class DivergenceWatch:
    """Stop a solver whose fields blow up: NaN/Inf anywhere, an initial residual above
    ``residual_limit``, ``max|U|`` (from the fieldMinMax function object) above ``u_limit``
    or a continuity error above ``continuity_limit``. A watch for :func:`run_app`."""

    u_limit: float
    residual_limit: float = 1e3
    continuity_limit: float = 1e2

    def __call__(self, line: str) -> str | None:
        if (m := _RESIDUAL.search(line)) is not None:
            value = float(m.group(2))
            if not math.isfinite(value) or value > self.residual_limit:
                return f"diverged: {m.group(1)} initial residual {m.group(2)}"
        elif (m := _UMAX.search(line)) is not None:
            value = float(m.group(2))
            if not math.isfinite(value) or value > self.u_limit:
                return f"diverged: max|U| = {m.group(2)} m/s exceeds {self.u_limit:g} m/s"
        elif (m := _CONTINUITY.search(line)) is not None:
            value = float(m.group(1))
            if not math.isfinite(value) or value > self.continuity_limit:
                return f"diverged: continuity error {m.group(1)}"
        return None


@dataclass
class SolverSummary:
    """What a solver log says: time steps run, SIMPLE convergence, last initial residuals."""

    iterations: int
    converged: bool
    residuals: dict[str, float] = field(default_factory=dict)


def solver_summary(log: Path) -> SolverSummary:
    """Parse a simpleFoam/pisoFoam log (see :class:`SolverSummary`)."""
    iterations = 0
    residuals: dict[str, float] = {}
    current: dict[str, float] = {}
    converged = False
    for line in Path(log).read_text(errors="replace").splitlines():
        if line.startswith("Time = "):
            iterations += 1
            residuals.update(current)
            current = {}
        elif (m := _RESIDUAL.search(line)) is not None:
            # First solve of a field in a time step carries its initial residual.
            current.setdefault(m.group(1), float(m.group(2)))
        elif "solution converged in" in line:
            converged = True
    residuals.update(current)
    return SolverSummary(iterations, converged, residuals)


# checkMesh findings that make a mesh unusable; anything else it flags is a warning.
_HARD_MESH_ERRORS = (
    "***Zero or negative cell volume",
    "***Error in face pyramids",
    "***Open cells",
    "***Faces with incorrect orientation",
    "***Boundary openness",
    "***Negative face area",
    "***Incorrect cell",
)


@dataclass
class MeshReport:
    """checkMesh's verdict: cell count and the ``***`` lines it printed."""

    cells: int
    errors: list[str]
    warnings: list[str]
    log: Path


def check_mesh(case: Path, args: Sequence[str] = ("-meshQuality",)) -> MeshReport:
    """Run checkMesh (against system/meshQualityDict) and raise FoamError on a broken mesh.

    checkMesh exits 0 whatever it finds, so its report is parsed: zero or negative volumes,
    bad face pyramids, open cells or wrong orientation are errors; high aspect ratio,
    skewness or non-orthogonality are returned as warnings.
    """
    case = Path(case)
    log = run_app(case, "checkMesh", list(args))
    text = log.read_text(errors="replace")
    m = re.search(r"^\s+cells:\s+(\d+)", text, re.MULTILINE)
    cells = int(m.group(1)) if m else 0
    flagged = [line.strip() for line in text.splitlines() if "***" in line]
    errors = [f for f in flagged if any(f.startswith(h) for h in _HARD_MESH_ERRORS)]
    warnings = [f for f in flagged if f not in errors]
    if cells == 0:
        raise FoamError("checkMesh", case, "the mesh has no cells", log)
    if errors:
        raise FoamError("checkMesh", case, "; ".join(errors), log)
    return MeshReport(cells, errors, warnings, log)
