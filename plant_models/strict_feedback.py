"""The general strict-feedback plant, equation (1) of Sun et al. (2023).

.. math::

    \\dot x_i = f_i(\\bar x_i) + h_i(\\bar x_i) x_{i+1}, \\quad i = 1..n-1, \\qquad
    \\dot x_n = f_n(\\bar x_n) + h_n(\\bar x_n) u, \\qquad y = x_1,

with :math:`\\bar x_i = [x_1 .. x_i]`. Each step holds ``u`` and integrates with SciPy's
``solve_ivp`` (``DOP853`` at tight tolerances by default), so any smooth ``f_i``, ``h_i``
work without a hand-written integrator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from mtn_fmu.errors import InputError, RunError

__all__ = ["IntegratorSettings", "StrictFeedbackPlant"]

#: ``f_i(xbar_i) -> float`` or ``h_i(xbar_i) -> float``, called with ``x[:i]``.
ChainFunction = Callable[[NDArray[np.float64]], float]


@dataclass(frozen=True)
class IntegratorSettings:
    """How each held-input interval is integrated (passed to ``scipy.integrate.solve_ivp``)."""

    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-12

    def __post_init__(self) -> None:
        if not (self.rtol > 0 and self.atol > 0):
            raise InputError("rtol and atol must be > 0")


class StrictFeedbackPlant:
    """A plant in the strict-feedback form (1), given by its ``f_i`` and ``h_i``.

    Parameters
    ----------
    f, h : sequences of callables, each of length ``n``
        ``f[i](x[:i+1])`` and ``h[i](x[:i+1])``; ``h`` must not vanish.
    x0 : array_like, optional
        Initial state (zeros by default).
    integrator : IntegratorSettings, optional
    """

    def __init__(
        self,
        f: Sequence[ChainFunction],
        h: Sequence[ChainFunction],
        x0: NDArray[np.float64] | None = None,
        integrator: IntegratorSettings | None = None,
    ) -> None:
        if len(f) != len(h) or not f:
            raise InputError(f"f and h must have the same length n >= 1, got {len(f)}, {len(h)}")
        self.f = tuple(f)
        self.h = tuple(h)
        self.n = len(f)
        self.integrator = integrator or IntegratorSettings()
        self._x0 = self._checked(np.zeros(self.n) if x0 is None else x0)
        self._x = self._x0.copy()

    def rhs(self, t: float, x: NDArray[np.float64], u: float) -> NDArray[np.float64]:
        """``dx/dt`` of (1) at state ``x`` with input ``u``."""
        dx = np.empty(self.n)
        for i in range(self.n):
            nxt = x[i + 1] if i + 1 < self.n else u
            dx[i] = self.f[i](x[: i + 1]) + self.h[i](x[: i + 1]) * nxt
        return dx

    def _checked(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        arr = np.array(x, dtype=float).reshape(-1)
        if arr.shape != (self.n,) or not np.all(np.isfinite(arr)):
            raise InputError(f"state must be {self.n} finite numbers, got {x!r}")
        return arr

    @property
    def state(self) -> NDArray[np.float64]:
        return self._x.copy()

    @state.setter
    def state(self, x: NDArray[np.float64]) -> None:
        self._x = self._checked(x)

    @property
    def output(self) -> float:
        return float(self._x[0])

    def reset(self, x0: NDArray[np.float64] | None = None) -> None:
        self._x = self._x0.copy() if x0 is None else self._checked(x0)

    def step(self, u: float, h: float) -> float:
        if not math.isfinite(u):
            raise InputError(f"plant input u must be finite, got {u!r}")
        if not (math.isfinite(h) and h > 0):
            raise InputError(f"step size h must be finite and > 0, got {h!r}")
        s = self.integrator
        sol = solve_ivp(
            self.rhs, (0.0, h), self._x, method=s.method, rtol=s.rtol, atol=s.atol, args=(u,)
        )
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            raise RunError(f"plant integration failed: {sol.message}")
        self._x = sol.y[:, -1].copy()
        return float(self._x[0])
