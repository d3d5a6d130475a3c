"""Transient wind for snowflake animations: pisoFoam on the final snow surface, one field a frame.

The thesis (§3.2.2, §4.4) advects snowflakes in a dynamic wind so they swirl behind buildings.
Here the final snow surface is meshed with snappyHexMesh exactly as a stage is (same
background box, dictionaries and checks: :meth:`coupler.wind.case.WindCase.mesh`), the last
stage's steady wind is mapped on as the initial field, and pisoFoam runs with a time step that
divides the frame interval, writing once per frame (``writeControl adjustableRunTime``,
``writeInterval 1/fps``). The solver runs in the background while :meth:`TransientWind.frames`
samples each written time onto the flakes' Cartesian grid and deletes it, so disk and memory
stay flat in the number of frames.

Usage::

    tw = TransientWind(case_dir, props.wind, np=1)
    info = tw.prepare(surface_stl, scene_lo, scene_hi, frames=300, fps=30.0)
    for sampled in tw.frames(origin, spacing, shape):   # one SampledWind per frame, in order
        ...
"""

from __future__ import annotations

import math
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from foamlib import FoamFile

from coupler.case.layout import FLAKES_DIR, time_dirs
from coupler.config import Wind
from coupler.wind.case import WindCase
from coupler.wind.foam_run import DivergenceWatch, FoamError, run_app
from coupler.wind.sample import SampledWind, sample_wind
from coupler.wind.solve import courant_delta_t

WORK_DIR = f"{FLAKES_DIR}/wind"


@dataclass
class TransientInfo:
    """What :meth:`TransientWind.prepare` set up."""

    cells: int
    delta_t: float  # [s], divides 1/fps
    steps_per_frame: int
    spinup_frames: int  # frames of flow computed before the first animation frame
    warm_start: str | None  # case-root time mapped on as the initial field (None: log law)
    seconds_mesh: float
    work: Path


class _Stop:
    """A run_app watch: divergence checks, plus a stop request from the consumer."""

    def __init__(self, divergence: DivergenceWatch) -> None:
        self.divergence = divergence
        self.requested = False

    def __call__(self, line: str) -> str | None:
        if self.requested:
            return "stopped by snowdrift flakes"
        return self.divergence(line)


