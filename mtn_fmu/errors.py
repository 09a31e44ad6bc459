"""The project's exceptions: one base, :class:`MTNError`, and two kinds under it.

- :class:`InputError` (also a :class:`ValueError`): what the caller gave is unusable, a
  parameter out of range, a missing or malformed file, an unknown variable. The CLI exits 2.
- :class:`RunError` (also a :class:`RuntimeError`): the input was usable but the run failed,
  an FMU refused a call, the controller diverged, no design passed its check. The CLI
  exits 1.

Anything else that escapes is a bug and surfaces with its traceback. Every module's own
exceptions derive from one of the two, so a caller can catch a whole kind, and the built-in
base keeps ``except ValueError`` working as it did.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "ControllerDivergedError",
    "InputError",
    "MTNError",
    "NonFiniteInputError",
    "RunError",
    "closest_name",
    "did_you_mean",
]


class MTNError(Exception):
    """Base of every exception the project raises on purpose."""


class InputError(MTNError, ValueError):
    """The caller's input is unusable (CLI exit code 2)."""


class RunError(MTNError, RuntimeError):
    """A run with usable input failed (CLI exit code 1)."""


class NonFiniteInputError(InputError):
    """A measurement or reference is NaN or infinite; the controller state is untouched."""


class ControllerDivergedError(RunError):
    """The controller's internal state left its bounds; it must be reset or restored."""


def closest_name(name: str, choices: Iterable[str]) -> str | None:
    """The one of ``choices`` closest to a misspelt ``name`` (:func:`difflib.get_close_matches`,
    its default cutoff), or ``None`` when none is close."""
    close = difflib.get_close_matches(name, list(choices), n=1)
    return close[0] if close else None


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``choices`` to ``name``, else ``""``:
    the hint every "unknown name" message carries."""
    close = closest_name(name, choices)
    return f" (did you mean {close!r}?)" if close else ""
