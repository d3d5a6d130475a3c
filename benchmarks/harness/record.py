"""One finished benchmark run: its settings, stats.json, the last depth raster, timings."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

PHASES = ("mesh", "cfd", "sample", "core", "write")


@dataclass
class Run:
    """One finished run: its settings, stats.json, the last stage's depth raster, timings."""

    scene: str
    overrides: dict[str, Any]
    stats: dict[str, Any]
    wall: float
    peak_rss_mib: float
    child_peak_rss_mib: float
    depth: np.ndarray  # (nx, ny) of the last stage's depth.vti
    origin: tuple[float, float]
    spacing: float
    load: tuple[float, float, float]
    snowfall_depth: float = 0.0  # snowfall.depth of the case [m]
    source_xy: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # x0, y0, x1, y1
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def stages(self) -> list[dict]:
        return self.stats["stages"]

    def phase_seconds(self) -> dict[str, float]:
        return {k: float(sum(s["seconds"][k] for s in self.stages)) for k in PHASES}

    @property
    def seconds(self) -> float:
        """Work seconds of the run: the sum of every stage's phases (what stats.json reports)."""
        return float(sum(self.phase_seconds().values()))

    @property
    def voxels(self) -> int:
        return int(self.stages[-1]["voxels"])

    @property
    def cells(self) -> int:
        return int(max(s["cells"] for s in self.stages))

    @property
    def packages(self) -> int:
        return int(sum(s["packages"] for s in self.stages))

    def volume(self, key: str) -> float:
        return float(sum(s["volume"][key] for s in self.stages))

    def volume_error(self) -> float:
        """|levelSet − (deposited − eroded)| / emitted: does the measured snow close the books."""
        gained = self.volume("deposited") - self.volume("eroded")
        return abs(self.volume("levelSet") - gained) / max(self.volume("emitted"), 1e-300)

    def summary(self) -> dict[str, Any]:
        """What goes into the JSON for this run (no raster)."""
        return {
            "scene": self.scene,
            "overrides": self.overrides,
            "seconds": round(self.seconds, 3),
            "phaseSeconds": {k: round(v, 3) for k, v in self.phase_seconds().items()},
            "wall": round(self.wall, 3),
            "voxels": self.voxels,
            "cells": self.cells,
            "packages": self.packages,
            "collisions": int(sum(s["collisions"] for s in self.stages)),
            "updates": int(sum(s["updates"] for s in self.stages)),
            "remeshed": int(sum(bool(s["remeshed"]) for s in self.stages)),
            "windReasons": [s["windReason"] for s in self.stages],
            "emitted": self.volume("emitted"),
            "deposited": self.volume("deposited"),
            "levelSet": self.volume("levelSet"),
            "left": self.volume("left"),
            "discarded": self.volume("discarded"),
            "volumeError": self.volume_error(),
            "discardedShare": self.volume("discarded") / max(self.volume("emitted"), 1e-300),
            "maxSlopeDeg": float(max(s["maxSlopeDeg"] for s in self.stages)),
            "slopeBoundDeg": float(90.0 - self.stages[0]["thetaAORDeg"]),
            "peakRssMiB": round(self.peak_rss_mib, 1),
            "childPeakRssMiB": round(self.child_peak_rss_mib, 1),
            "meanDepth": float(self.depth.mean()),
            "loadAverage": list(self.load),
            **self.extra,
        }


def read_depth(vti: Path) -> tuple[np.ndarray, tuple[float, float], float]:
    """depth.vti as an (nx, ny) array, its (x, y) origin and spacing."""
    import pyvista as pv

    image = pv.read(vti)
    nx, ny, _ = image.dimensions
    depth = np.asarray(image.point_data["depth"], dtype=np.float64).reshape((nx, ny), order="F")
    return depth, (float(image.origin[0]), float(image.origin[1])), float(image.spacing[0])
