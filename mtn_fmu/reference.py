"""Reference signals ``y_ref(t)`` of the paper's scenarios, evaluated on a time grid."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.errors import InputError

__all__ = ["Reference", "SineReference", "StepReference", "TableReference"]


class Reference(Protocol):
    """A reference signal: ``value(t)`` for one time, ``sample(t)`` for an array."""

    def value(self, t: float) -> float: ...

    def sample(self, t: NDArray[np.float64]) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class StepReference:
    """``y_ref = initial`` before ``time``, ``final`` from ``time`` on (the unit step)."""

    final: float = 1.0
    time: float = 0.0
    initial: float = 0.0

    def value(self, t: float) -> float:
        return self.final if t >= self.time else self.initial

    def sample(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(np.asarray(t) >= self.time, self.final, self.initial)


@dataclass(frozen=True)
class SineReference:
    """``y_ref = offset + amplitude sin(omega t + phase)``; the paper's: 1 + 0.1 sin t."""

    offset: float = 1.0
    amplitude: float = 0.1
    omega: float = 1.0
    phase: float = 0.0

    def value(self, t: float) -> float:
        return self.offset + self.amplitude * math.sin(self.omega * t + self.phase)

    def sample(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.offset + self.amplitude * np.sin(self.omega * np.asarray(t) + self.phase)


@dataclass(frozen=True)
class TableReference:
    """Piecewise-linear ``y_ref`` from a table of ``(t, value)``, held beyond its ends."""

    times: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or t.size == 0:
            raise InputError("reference table needs equal-length, non-empty time and value columns")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise InputError("reference table must be finite")
        if np.any(np.diff(t) < 0):
            raise InputError("reference table times must be non-decreasing")

    @classmethod
    def from_csv(cls, path: str | Path, column: str | None = None) -> TableReference:
        """Read a CSV with a ``time`` column and one value column (``column`` or the second)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"reference table not found: {path}")
        data = np.genfromtxt(path, delimiter=",", names=True, dtype=float, encoding="utf-8")
        names = data.dtype.names or ()
        if "time" not in names or len(names) < 2:
            raise InputError(f"{path}: needs a 'time' column and a value column, has {names}")
        col = column or next(n for n in names if n != "time")
        if col not in names:
            raise InputError(f"{path}: no column {col!r}; columns are {names}")
        return cls(tuple(np.atleast_1d(data["time"])), tuple(np.atleast_1d(data[col])))

    def value(self, t: float) -> float:
        return float(np.interp(t, self.times, self.values))

    def sample(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.interp(np.asarray(t, dtype=float), self.times, self.values)
