"""A one-link robot arm driven by a brush DC motor: a nonlinear strict-feedback plant.

The model and data are those of Dawson, Carroll and Schneider (1994), a standard
backstepping benchmark. With ``x = [q, dq/dt, I]`` (link angle, rate, armature current):

.. math::

    \\dot x_1 = x_2, \\qquad
    \\dot x_2 = \\frac{1}{M}\\left(x_3 - B x_2 - N \\sin x_1\\right), \\qquad
    \\dot x_3 = \\frac{1}{L_a}\\left(u - R x_3 - K_B x_2\\right), \\qquad y = x_1,

with :math:`M = J/K_\\tau + m L_0^2/(3K_\\tau) + M_0 L_0^2/K_\\tau + 2 M_0 R_0^2/(5K_\\tau)`,
:math:`N = m L_0 G/(2K_\\tau) + M_0 L_0 G/K_\\tau`, :math:`B = B_0/K_\\tau`. It is form (1)
with ``f_2 = -(B x_2 + N sin x_1)/M``, ``h_2 = 1/M``, ``f_3 = -(R x_3 + K_B x_2)/L_a``,
``h_3 = 1/L_a``; in the chain form (7) ``B_3 = 1/(M L_a)`` and ``A_3`` contains
``cos(z_1) z_2`` and ``sin(z_1)``, which no polynomial represents exactly: the MTN only
approximates it. Nothing in the controller is specific to hydraulics.

References
----------
D. M. Dawson, J. J. Carroll, M. Schneider, "Integrator backstepping control of a brush DC
motor turning a robotic load", IEEE Trans. Control Syst. Technol. 2 (1994) 233-244.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.errors import InputError
from plant_models.strict_feedback import IntegratorSettings, StrictFeedbackPlant

__all__ = ["ManipulatorParameters", "motor_driven_link"]


@dataclass(frozen=True)
class ManipulatorParameters:
    """Data of Dawson et al. (1994), SI units."""

    J: float = 1.625e-3  #: rotor inertia [kg m^2]
    m: float = 0.506  #: link mass [kg]
    M0: float = 0.434  #: load mass [kg]
    L0: float = 0.305  #: link length [m]
    R0: float = 0.023  #: load radius [m]
    B0: float = 16.25e-3  #: viscous friction [N m s/rad]
    L_a: float = 25.0e-3  #: armature inductance [H]
    R: float = 5.0  #: armature resistance [Ohm]
    K_tau: float = 0.90  #: torque constant [N m/A]
    K_B: float = 0.90  #: back-EMF constant [V s/rad]
    G: float = 9.81  #: gravity [m/s^2]

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{f.name} must be finite and > 0, got {v!r}")

    @property
    def inertia(self) -> float:
        """``M`` [kg m^2 / (N m / A)]."""
        k = self.K_tau
        return (
            self.J / k
            + self.m * self.L0**2 / (3 * k)
            + self.M0 * self.L0**2 / k
            + 2 * self.M0 * self.R0**2 / (5 * k)
        )

    @property
    def gravity(self) -> float:
        """``N``."""
        return (
            self.m * self.L0 * self.G / (2 * self.K_tau) + self.M0 * self.L0 * self.G / self.K_tau
        )

    @property
    def friction(self) -> float:
        """``B``."""
        return self.B0 / self.K_tau

    @property
    def input_gain(self) -> float:
        """``B_3 = h_1 h_2 h_3 = 1 / (M L_a)`` of the chain form."""
        return 1.0 / (self.inertia * self.L_a)

    def holding_input(self, y: float) -> float:
        """The constant ``u`` that holds the link at angle ``y``."""
        return self.R * self.gravity * math.sin(y)


def motor_driven_link(
    params: ManipulatorParameters | None = None,
    x0: NDArray[np.float64] | None = None,
    integrator: IntegratorSettings | None = None,
) -> StrictFeedbackPlant:
    """The DC-motor-driven link as a :class:`StrictFeedbackPlant`."""
    p = params or ManipulatorParameters()
    inv_m, b, n_g = 1.0 / p.inertia, p.friction, p.gravity
    inv_l, r, kb = 1.0 / p.L_a, p.R, p.K_B
    f = (
        lambda x: 0.0,
        lambda x: -(b * x[1] + n_g * math.sin(x[0])) * inv_m,
        lambda x: -(r * x[2] + kb * x[1]) * inv_l,
    )
    h = (lambda x: 1.0, lambda x: inv_m, lambda x: inv_l)
    return StrictFeedbackPlant(f, h, x0=x0, integrator=integrator)
