"""The run's wall-time budget and its progress lines (:class:`Clock`): every stage of
:func:`~mtn_fmu.commissioning.procedure.tune` says what it does, the plant time run so far
and the wall time; past ``max_time`` the run stops (:class:`TuneTimeoutError`, naming the
stage it had reached)."""

from __future__ import annotations

import time
from collections.abc import Callable

from mtn_fmu.commissioning.request import TuneError

__all__ = [
    "Clock",
    "TuneTimeoutError",
]


class TuneTimeoutError(TuneError):
    """The run took longer than ``max_time`` (the CLI exits 1)."""


class Clock:
    """The wall time since the run began, against its limit ``max_time`` [s].

    Parameters
    ----------
    max_time : float
        The longest the run may take [s of wall time].
    say : callable, optional
        Where the progress lines go (``None``: nowhere).
    """

    def __init__(self, max_time: float, say: Callable[[str], None] | None = None) -> None:
        self.max_time = float(max_time)
        self.start = time.perf_counter()
        self._say = say or (lambda text: None)
        #: the stage the run is in (for the progress lines and a timeout's message)
        self.stage = "starting"
        #: the plant time simulated so far, experiments and check together [s]
        self.plant_time = 0.0

    @property
    def elapsed(self) -> float:
        """The wall time since the run began [s]."""
        return time.perf_counter() - self.start

    def enter(self, stage: str) -> None:
        """Begin ``stage``: check the budget, then print a progress line for it."""
        self.stage = stage.strip().removesuffix("...").strip()
        self.check()
        self.say(stage)

    def say(self, text: str) -> None:
        """A progress line: ``text`` with the plant time so far and the wall time."""
        self._say(f"{text} [plant time {self.plant_time:.4g} s, wall time {self.elapsed:.1f} s]")

    def check(self) -> None:
        """Raise :class:`TuneTimeoutError` if the run is past ``max_time``.

        Raises
        ------
        TuneTimeoutError
            Naming the stage reached, the plant time run and what to change.
        """
        if self.elapsed > self.max_time:
            raise TuneTimeoutError(
                f"stopped after {self.elapsed:.3g} s of wall time (max_time {self.max_time:g} s) "
                f"in {self.stage}, {self.plant_time:.4g} s of plant time run: give a larger "
                "max_time, or a longer sample_time or a smaller y_step for a plant this slow"
            )
