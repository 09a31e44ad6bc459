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


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """The hint for an unknown ``name``: `` (did you mean 'x'?)`` naming the closest of
    ``known`` (:func:`difflib.get_close_matches`), or ``""`` when none is close."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
