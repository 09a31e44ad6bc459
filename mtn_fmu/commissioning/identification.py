"""Identification as pure NumPy: arrays in, records out, no FMU.

The chain form (7) of the paper linearised at an operating point,
``d^n y/dt^n = a_1 y + .. + a_n y^(n-1) + B_n u``, fitted by least squares on
state-variable-filtered signals (Young 1981) for each order ``n``; the records of what was
found (:class:`Findings`, one :class:`OperatingPoint` per point of the move).

References
----------
P. C. Young, "Parameter estimation for continuous-time models - a survey", Automatica 17
(1981) 23-39 (state-variable filters).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.signal import cont2discrete

from mtn_fmu.parameters import hurwitz_from_pole

__all__ = [
    "Findings",
    "OperatingPoint",
    "StepTest",
]


@dataclass(frozen=True)
class Findings:
    """What the experiments found (physical units)."""

    sample_time: float
    y0: float  #: output at the initial state
    u_rest: float  #: the input held at rest
    order: int  #: relative degree n (found, or the user's)
    input_gain: float  #: B_n
    chain: tuple[float, ...]  #: a_1 .. a_n of d^n y/dt^n = a_1 y + .. + a_n y^(n-1) + B_n u
    poles: tuple[complex, ...]  #: of the identified linear model [1/s]
    noise_std: float  #: of the measured output
    fit_error: dict[int, float]  #: order -> relative output error of the fitted model
    doublet: tuple[float, float]  #: amplitude and half-length [s] of the last doublet
    restore: str  #: "state" or "instance"
    runs: int  #: experiments run
    #: the chosen experiment: the input's doublet and the response to it, measured and of
    #: the identified model, at the points 0 .. len(doublet)
    doublet_input: NDArray[np.float64] = field(default=None, repr=False, compare=False)
    response: NDArray[np.float64] = field(default=None, repr=False, compare=False)
    model_response: NDArray[np.float64] = field(default=None, repr=False, compare=False)
    #: the step experiment that found the plant's time scale
    step_test: StepTest | None = None
    #: the move the design is for: ``--y-step``, or derived from the plant (``move_derived``)
    move: float | None = None
    move_derived: bool = False
    #: where the doublets ran: one point at rest (an integrating or unstable plant), or two
    #: points of the move (a plant that settles), each with its own model
    points: tuple[OperatingPoint, ...] = ()
    #: ``(y, u)``: inputs measured to hold the output there (the rest, the points)
    holding: tuple[tuple[float, float], ...] = ()
    #: the least and largest input any experiment applied
    input_span: tuple[float, float] = (math.nan, math.nan)
    #: how long the experiments ran in plant time, all together [s]
    experiment_time: float = 0.0

    @property
    def unstable_rate(self) -> float:
        """The largest real part of the poles (0 if none is unstable)."""
        return max([p.real for p in self.poles if p.real > 0], default=0.0)

    @property
    def time_scale(self) -> float:
        """The plant's time scale [s]: the step test's 63 % rise time (or the time to half
        the move, for a plant that does not settle)."""
        return self.step_test.rise_time if self.step_test is not None else math.nan

    @property
    def gain_spread(self) -> float:
        """The largest over the least ``B_n`` of the operating points (1: one point)."""
        gains = [p.input_gain for p in self.points if p.input_gain > 0]
        return max(gains) / min(gains) if len(gains) > 1 else 1.0

    def holding_input(self, y: float) -> float:
        """The input that holds the output at ``y``: the measured pairs, interpolated (and
        extrapolated) linearly; ``u_rest`` for a plant with no static equilibrium found."""
        pairs = sorted(self.holding)
        if len(pairs) < 2:
            return self.u_rest if not pairs else pairs[0][1]
        ys = [p[0] for p in pairs]
        us = [p[1] for p in pairs]
        if y <= ys[0]:
            i = 0
        elif y >= ys[-1]:
            i = len(ys) - 2
        else:
            i = max(j for j in range(len(ys) - 1) if ys[j] <= y)
        dy = ys[i + 1] - ys[i]
        if dy == 0:
            return us[i]
        return us[i] + (us[i + 1] - us[i]) * (y - ys[i]) / dy


@dataclass(frozen=True)
class StepTest:
    """The step experiment: an input step from rest, run until the output settles."""

    amplitude: float  #: the input step
    settled: bool  #: the output came to rest within the run
    change: float  #: the output's change at the end (settled: its final value)
    rise_time: float  #: to 63 % of the change (or to half the move limit) [s]
    settle_time: float  #: last exit from a 5 % band around the final value [s]
    length: float  #: of the run [s]
    #: the output's change at the points 0 .. of the run
    response: NDArray[np.float64] = field(default=None, repr=False, compare=False)

    @property
    def static_gain(self) -> float | None:
        """``dy/du`` at rest, for a plant that settled."""
        return self.change / self.amplitude if self.settled else None


@dataclass(frozen=True)
class OperatingPoint:
    """The chain form identified around one operating point."""

    output: float  #: the output where the doublets began
    input: float  #: the input held there
    order: int
    input_gain: float
    chain: tuple[float, ...]
    poles: tuple[complex, ...]
    fit_error: float
    doublet: tuple[float, float]  #: amplitude, half-length [s]


def _noise_std(y: NDArray[np.float64]) -> float:
    """Standard deviation of white noise on a smooth signal: from the third differences,
    robustly (median absolute deviation; ``var(d^3 e) = 20 sigma^2``)."""
    d3 = np.diff(y, 3)
    if d3.size < 8:
        return 0.0
    mad = float(np.median(np.abs(d3 - np.median(d3))))
    return 1.4826 * mad / math.sqrt(20.0)


def _filtered_derivatives(
    signal: NDArray[np.float64], order: int, lam: float, h: float, hold: str
) -> NDArray[np.float64]:
    """``s^i / (s + lam)^order`` applied to the sampled ``signal`` for ``i = 0 .. order``
    (columns), exact for its first-order (``foh``) or zero-order (``zoh``) hold."""

    coeffs = hurwitz_from_pole(order + 1, lam)  # (s + lam)^order = c_0 + .. + s^order
    a = np.zeros((order, order))
    a[:-1, 1:] = np.eye(order - 1)
    a[-1, :] = [-c for c in coeffs]
    b = np.zeros((order, 1))
    b[-1, 0] = 1.0
    c_out = np.vstack([np.eye(order), [-c for c in coeffs]])  # the top derivative too
    d_out = np.zeros((order + 1, 1))
    d_out[-1, 0] = 1.0
    ad, bd, cd, dd, _ = cont2discrete((a, b, c_out, d_out), h, hold)
    x = np.zeros(order)
    out = np.empty((len(signal), order + 1))
    if hold == "foh":
        # scipy's FOH form: x_(k+1) = ad x_k + bd u_k, y_k = cd x_k + dd u_k
        for k, v in enumerate(signal):
            out[k] = cd @ x + dd[:, 0] * v
            x = ad @ x + bd[:, 0] * v
    else:
        for k, v in enumerate(signal):
            out[k] = cd @ x + dd[:, 0] * v
            x = ad @ x + bd[:, 0] * v
    return out


def _chain_response(
    chain: Sequence[float], gain: float, v: NDArray[np.float64], h: float
) -> NDArray[np.float64]:
    """The output of the chain model for the input ``v`` held over each sample, at the
    points ``0 .. len(v)``, from rest."""

    n = len(chain)
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = chain
    b = np.zeros((n, 1))
    b[-1, 0] = gain
    ad, bd, *_ = cont2discrete((a, b, np.eye(n), np.zeros((n, 1))), h, "zoh")
    x = np.zeros(n)
    y = np.empty(len(v) + 1)
    y[0] = 0.0
    for k, value in enumerate(v):
        x = ad @ x + bd[:, 0] * value
        y[k + 1] = x[0]
    return y


def _fit_chain(
    d: NDArray[np.float64],
    v: NDArray[np.float64],
    order: int,
    h: float,
    lam: float,
    static: bool = True,
) -> tuple[tuple[float, ...], float, float]:
    """Least squares for ``d^(n) = sum a_i d^(i-1) + B v`` on state-variable-filtered
    signals; returns ``(a, B, relative output error of the fitted model)``. ``static=False``
    fixes ``a_1 = 0``.

    A coefficient ``a_i`` that the experiment does not determine (smaller than twice its
    standard error) is set to zero and the rest fitted again: an undetermined static term,
    say, would otherwise put a pole anywhere near the origin, even unstable."""
    df = _filtered_derivatives(d[:-1], order, lam, h, "foh")
    vf = _filtered_derivatives(v, order, lam, h, "zoh")[:, 0]
    target = df[:, order]
    keep = list(range(0 if static else 1, order))
    theta = np.zeros(order + 1)
    for attempt in range(order):
        # keep is empty from the start at n = 1 without its static term (an integrator):
        # B_n alone is fitted (it was left 0)
        if not keep and attempt > 0:
            break
        phi = np.column_stack([df[:, keep], vf])
        coef, *_ = np.linalg.lstsq(phi, target, rcond=None)
        residual = target - phi @ coef
        dof = max(len(target) - len(coef), 1)
        with np.errstate(all="ignore"):
            cov = float(residual @ residual) / dof * np.linalg.pinv(phi.T @ phi)
            se = np.sqrt(np.abs(np.diag(cov)))[: len(keep)]
        theta[:] = 0.0
        theta[keep] = coef[: len(keep)]
        theta[order] = coef[-1]
        weak = [i for i, c, e in zip(keep, coef, se, strict=False) if abs(c) < 2.0 * e]
        if not weak:
            break
        keep.remove(min(weak, key=lambda i: abs(theta[i]) / (se[keep.index(i)] or 1.0)))
    chain, gain = tuple(float(x) for x in theta[:order]), float(theta[order])
    with np.errstate(all="ignore"):
        model = _chain_response(chain, gain, v, h)
        scale = float(np.linalg.norm(d)) or 1.0
        error = float(np.linalg.norm(model - d)) / scale
    if not math.isfinite(error):
        error = math.inf
    return chain, gain, error


def _doublet(count: int, amplitude: float, total: int) -> NDArray[np.float64]:
    v = np.zeros(total)
    v[:count] = amplitude
    v[count : 2 * count] = -amplitude
    return v


def _fit_all(
    d: NDArray[np.float64], v: NDArray[np.float64], orders: Sequence[int], h: float, lam: float
) -> tuple[int, tuple[float, ...], float, dict[int, float]]:
    """Fit every order; the lowest that explains the response within 1.5 times the best
    fit's error (or within 2 %) is the relative degree. Where no order explains it well
    (the best error above 5 %: friction, a nonlinearity), the extra parameters fit what no
    linear model explains: then the lowest within 3 times the best."""
    fits = {n: _fit_chain(d, v, n, h, lam) for n in orders}
    errors = {n: fit[2] for n, fit in fits.items()}
    best = min(errors.values())
    factor = 1.5 if best <= 0.05 else 3.0
    order = next(n for n in orders if errors[n] <= max(factor * best, 0.02))
    chain, gain, _ = fits[order]
    return order, chain, gain, errors


def _poles(chain: Sequence[float]) -> tuple[complex, ...]:
    """The roots of ``s^n - a_n s^(n-1) - .. - a_1``."""
    return tuple(complex(p) for p in np.roots([1.0, *(-c for c in reversed(chain))]))


def _lag(poles: Sequence[complex]) -> float:
    """The magnitude of the fastest stable real pole (0 if there is none)."""
    return max((-p.real for p in poles if p.real < 0 and abs(p.imag) <= 1e-9 * abs(p)), default=0.0)


#: The longest experiment [samples] and the agreement of two successive ones that ends them.