class TransientWind:
    """pisoFoam on a snow surface in ``CASE/flakes/wind``, streamed frame by frame."""

    def __init__(self, case_dir: Path, wind: Wind, np: int = 1) -> None:
        if not wind.enabled:
            raise ValueError("TransientWind needs a wind (solver not 'none', speed > 0)")
        self.case_dir = Path(case_dir)
        self.wind = replace(wind, solver="pisoFoam")
        self.np = int(np)
        self.case = WindCase(self.case_dir, self.wind, np=self.np)
        self.work = self.case_dir / WORK_DIR
        self.info: TransientInfo | None = None
        self.seconds_cfd = 0.0
        self._frames = 0
        self._fps = 0.0

    def prepare(
        self,
        surface_stl: Path,
        scene_lo: tuple[float, float, float],
        scene_hi: tuple[float, float, float],
        frames: int,
        fps: float,
        spinup: float = 0.0,
    ) -> TransientInfo:
        """Background box (as the stage loop sized it), snappyHexMesh, initial fields, controlDict.

        ``scene_lo``/``scene_hi`` must be the bounds the stage loop used (the solids'), so
        the background mesh matches the stages' and their last wind maps on consistently.
        Raises FoamError naming the failed step.
        """
        if frames < 1 or not fps > 0:
            raise ValueError("frames must be >= 1 and fps > 0")
        wc = self.case
        published = wc.published_times() if (self.case_dir / "constant").is_dir() else []
        wc.prepare(scene_lo, scene_hi)
        t0 = time.perf_counter()
        work = self.work
        report, _ = wc.mesh(surface_stl, work, parallel=False)
        seconds_mesh = time.perf_counter() - t0

        warm = str(published[-1]) if published else None
        wc.initial_fields(work, warm)
        # Cell centres once (the mesh is static): every frame's time gets a link to them.
        run_app(work, "postProcess", ["-func", "writeCellCentres", "-time", "0"])
        for name in ("Cx", "Cy", "Cz"):
            (work / "0" / name).unlink(missing_ok=True)

        # Courant ~0.5 on the finest cells at 1.5 Uref, rounded down to divide the frame.
        dt_courant = wc.delta_t or courant_delta_t(self.wind)
        per_frame = max(1, math.ceil(1.0 / (fps * dt_courant)))
        delta_t = 1.0 / (fps * per_frame)
        spin = max(0, round(spinup * fps))
        _write_frame_controls(work, delta_t, (spin + frames) / fps, fps)
        if self.np > 1:
            run_app(work, "decomposePar", ["-force"])
        self._frames, self._fps = frames, fps
        self.info = TransientInfo(
            cells=report.cells,
            delta_t=delta_t,
            steps_per_frame=per_frame,
            spinup_frames=spin,
            warm_start=warm,
            seconds_mesh=seconds_mesh,
            work=work,
        )
        return self.info

    def _times(self) -> dict[float, Path]:
        root = self.work / "processor0" if self.np > 1 else self.work
        if not root.is_dir():
            return {}
        return {float(path.name): path for path in time_dirs(root) if float(path.name) > 0}

    def frames(
        self,
        origin: tuple[float, float, float],
        spacing: float,
        shape: tuple[int, int, int],
    ) -> Iterator[SampledWind]:
        """Run pisoFoam in the background; yield the wind of each frame on the grid, in order.

        Frame k is the field at time (spinup + k + 1)/fps. A consumed time is deleted.
        Closing the iterator early stops the solver. Raises FoamError if the solver fails.
        """
        if self.info is None:
            raise RuntimeError("TransientWind.frames: call prepare() first")
        watch = _Stop(DivergenceWatch(u_limit=50.0 * max(self.wind.speed, 1.0)))
        error: list[BaseException] = []

        def solve() -> None:
            try:
                run_app(self.work, "pisoFoam", np=self.np, watch=watch)
            except BaseException as e:  # re-raised in the consumer
                error.append(e)

        t_start = time.perf_counter()
        thread = threading.Thread(target=solve, name="pisoFoam", daemon=True)
        thread.start()
        tolerance = 0.25 / self._fps
        try:
            for k in range(self._frames):
                target = (self.info.spinup_frames + k + 1) / self._fps
                path = _wait_for(self._times, self.work, target, tolerance, thread, error)
                sampled = _take_frame(self.work, path.name, self.np, origin, spacing, shape)
                # Earlier (spin-up) times are not needed either.
                for t, p in self._times().items():
                    if t < target - tolerance:
                        shutil.rmtree(p, ignore_errors=True)
                yield sampled
        finally:
            if thread.is_alive():
                watch.requested = True
                thread.join(timeout=30)
            self.seconds_cfd = time.perf_counter() - t_start


def _write_frame_controls(work: Path, delta_t: float, end_time: float, fps: float) -> None:
    """controlDict of the transient run: fixed steps, one written time per frame."""
    control = FoamFile(work / "system" / "controlDict")
    with control:
        control["application"] = "pisoFoam"
        control["startTime"] = 0
        control["deltaT"] = delta_t
        control["endTime"] = end_time
        control["writeControl"] = "adjustableRunTime"
        control["writeInterval"] = 1.0 / fps
        control["timePrecision"] = 10


def _take_frame(
    work: Path,
    name: str,
    np: int,
    origin: tuple[float, float, float],
    spacing: float,
    shape: tuple[int, int, int],
) -> SampledWind:
    """Sample the written time ``name`` onto the grid, then delete it (and its pieces)."""
    if np > 1:
        run_app(work, "reconstructPar", ["-time", name], log_name="log.reconstructPar.frame")
        for proc in work.glob("processor*"):
            shutil.rmtree(proc / name, ignore_errors=True)
    frame_dir = work / name
    c = frame_dir / "C"
    if not c.exists():
        shutil.copy2(work / "0" / "C", c)
    sampled = sample_wind(work, name, origin, spacing, shape)
    shutil.rmtree(frame_dir, ignore_errors=True)
    return sampled


def _wait_for(
    times_of: Callable[[], dict[float, Path]],
    work: Path,
    target: float,
    tolerance: float,
    thread: threading.Thread,
    error: list[BaseException],
) -> Path:
    """The time written at ``target``, once complete (a later one exists or the run ended)."""
    while True:
        done = not thread.is_alive()
        times = times_of()
        match = [t for t in times if abs(t - target) <= tolerance]
        if match and (done or any(t > match[0] + tolerance for t in times)):
            return times[match[0]]
        if done:
            if error:
                raise error[0]
            raise FoamError(
                "pisoFoam", work, f"ended without writing time {target:g} s", work / "log.pisoFoam"
            )
        time.sleep(0.05)
