"""Checks of snowProperties values: each takes (value, key path) and returns the checked value.

A check also describes itself (``kind``, ``range``) for the key table of the docs, so the
range a user reads is the range that is enforced. Every failure is a
:class:`SnowPropertiesError` naming the file, the key path and how to fix it.

Usage::

    Real(0.0, 100.0)(7.5, "wind.speed")      # 7.5
    Real(0.0, lo_open=True).range            # "> 0"
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from coupler.case.layout import PROPERTIES_FILE

Vector = tuple[float, float, float]


class SnowPropertiesError(ValueError):
    """A snowProperties entry (or a file it names) is wrong; the message says how to fix it."""


def fail(path: str, reason: str, fix: str) -> SnowPropertiesError:
    return SnowPropertiesError(f"{PROPERTIES_FILE}: {path}: {reason}. {fix}")


def _number(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(path, f"expected a number, got {value!r}", "Write a plain number, e.g. 0.5")
    if not math.isfinite(value):
        raise fail(path, f"expected a finite number, got {value!r}", "Write a finite number")
    return float(value)


@dataclass(frozen=True)
class Real:
    """A finite number in [lo, hi] (``lo_open``: lo excluded); None is unbounded."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    kind = "number"

    @property
    def range(self) -> str:
        lo_txt = "" if self.lo is None else f"{'>' if self.lo_open else '≥'} {self.lo:g}"
        hi_txt = "" if self.hi is None else f"≤ {self.hi:g}"
        return " and ".join(t for t in (lo_txt, hi_txt) if t)

    def __call__(self, value: Any, path: str) -> float:
        x = _number(value, path)
        below = self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo)
        above = self.hi is not None and x > self.hi
        if below or above:
            raise fail(path, f"{x:g} is out of range", f"Use a value {self.range}")
        return x


@dataclass(frozen=True)
class Integer:
    """A whole number in [lo, hi] (hi None: unbounded)."""

    lo: int = 0
    hi: int | None = None
    kind = "integer"

    @property
    def range(self) -> str:
        return f"≥ {self.lo}" if self.hi is None else f"in [{self.lo}, {self.hi}]"

    def __call__(self, value: Any, path: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
            raise fail(path, f"expected an integer, got {value!r}", "Write a whole number")
        if value < self.lo or (self.hi is not None and value > self.hi):
            raise fail(path, f"{value} is out of range", f"Use an integer {self.range}")
        return int(value)


@dataclass(frozen=True)
class Switch:
    kind = "switch"
    range = "on | off"

    def __call__(self, value: Any, path: str) -> bool:
        if not isinstance(value, bool):
            raise fail(
                path, f"expected a switch, got {value!r}", "Write on/off (or yes/no, true/false)"
            )
        return value


@dataclass(frozen=True)
class Choice:
    options: tuple[str, ...]
    kind = "word"

    @property
    def range(self) -> str:
        return " | ".join(self.options)

    def __call__(self, value: Any, path: str) -> str:
        if value not in self.options:
            raise fail(
                path, f"{value!r} is not one of {', '.join(self.options)}", "Pick one of those"
            )
        return str(value)


@dataclass(frozen=True)
class VectorOf3:
    nonzero: bool = False
    kind = "vector"

    @property
    def range(self) -> str:
        return "not zero" if self.nonzero else ""

    def __call__(self, value: Any, path: str) -> Vector:
        if not isinstance(value, list | tuple) or len(value) != 3:
            raise fail(path, f"expected a vector (x y z), got {value!r}", "Write e.g. (1 0 0)")
        v = tuple(_number(c, f"{path}[{i}]") for i, c in enumerate(value))
        if self.nonzero and not any(v):
            raise fail(path, "the vector is zero", "Give it a length")
        return v  # type: ignore[return-value]


@dataclass(frozen=True)
class LevelPair:
    kind = "(min max)"
    range = "0 ≤ min ≤ max"

    def __call__(self, value: Any, path: str) -> tuple[int, int]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise fail(
                path, f"expected (min max) refinement levels, got {value!r}", "Write e.g. (2 3)"
            )
        lo, hi = (Integer(0)(v, f"{path}[{i}]") for i, v in enumerate(value))
        if lo > hi:
            raise fail(path, f"min level {lo} > max level {hi}", "Write (min max) with min ≤ max")
        return lo, hi


@dataclass(frozen=True)
class FileName:
    kind = "file name"
    range = "in constant/triSurface"

    def __call__(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or not value.strip('"'):
            raise fail(path, f"expected a file name, got {value!r}", 'Write e.g. "ground.stl"')
        return value.strip('"')
