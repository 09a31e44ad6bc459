"""Checks of numbers given by a caller, written once for every record of the project.

Each check raises the error class the caller names (a subclass of
:class:`~mtn_fmu.errors.InputError` built as ``error(name, problem)``), so a parameter record,
a scenario file and the tuner report a bad value each in their own terms with the same rules:
a number is an ``int`` or ``float`` (NumPy's included), never a ``bool``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from numbers import Integral, Real

from mtn_fmu.errors import InputError

__all__ = [
    "ErrorFactory",
    "is_number",
    "require",
    "require_choice",
    "require_integer",
    "require_number",
]

#: Builds the exception for a bad value from its name and what is wrong with it
#: (``"must be a finite number > 0, got -1"``); :class:`~mtn_fmu.errors.InputError` by default
#: (the message ``"<name> <problem>"``), a scenario's error names the key its own way.
ErrorFactory = Callable[[str, str], Exception]


def _input_error(name: str, problem: str) -> Exception:
    return InputError(f"{name} {problem}")


def is_number(value: object) -> bool:
    """``value`` is a real number (``int``, ``float``, NumPy scalars), not a ``bool``."""
    return isinstance(value, Real) and not isinstance(value, bool)


def require(
    ok: bool, name: str, problem: str, value: object, error: ErrorFactory = _input_error
) -> None:
    """Raise ``error(name, "<problem>, got <value>")`` unless ``ok``."""
    if not ok:
        raise error(name, f"{problem}, got {value!r}")


def require_number(
    name: str,
    value: object,
    *,
    minimum: float | None = None,
    strict: bool = False,
    finite: bool = True,
    error: ErrorFactory = _input_error,
) -> float:
    """``value`` as a float, after checking it is a number, finite unless ``finite`` is
    false, and ``>= minimum`` (``> minimum`` if ``strict``).

    Raises
    ------
    InputError
        Or what ``error`` builds, with a message naming ``name``, the rule and the value.
    """
    ok = is_number(value) and (not finite or math.isfinite(value))  # type: ignore[arg-type]
    if ok and minimum is not None:
        ok = value > minimum if strict else value >= minimum  # type: ignore[operator]
    kind = "a finite number" if finite else "a number"
    bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
    require(ok, name, f"must be {kind}{bound}", value, error)
    return float(value)  # type: ignore[arg-type]


def require_integer(
    name: str, value: object, *, minimum: int | None = None, error: ErrorFactory = _input_error
) -> int:
    """``value`` as an int, after checking it is an integer ``>= minimum`` (not a bool)."""
    ok = isinstance(value, Integral) and not isinstance(value, bool)
    if ok and minimum is not None:
        ok = value >= minimum  # type: ignore[operator]
    bound = "" if minimum is None else f" >= {minimum}"
    require(ok, name, f"must be an integer{bound}", value, error)
    return int(value)  # type: ignore[arg-type]


def require_choice(
    name: str, value: object, options: tuple[str, ...], error: ErrorFactory = _input_error
) -> str:
    """``value`` after checking it is one of ``options``."""
    require(
        isinstance(value, str) and value in options, name, f"must be one of {options}", value, error
    )
    return str(value)
