"""Adaptive stage length: a stage's snow falls in pieces that each move the surface by at most
``snowfall.maxStageChange`` CFD surface cells (``wind.cellSize / 2^surfaceLevel[0]``).

Before each piece the planner predicts the surface change of the snow still to fall in the
stage as ``ratio × d × left``: d = ``snowfall.depth / stages``, the stage's fresh depth over
the source, ``left`` the share of the stage not yet fallen, and ``ratio`` the largest column
depth change per fresh depth measured on the last piece (at least 1: uniform snowfall), the
change averaged over tiles of a CFD surface cell (:func:`surface_change`). The
remainder is cut into as many equal pieces as keep that prediction under the limit, and the
next piece is one of them; after it the ratio is measured again, so a drift that concentrates
the snow shortens the following pieces. The ratio carries over to the next stage.

Each piece emits its share of the stage's volume (and erodes for its share of the stage's
time) with its own random streams (:func:`piece_stream`; piece 0 has the stage's own, so an
unsplit stage is what it was without splitting), and may re-solve the wind
(:mod:`coupler.loop.reuse`). The pieces live in memory: the stage's folder ``stage_NNNN`` and
its ``stats.json`` entry are written once, after the last piece, with the pieces listed in
the record (:class:`coupler.loop.record.PieceRecord`). A run interrupted between pieces
resumes from the stage's start, which replays the same pieces. A piece that re-solves the
wind snows in that wind and leaves it as the stage's; the next stage compares its surface with
the one that solve meshed (:func:`coupler.loop.wind.solved_surface`), after a resume too.

Usage::

    planner = PiecePlanner.from_props(props)
    fraction = planner.next_fraction(left=1.0)
    ...                                               # run the piece
    planner.measured(change, fraction)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coupler.config import SnowProperties

MAX_PIECES = 64  # per stage: beyond this the limit is out of reach of the stage length
STREAM_SHIFT = 32  # piece p of stage s draws from the core's streams of stage s + p·2^32


def piece_stream(stage: int, piece: int) -> int:
    """The core's random-stream index of a piece (``StageParams.stage``)."""
    return int(stage) + (int(piece) << STREAM_SHIFT)


def surface_change(before: np.ndarray, after: np.ndarray, tile: int) -> float:
    """The largest change of the column depth [m] between two (ny, nx) depth rasters, each
    change averaged over ``tile`` × ``tile`` nodes first: the CFD sees the surface at its cell's
    scale, not a single package's bump."""
    change = np.abs(np.asarray(after, dtype=float) - np.asarray(before, dtype=float))
    if change.size == 0:
        return 0.0
    n = max(int(tile), 1)
    rows = np.add.reduceat(change, np.arange(0, change.shape[0], n), axis=0)
    sums = np.add.reduceat(rows, np.arange(0, change.shape[1], n), axis=1)
    counts = np.add.reduceat(
        np.add.reduceat(np.ones_like(change), np.arange(0, change.shape[0], n), axis=0),
        np.arange(0, change.shape[1], n),
        axis=1,
    )
    return float(np.max(sums / counts))


@dataclass
class PiecePlanner:
    """How long the next piece of a stage is (see the module docstring)."""

    limit: float  # [m] maxStageChange × the CFD surface cell; 0: stages are never split
    stage_depth: float  # [m] fresh depth of a stage over the source
    ratio: float = 1.0  # surface change per fresh depth, last measured

    @classmethod
    def from_props(cls, props: SnowProperties) -> PiecePlanner:
        fall = props.snowfall
        limit = fall.max_stage_change * props.wind.surface_cell_size
        return cls(limit=limit, stage_depth=fall.depth / fall.stages)

    @property
    def enabled(self) -> bool:
        return self.limit > 0.0

    def pieces_left(self, left: float) -> int:
        """Equal pieces for the share ``left`` of the stage still to fall."""
        if not self.enabled:
            return 1
        predicted = self.ratio * self.stage_depth * left
        return int(min(max(1, math.ceil(predicted / self.limit - 1e-9)), MAX_PIECES))

    def next_fraction(self, left: float) -> float:
        """Share of the stage the next piece takes (all of ``left`` for the last piece)."""
        return left / self.pieces_left(left)

    def measured(self, change: float, fraction: float) -> None:
        """After a piece of ``fraction`` of the stage that changed the surface by ``change``."""
        fresh = self.stage_depth * fraction
        self.ratio = max(1.0, change / fresh) if fresh > 0.0 else 1.0
