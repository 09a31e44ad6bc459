"""Derivative-limited shaping of the reference: a rate- and acceleration-limited filter.

A linear prefilter ``w^m/(s + w)^m`` slow enough that a step of ``y_step`` keeps ``u``
within its limits lags every slow reference as well. The shaping here bounds the
reference's derivatives instead of its bandwidth: the commanded ``y_ref`` goes first
through a discrete-time nonlinear second-order filter whose output ``x_s`` has
``|x_s'| <= max_rate`` and ``|x_s''| <= max_accel``, then through the prefilter at a high
bandwidth, which turns ``x_s`` into the smooth ``x_d .. x_d^(n)`` the control law needs.

The filter is the discrete-time variable-structure filter of Zanasi, Guarino Lo Bianco and
Tonielli, "Nonlinear filters for the generation of smooth trajectories", Automatica 36
(2000) (also Biagiotti and Melchiorri, *Trajectory Planning for Automatic Machines and
Robots*, 2008, on nonlinear filters): per sample it picks the acceleration ``a_k`` in
``[-max_accel, max_accel]`` of the discrete minimum-time approach to the reference (a
sliding surface of the sampled double integrator), held over ``[t_k, t_{k+1})``, so that

    v_{k+1} = v_k + h a_k,        x_{k+1} = x_k + h (v_k + v_{k+1}) / 2

is exact at the samples for the piecewise-constant acceleration. A step is followed with
the minimum-time rest-to-rest profile (bang-bang, or trapezoidal in velocity) and without
overshoot; a reference whose rate and acceleration are within the limits is followed,
after the catch-up, within 1 % of what a lag of one sample would be (a ramp exactly). The
filter's state keeps ``r_{k-1}`` and an estimate of the reference's rate (below).

Departures from the paper: the reference's rate, the backward difference
``(r_k - r_{k-1}) / h``, is followed by an estimate that changes by at most ``h max_accel``
per sample (and stays within ``+-max_rate``): exact for a reference within the limits,
while a step or noise on ``y_ref`` moves it by ``h max_accel`` only (with the plain
difference, noise of 1e-3 on a step of 0.5 at ``max_accel = 10`` overshoots by 0.31; with
the estimate, by 0.0011). The velocity limit is applied by clipping ``a_k`` so that
``|v_{k+1}| <= max_rate`` (the paper switches the acceleration off once
``|v| > max_rate - h max_accel``, which leaves the cruise up to ``h max_accel`` below the
limit); ``max_accel`` is used up to ``max_rate / h`` (a larger value cannot act within a
sample).

With ``max_accel = 0`` and ``max_rate > 0`` the filter is a plain rate limiter
(``x_{k+1} = x_k + clip(r_k - x_k, +-h max_rate)``); with both 0 the controller does not
shape at all.

The prefilter still lags a smooth reference by about ``m omega / w``. With
``reference.lead`` = 1 or 2 its input is ``x_s + c1 x_s' + c2 x_s''`` (the mean over the
sample), ``c1 = m/w`` and ``c2 = m(m-1)/(2 w^2)`` the first terms of ``(1 + s/w)^m``, so that
the lag is ``O((omega/w)^2)`` or ``O((omega/w)^3)`` (:func:`lead_coefficients`); the price is
a small overshoot on a step, at most ``max_accel (c1^2/2 - c2)``, and larger derivative
bounds.

Bounds on what the prefilter makes of it: for the critically damped ``w^m/(s + w)^m``
(a non-negative impulse response ``g`` of unit area), ``x_d^(j) = g * x_s^(j)``, so
``|x_d'| <= max_rate`` and ``|x_d''| <= max_accel``; the higher derivatives are
``x_d^(j) = g^(j-2) * x_s''``, bounded by ``||g^(j-2)||_1 max_accel``, where
``||g^(i)||_1 = c_{m,i} w^i`` (:func:`derivative_bounds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mtn_fmu.errors import InputError
from mtn_fmu.validation import is_number, require

__all__ = [
    "TrajectoryShaper",
    "derivative_bounds",
    "impulse_response_norms",
    "input_bound",
    "lead_coefficients",
    "minimum_time",
]

#: Size of the filter's state in the controller's state vector: x_s, v_s, r_{k-1} and the
#: estimate of the reference's rate.
STATE_SIZE = 4


def _check_limit(name: str, value: float) -> None:
    ok = is_number(value) and math.isfinite(value) and value >= 0
    require(ok, name, "must be a finite number >= 0 (0: no limit)", value)


@dataclass(frozen=True)
class TrajectoryShaper:
    """The rate- and acceleration-limited filter for one sample time.

    Parameters
    ----------
    max_rate : float
        Bound on ``|x_s'|`` in units of y per second; 0: no bound.
    max_accel : float
        Bound on ``|x_s''|`` in units of y per second squared; 0: no bound (then the
        filter is a rate limiter).
    sample_time : float
        The sample time ``h`` (s).

    Examples
    --------
    >>> shaper = TrajectoryShaper(max_rate=1.0, max_accel=10.0, sample_time=1e-3)
    >>> x, v = shaper.run([1.0] * 2000, start=0.0)
    >>> bool(abs(x[-1] - 1.0) < 1e-12 and x.max() <= 1.0 and abs(np.diff(v)).max() <= 1e-2)
    True
    """

    max_rate: float = 0.0
    max_accel: float = 0.0
    sample_time: float = 1e-4

    def __post_init__(self) -> None:
        _check_limit("reference.max_rate", self.max_rate)
        _check_limit("reference.max_accel", self.max_accel)
        h = self.sample_time
        if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
            raise InputError(f"sample_time must be a finite number > 0, got {h!r}")

    @property
    def active(self) -> bool:
        """Whether the filter shapes anything (a limit is set)."""
        return self.max_rate > 0 or self.max_accel > 0

    def start(self, x0: float, r0: float) -> list[float]:
        """The state at rest at ``x0`` with the reference ``r0`` (no reference rate yet)."""
        return [float(x0), 0.0, float(r0), 0.0]

    def step(self, x: float, v: float, r_prev: float, r_rate: float, r: float) -> list[float]:
        """One sample: the state ``[x, v, r_{k-1}, r_rate]`` at ``t_k`` and the reference
        ``r_k``; returns the state at ``t_{k+1}`` (``x_s`` and ``x_s'`` there, ``r_k`` and
        the estimate of ``r'``)."""
        h = self.sample_time
        rate, accel = self.max_rate, self.max_accel
        if accel <= 0.0:
            if rate <= 0.0:  # no limit: the output is the reference itself
                return [r, (r - r_prev) / h, r, 0.0]
            dx = min(max(r - x, -rate * h), rate * h)
            return [x + dx, dx / h, r, 0.0]
        if rate > 0.0:
            accel = min(accel, rate / h)
        # the reference's rate: the backward difference, followed at most accel h per sample
        # (and within +-max_rate), exact for a reference within the limits, while a step or
        # noise on y_ref moves it by accel h
        step = accel * h
        r_rate += min(max((r - r_prev) / h - r_rate, -step), step)
        if rate > 0.0:
            r_rate = min(max(r_rate, -rate), rate)
        # Zanasi et al. (2000): normalised errors and the sliding surface of the sampled
        # double integrator; m counts the samples of the discrete braking
        e = (x - r) / accel
        e_dot = (v - r_rate) / accel
        z = (e / h + 0.5 * e_dot) / h
        z_dot = e_dot / h
        m = math.floor(0.5 * (1.0 + math.sqrt(1.0 + 8.0 * abs(z))))
        sign_z = 1.0 if z > 0 else -1.0 if z < 0 else 0.0
        sigma = z_dot + z / m + 0.5 * (m - 1) * sign_z
        a = -accel * min(max(sigma, -1.0), 1.0)
        if rate > 0.0:
            # the velocity limit: no acceleration beyond +-max_rate at the next sample
            a = min(max(a, (-rate - v) / h), (rate - v) / h)
            a = min(max(a, -accel), accel)
        v_next = v + h * a
        return [x + 0.5 * h * (v + v_next), v_next, r, r_rate]

    def lead_input(self, x: float, v: float, v_next: float, c1: float, c2: float) -> float:
        """The prefilter's input over ``[t_k, t_{k+1})`` that makes up for its lag: the mean
        over the sample of ``x_s + c1 x_s' + c2 x_s''`` for the state ``x, v`` at ``t_k`` and
        the velocity ``v_next`` at ``t_{k+1}`` (the acceleration held over the sample)."""
        h = self.sample_time
        a = (v_next - v) / h
        return x + 0.5 * h * v + h * h * a / 6.0 + c1 * (v + 0.5 * h * a) + c2 * a

    def run(
        self, reference: ArrayLike, start: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Filter a sampled reference offline: ``x_s`` and ``x_s'`` at every sample.

        ``start`` is the output at ``t_0`` (default: the first reference value); the
        output at ``t_k`` depends on the reference up to ``t_{k-1}``.
        """
        r = np.asarray(reference, dtype=float)
        state = self.start(r[0] if start is None else start, r[0])
        xs, vs = np.empty(len(r)), np.empty(len(r))
        for k, rk in enumerate(r.tolist()):
            xs[k], vs[k] = state[0], state[1]
            state = self.step(*state, rk)
        return xs, vs


def lead_coefficients(lead: int, order: int, bandwidth: float) -> tuple[float, float] | None:
    """``(c1, c2)`` of the lead ``x_s + c1 x_s' + c2 x_s''`` into ``w^m/(s + w)^m``: the
    first ``lead`` terms of ``(1 + s/w)^m = 1 + (m/w) s + m(m-1)/(2 w^2) s^2 + ..``, so that
    the prefilter's error on a smooth reference is ``O((omega/w)^(lead+1))`` instead of
    ``m omega / w``; ``None`` for ``lead = 0``."""
    if lead == 0:
        return None
    c1 = order / bandwidth
    c2 = order * (order - 1) / (2.0 * bandwidth**2) if lead == 2 else 0.0
    return (c1, c2)


def minimum_time(distance: float, max_rate: float, max_accel: float) -> float:
    """Time of the continuous minimum-time rest-to-rest move over ``distance`` with
    ``|v| <= max_rate`` and ``|a| <= max_accel`` (0: no bound on that one; not both)."""
    d = abs(distance)
    if max_accel <= 0:
        if max_rate <= 0:
            raise InputError("minimum_time needs max_rate or max_accel > 0")
        return d / max_rate
    if max_rate <= 0 or d <= max_rate**2 / max_accel:
        return 2.0 * math.sqrt(d / max_accel)  # triangular velocity
    return d / max_rate + max_rate / max_accel  # trapezoidal velocity


def impulse_response_norms(order: int, samples: int = 200_001) -> tuple[float, ...]:
    """``c_{m,i} = ||g^(i)||_1 / w^i`` for ``i = 0 .. m-1`` of ``g`` the impulse response
    of ``w^m/(s + w)^m`` (independent of ``w``); ``c_{m,0} = 1``.

    ``g(t) = w (w t)^(m-1) e^(-w t) / (m-1)!``; its derivatives are polynomials times
    ``e^(-w t)``, integrated here on a fine grid of ``w t`` in ``[0, 40 + 4 m]``.
    """
    if not (isinstance(order, int) and order >= 1):
        raise InputError(f"order must be an integer >= 1, got {order!r}")
    tau = np.linspace(0.0, 40.0 + 4.0 * order, samples)
    # g_1(tau) = tau^(m-1) e^-tau / (m-1)! as the polynomial p times e^-tau; d/dtau of
    # p e^-tau is (p' - p) e^-tau
    poly = np.polynomial.Polynomial([0.0] * (order - 1) + [1.0 / math.factorial(order - 1)])
    weight = np.exp(-tau)
    out = []
    for _ in range(order):
        values = np.abs(poly(tau)) * weight
        out.append(float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(tau))))
        poly = poly.deriv() - poly
    return tuple(out)


def derivative_bounds(
    max_rate: float,
    max_accel: float,
    bandwidth: float,
    order: int,
    n: int,
    lead: int = 0,
) -> tuple[float, ...]:
    """Bounds on ``|x_d'| .. |x_d^(n)|`` for the shaped reference through the prefilter
    ``w^m/(s + w)^m`` (``w = bandwidth``, ``m = order >= n``), in continuous time; ``inf``
    where no limit bounds that derivative.

    With an acceleration limit ``A``: ``|x_d'| <= V`` (``inf`` without a rate limit),
    ``|x_d''| <= A`` and ``|x_d^(j)| <= c_{m,j-2} w^(j-2) A``; with a rate limit ``V``
    only: ``|x_d^(j)| <= c_{m,j-1} w^(j-1) V`` (:func:`impulse_response_norms`). Both
    hold because ``g^(i)(0) = 0`` for ``i < m - 1``, so ``x_d^(j) = g^(i) * x_s^(j-i)``.
    The ``lead`` terms (:func:`lead_coefficients`) add ``c1 c_{m,j-1} w^(j-1) A`` and
    ``c2 c_{m,j} w^j A`` (``inf`` for ``j = m``, where the jumps of ``x_s''`` reach
    ``x_d^(m)``). The sampled controller (the shaped staircase into the zero-order-hold
    prefilter) stays within a factor ``1 + w h`` of them (``tests/test_shaping.py``).
    """
    _check_limit("reference.max_rate", max_rate)
    _check_limit("reference.max_accel", max_accel)
    if not (isinstance(n, int) and 1 <= n <= order):
        raise InputError(f"n must be an integer in 1..order, got {n!r}")
    if lead not in (0, 1, 2) or (lead and max_accel <= 0):
        raise InputError(f"lead must be 0, 1 or 2 (1 and 2 with max_accel > 0), got {lead!r}")
    norms = impulse_response_norms(order)
    c1, c2 = lead_coefficients(lead, order, bandwidth) or (0.0, 0.0)
    bounds = []
    for j in range(1, n + 1):
        if max_accel > 0:
            if j == 1:
                b = max_rate if max_rate > 0 else math.inf
            else:
                b = norms[j - 2] * bandwidth ** (j - 2) * max_accel
            b += c1 * norms[j - 1] * bandwidth ** (j - 1) * max_accel
            if c2:
                b += c2 * norms[j] * bandwidth**j * max_accel if j < order else math.inf
        elif max_rate > 0:
            b = norms[j - 1] * bandwidth ** (j - 1) * max_rate
        else:
            b = math.inf
        bounds.append(b)
    return tuple(bounds)


def input_bound(
    a_over_b: tuple[float, ...],
    inv_b: float,
    output_bound: float,
    bounds: tuple[float, ...],
) -> float:
    """A bound on ``|u|`` for the chain model ``u = (x_d^(n) - A_n) / B_n`` with the linear
    ``A_n / B_n = sum_i a_i x_d^(i-1)`` (the controller's prior, ``estimator.a_over_b_init``
    and ``estimator.inv_b_init``) tracking the shaped reference exactly:
    ``sum_i |a_i| b_(i-1) + |1/B_n| b_n`` with ``b_0 = output_bound`` (the largest ``|x_d|``)
    and ``b_1 .. b_n`` from :func:`derivative_bounds`."""
    n = len(a_over_b)
    if len(bounds) != n:
        raise InputError(f"bounds must have n = {n} entries, got {len(bounds)}")
    levels = (abs(output_bound), *bounds)
    return sum(abs(a) * b for a, b in zip(a_over_b, levels, strict=False)) + abs(inv_b) * levels[n]
