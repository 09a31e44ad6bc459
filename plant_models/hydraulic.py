"""The servo-hydraulic plant of Sun et al. (2023), Section 7, equation (53).

.. math::

    \\dot x_1 = x_2, \\qquad
    \\dot x_2 = -f_{11} x_1 - f_{12} x_2 + x_3, \\qquad
    \\dot x_3 = -f_{21} x_2 - f_{22} x_3 + f_{23} u, \\qquad y = x_1,

with :math:`f_{11} = k_s/m`, :math:`f_{12} = c/m`,
:math:`f_{21} = 4\\beta_e\\omega^2/(V_t m)`, :math:`f_{22} = 4\\beta_e C_t/(V_t m)`,
:math:`f_{23} = 4\\beta_e\\omega\\chi/(V_t m)`. (The paper prints ``x1 = x2`` for the first
line: it is ``dx1/dt = x2``.)

The plant is linear, so a step with ``u`` held is computed exactly by the matrix
exponential of the augmented system (zero-order-hold discretisation), and its result does
not depend on the step size beyond that hold.

In the chain form (7), ``z = [x_1, x_2, -f_{11} x_1 - f_{12} x_2 + x_3]`` and

.. math::

    \\dot z_3 = A_3(z) + B_3 u, \\qquad
    A_3 = -f_{11} f_{22} z_1 - (f_{11} + f_{21} + f_{12} f_{22}) z_2 - (f_{12} + f_{22}) z_3,
    \\qquad B_3 = f_{23},

so ``1/B_3`` is constant and ``A_3/B_3`` is linear in ``z``: an MTN of any degree >= 1
represents both exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray
from scipy.signal import cont2discrete

from mtn_fmu.errors import InputError

__all__ = ["HydraulicParameters", "HydraulicServo"]


def _positive(record: object) -> None:
    for f in fields(record):  # type: ignore[arg-type]
        value = getattr(record, f.name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{f.name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class HydraulicParameters:
    """Physical data of the servo-hydraulic plant, SI units, the paper's values as defaults."""

    m: float = 38.0  #: load mass [kg]
    k_s: float = 1.425e4  #: spring coefficient [N/m]
    c: float = 1.425e3  #: damping coefficient [N s/m]
    V_t: float = 5.6e-5  #: total cylinder volume [m^3]
    beta_e: float = 600e6  #: bulk modulus of the fluid [Pa]
    omega: float = 2.8e-4  #: effective piston area [m^2]
    C_t: float = 4e-13  #: total leakage coefficient [m^3/(s Pa)]
    chi: float = 1e-2  #: servo-valve conversion ratio (input to flow)

    def __post_init__(self) -> None:
        _positive(self)

    @property
    def f11(self) -> float:
        return self.k_s / self.m

    @property
    def f12(self) -> float:
        return self.c / self.m

    @property
    def f21(self) -> float:
        return 4 * self.beta_e * self.omega**2 / (self.V_t * self.m)

    @property
    def f22(self) -> float:
        return 4 * self.beta_e * self.C_t / (self.V_t * self.m)

    @property
    def f23(self) -> float:
        return 4 * self.beta_e * self.omega * self.chi / (self.V_t * self.m)

    def state_space(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, B)`` with ``dx/dt = A x + B u``."""
        a = np.array([[0.0, 1.0, 0.0], [-self.f11, -self.f12, 1.0], [0.0, -self.f21, -self.f22]])
        b = np.array([0.0, 0.0, self.f23])
        return a, b

    def chain_coefficients(self) -> tuple[NDArray[np.float64], float]:
        """``(a, B_3)`` with ``A_3(z) = a . z`` and ``dz_3/dt = A_3 + B_3 u`` (chain form (7))."""
        a = np.array(
            [
                -self.f11 * self.f22,
                -(self.f11 + self.f21 + self.f12 * self.f22),
                -(self.f12 + self.f22),
            ]
        )
        return a, self.f23

    def chain_state(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``z = [y, y', y'']`` from the physical state ``x``."""
        x = np.asarray(x, dtype=float)
        return np.array([x[0], x[1], -self.f11 * x[0] - self.f12 * x[1] + x[2]])

    def holding_input(self, y: float) -> float:
        """The constant ``u`` that holds the piston at ``y`` in steady state."""
        a, b = self.chain_coefficients()
        return float(-a[0] * y / b)


class HydraulicServo:
    """The hydraulic plant (53), stepped exactly over a zero-order-held ``u``.

    Parameters
    ----------
    params : HydraulicParameters, optional
    x0 : array_like, optional
        Initial state, at rest at zero by default.
    """

    def __init__(
        self, params: HydraulicParameters | None = None, x0: NDArray[np.float64] | None = None
    ) -> None:
        self.params = params if params is not None else HydraulicParameters()
        self._a, self._b = self.params.state_space()
        self._x0 = np.zeros(3) if x0 is None else _checked_state(x0)
        self._x = self._x0.copy()
        self._discretisations: dict[float, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    def discretisation(self, h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Ad, Bd)`` with ``x(t + h) = Ad x(t) + Bd u`` for ``u`` held over ``h``."""
        if not (math.isfinite(h) and h > 0):
            raise InputError(f"step size h must be finite and > 0, got {h!r}")
        cached = self._discretisations.get(h)
        if cached is None:
            b = self._b.reshape(3, 1)
            ad, bd, *_ = cont2discrete((self._a, b, np.eye(3), np.zeros((3, 1))), h, "zoh")
            cached = (ad, bd[:, 0].copy())
            self._discretisations[h] = cached
        return cached

    @property
    def state(self) -> NDArray[np.float64]:
        return self._x.copy()

    @state.setter
    def state(self, x: NDArray[np.float64]) -> None:
        self._x = _checked_state(x)

    @property
    def output(self) -> float:
        return float(self._x[0])

    def reset(self, x0: NDArray[np.float64] | None = None) -> None:
        self._x = self._x0.copy() if x0 is None else _checked_state(x0)

    def step(self, u: float, h: float) -> float:
        if not math.isfinite(u):
            raise InputError(f"plant input u must be finite, got {u!r}")
        ad, bd = self.discretisation(h)
        self._x = ad @ self._x + bd * u
        return float(self._x[0])


def _checked_state(x: NDArray[np.float64]) -> NDArray[np.float64]:
    arr = np.array(x, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"hydraulic state must be 3 finite numbers, got {x!r}")
    return arr
