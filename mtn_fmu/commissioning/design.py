"""The design as pure NumPy (:func:`design`): the package defaults, tuned for the paper's
plant at the loop bandwidth ``omega_c = 150`` rad/s, scaled in time by ``omega_c`` and in
the input by ``B_n``; ``omega_c`` the largest the sample time and the measured noise
allow; the reference shaped (:mod:`mtn_fmu.shaping`) so that a step of ``y_step`` keeps
``u`` in its room with half the gain; the prefilter between its lag of a sine at the
plant's time scale and the sampling bias of its top derivative (README, "Commissioning")."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.signal import cont2discrete, lti, step

from controller_fmu.variables import parameter_values
from mtn_fmu.commissioning.identification import (
    Findings,
)
from mtn_fmu.commissioning.request import (
    CHECK_SAMPLES,
    DEFAULT_BANDWIDTH,
    SAMPLE_RATIO,
    UNSTABLE_MARGIN,
    ParameterValue,
    TuneError,
    TuneInputError,
    TuneRequest,
)
from mtn_fmu.differentiator import linear_observer
from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ControllerStructure, FieldValue, MTNParameters, hurwitz_from_pole
from mtn_fmu.shaping import TrajectoryShaper, lead_coefficients, minimum_time

__all__ = [
    "CHECK_NOISE",
    "LOOP_SHARE",
    "NOISE_RIPPLE",
    "SHAPING_LEAD",
    "SINE_AMPLITUDE",
    "SINE_PHASE",
    "SINE_SHARE",
    "Design",
    "bandwidth_floor",
    "design",
    "plant_time_scale",
    "prefilter_bandwidth",
    "prefilter_errors",
    "shaped_demand",
    "shaping_lead",
    "shaping_limits",
    "u_noise",
]


#: The sine's amplitude, a fraction of the step, around the middle of the move.
SINE_AMPLITUDE = 0.4


@dataclass(frozen=True)
class Design:
    """A controller setup: structure, parameters, and why the bandwidth is what it is."""

    structure: ControllerStructure
    params: MTNParameters
    bandwidth: float  #: omega_c [rad/s]
    reference_bandwidth: float  #: of the prefilter [rad/s]
    y_step: float
    limits: dict[str, float]  #: what bounds omega_c: name -> the bound [rad/s]
    max_rate: float = 0.0  #: the shaping's bound on the reference's rate [y/s]
    max_accel: float = 0.0  #: and on its acceleration [y/s^2]

    def values(self) -> dict[str, ParameterValue]:
        """Every controller parameter by FMU variable name."""

        return parameter_values(self.params, self.structure)


def _prefilter_peak(order: int, derivative: int) -> float:
    """``max |d^derivative/dt^derivative|`` of the unit step response of ``1/(s + 1)^order``."""

    num = [1.0] + [0.0] * derivative
    den = np.poly([-1.0] * order)
    t = np.linspace(0.0, 6.0 * order, 6001)
    _, y = step(lti(num, den), T=t)
    return float(np.max(np.abs(y)))


def _observer_bandwidth(findings: Findings, omega: float) -> float:
    """The linear differentiator's pole: the defaults' ratio to the loop bandwidth (16.7),
    at most ``0.25 / h`` (the defaults' ``exp(-0.25)`` per sample)."""
    ratio = MTNParameters().differentiator.bandwidth / DEFAULT_BANDWIDTH
    return min(ratio * omega, 0.25 / findings.sample_time)


def _prior(findings: Findings, y_step: float) -> tuple[float, ...]:
    """The prior ``a_i / B_n`` of ``A_n/B_n ~ sum_i a_i z_i / B_n``: the identified chain,
    except for a plant that settles, whose static term ``a_1`` is set so that the prior's
    holding input, ``-a_1 y / B_n``, is the one measured at the middle of the move (the
    prior has no constant term: the identified ``a_1`` describes deviations from an
    operating point, not the output's absolute value)."""
    b = findings.input_gain
    chain = list(findings.chain)
    middle = findings.y0 + 0.5 * y_step
    if len(findings.holding) >= 2 and abs(middle) > 1e-12:
        chain[0] = -b * findings.holding_input(middle) / middle
    return tuple(a / b for a in chain)


def plant_time_scale(findings: Findings, omega: float) -> float:
    """The frequency the user's references move at [rad/s] (issue 18): that of the slowest
    identified pole (not at the origin), or :data:`LOOP_SHARE` of the loop bandwidth
    ``omega``, the lower."""
    slow = [abs(p) for p in findings.poles if abs(p) > 1e-6 * omega]
    return min([LOOP_SHARE * omega, *slow])


#: The check's sine is at most this fraction of the loop bandwidth (issue 18: a third).
LOOP_SHARE = 1.0 / 3.0


#: The terms of the prefilter's lag the shaped reference makes up for (``reference.lead``):
#: a sine at the plant's time scale then lags by ``O((omega / w)^3)``.
SHAPING_LEAD = 2


def shaping_lead(n: int) -> int:
    """The lead the design's shaped reference has at the order ``n``: :data:`SHAPING_LEAD`,
    none at ``n = 1`` (its shaping is a rate limiter alone, :func:`shaping_limits`: the
    reference's rate steps, so no derivative of it is fed to the prefilter)."""
    return SHAPING_LEAD if n > 1 else 0


def prefilter_errors(
    n: int, h: float, omega: float, sine: float, w: float, lead: int | None = None
) -> tuple[float, float]:
    """The two errors the prefilter ``w^m/(s + w)^m`` (``m = n + 1``, the lead ``lead``,
    default :func:`shaping_lead`) makes on a sine at ``sine`` rad/s tracked by the loop at
    ``omega`` at the sample time ``h``, each a fraction of the sine's amplitude:

    * its **lag**: with the lead the first ``lead`` terms of ``(1 + s/w)^m`` are made up
      for, the next one is left, ``C(m, lead + 1) (sine / w)^(lead + 1)``: ``C(m, 3)
      (sine/w)^3`` with the lead of 2 (``n >= 2``), ``2 sine / w`` at ``n = 1`` (no lead:
      ``m = 2``, where ``C(2, 3) = 0`` would leave no lag at all);
    * the **sampling bias of its top derivative**: the prefilter is fed a staircase (its
      input is held over the sample), and its top state ``x_d^(n)`` answers the staircase's
      sawtooth about the smooth reference with a ripple of ``w^m/s`` times it, in the same
      phase at every sample: ``x_d^(n)`` at the sample times is off its mean over the sample
      by ``w^m h^2 x_d' / 12``. The control law's feed-forward ``x_d^(n) / B_n`` passes it to
      ``u``, and the error loop (``nu`` decaying at ``k sigma_(n+1)/sigma_n = 4/3 omega``,
      ``e`` at ``omega``, ``n - 1`` times) leaves ``w^m h^2 sine / (16 omega^n)`` of it.

    Measured on the hydraulic plant (native FMUs, the sine at 39.6 rad/s, ``omega`` = 150,
    ``h`` = 0.1 ms): the tracking error is 26 % of the amplitude with ``w = 0.25/h`` (the
    bias 36 % by this estimate), 3.4 % at 1500, 0.7 % at 1000, 0.12 % at 600, 0.35 % at 400
    (the lag), 1.5 % at 250."""
    m = n + 1
    p = (shaping_lead(n) if lead is None else lead) + 1
    lag = math.comb(m, p) * (sine / w) ** p
    bias = w**m * h * h * sine / (16.0 * omega**n)
    return lag, bias


def prefilter_bandwidth(
    n: int, h: float, omega: float, sine: float, lead: int | None = None
) -> float:
    """The prefilter's bandwidth: the one whose two errors (:func:`prefilter_errors`) add up
    to the least, at most ``0.25/h``. Their sum ``C (sine/w)^p + D w^m`` (``p = lead + 1``)
    is least at ``w^(m+p) = p C sine^p / (m D)``: ``p = 3`` with the lead of 2, ``p = 1`` at
    ``n = 1`` (``w^3 = 16 omega / h^2``). ``C`` is never 0: the lead is below ``m``."""
    m = n + 1
    p = (shaping_lead(n) if lead is None else lead) + 1
    c = math.comb(m, p) * sine**p
    d = h * h * sine / (16.0 * omega**n)
    if not (c > 0 and d > 0):
        raise TuneError(f"no prefilter bandwidth for n = {n} with a lead of {p - 1}")
    best = (p * c / (m * d)) ** (1.0 / (m + p))
    return min(best, 0.25 / h)


#: The check's sine uses at most this fraction of the shaping's rate and acceleration
#: limits. It starts at rest at its lowest point (:data:`SINE_PHASE`), so the filter has no
#: moving reference to catch up with: a tenth is margin enough (measured: the shaped sine
#: within 1e-3 of its amplitude after at most 5300 samples on every plant of the study; at
#: the sine's phase 0 it never catches up on three of them at 0.9, nor on the oven at 0.8).
SINE_SHARE = 0.9

#: The phase of the check's sine ``offset + a sin(w t + phase)``: it starts at its lowest
#: point, at rest.
SINE_PHASE = -0.5 * math.pi


def shaped_demand(
    findings: Findings, reference: float, max_rate: float, max_accel: float, y_step: float
) -> float:
    """The largest ``|B_n (u - u_hold)| = |x_d^(n) - sum_j a_(j+1) x_d^(j)|`` a step of
    ``y_step`` asks for through the shaping (limits ``max_rate``, ``max_accel``, the lead
    :data:`SHAPING_LEAD`) and the prefilter ``w^m/(s + w)^m`` (``w = reference``,
    ``m = n + 1``), sampled as the controller runs them (zero-order hold): measured on the
    trajectory, not bounded (the worst-case bounds of :func:`mtn_fmu.shaping.derivative_bounds`
    are several times larger)."""

    n, h = findings.order, findings.sample_time
    m = n + 1
    shaper = TrajectoryShaper(max_rate, max_accel, h)
    lead = SHAPING_LEAD if max_accel > 0 else 0
    c1, c2 = lead_coefficients(lead, m, reference) or (0.0, 0.0)
    # never more samples than the check's step run has (CHECK_SAMPLES): a slow shaping
    # (the bisection's low end) would otherwise ask for millions; the demand peaks in the
    # move's acceleration, at its start
    move = minimum_time(y_step, max_rate, max_accel) + 20.0 * m / reference
    samples = min(round(move / h) + 8, CHECK_SAMPLES) if math.isfinite(move) else CHECK_SAMPLES
    coeffs = hurwitz_from_pole(m + 1, reference)  # (s + w)^m: c_0 .. c_(m-1), 1
    a = np.zeros((m, m))
    a[:-1, 1:] = np.eye(m - 1)
    a[-1, :] = [-c for c in coeffs[:m]]
    b = np.zeros((m, 1))
    b[-1, 0] = reference**m
    ad, bd, *_ = cont2discrete((a, b, np.eye(m), np.zeros((m, 1))), h, "zoh")
    chain = findings.chain
    weights = np.array([0.0, *(-chain[j] for j in range(1, n)), 1.0])[: n + 1]
    state = shaper.start(0.0, y_step)
    x = np.zeros(m)
    peak = 0.0
    for _ in range(samples):
        peak = max(peak, abs(float(weights[1:] @ x[1 : n + 1])))
        nxt = shaper.step(*state, y_step)
        if lead:
            drive = shaper.lead_input(state[0], state[1], nxt[1], c1, c2)
        else:  # the mean of x_s over the sample
            drive = 0.5 * (state[0] + nxt[0])
        x = ad @ x + bd[:, 0] * drive
        state = nxt
    return peak


def shaping_limits(
    findings: Findings, reference: float, budget: float, y_step: float, omega: float
) -> tuple[float, float]:
    """``(max_rate, max_accel)`` of the shaping, so that a step of ``y_step`` asks for the
    input room ``budget`` (``B_n`` times it; the step's demand measured by
    :func:`shaped_demand`) and a sine of ``SINE_AMPLITUDE y_step`` passes at the plant's
    time scale ``omega`` with :data:`SINE_SHARE` of them.

    Where the budget allows more than the sine needs, both limits are scaled up together (a
    faster step). Where it does not, the sine is slowed: to the fastest ``w`` whose limits
    ``(a w, a w^2) / SINE_SHARE`` (``a`` its amplitude) the budget allows, found by
    bisection on ``w`` (slowing it lowers the acceleration it needs as ``w^2``: the sine
    keeps more of its frequency than scaling both limits down together would leave it)."""
    n = findings.order
    amplitude = SINE_AMPLITUDE * y_step / SINE_SHARE
    if n == 1:  # u follows the rate: a rate limiter
        return budget, 0.0

    def limits(w: float) -> tuple[float, float]:
        return amplitude * w, amplitude * w * w

    rate, accel = limits(omega)
    demand = shaped_demand(findings, reference, rate, accel, y_step)
    if demand > budget:
        low, high = 0.0, omega
        for _ in range(40):  # the demand grows with w: the largest w within the budget
            middle = 0.5 * (low + high)
            if shaped_demand(findings, reference, *limits(middle), y_step) <= budget:
                low = middle
            else:
                high = middle
            if high - low < 1e-3 * high:
                break
        return limits(low)
    for _ in range(6):  # the demand is nearly proportional to a common scale of both
        if not demand > 0:
            break
        ratio = budget / demand
        if abs(ratio - 1.0) < 0.02:
            break
        rate, accel = rate * ratio, accel * ratio
        demand = shaped_demand(findings, reference, rate, accel, y_step)
    if demand > budget * 1.05:
        rate, accel = 0.9 * rate, 0.9 * accel
    if rate < limits(omega)[0]:  # the scaling overshot below the sine's own limits
        rate, accel = limits(omega)
    return rate, accel


def _scaled(
    findings: Findings,
    omega: float,
    reference: float,
    y_step: float,
    request: TuneRequest,
    shaping: tuple[float, float] = (0.0, 0.0),
) -> MTNParameters:
    """The defaults scaled to the loop bandwidth ``omega``, the reference bandwidth
    ``reference`` and the identified plant (README, "Commissioning", the rules)."""
    n, b, h = findings.order, findings.input_gain, findings.sample_time
    gains = [b, *(p.input_gain for p in findings.points if p.input_gain > 0)]
    s = omega / DEFAULT_BANDWIDTH
    defaults = MTNParameters()
    rate = defaults.scaling.rate * s
    sigmas = tuple(y_step * rate**i for i in range(n + 1))
    changes: dict[str, FieldValue] = {
        "sample_time": h,
        "differentiator.bandwidth": _observer_bandwidth(findings, omega),
        "reference.bandwidth": reference,
        "reference.max_rate": shaping[0],
        "reference.max_accel": shaping[1],
        "reference.lead": SHAPING_LEAD if shaping[1] > 0 else 0,
        "reference.order": n + 1,
        "filter.theta": defaults.filter.theta / s,
        "estimator.gain": defaults.estimator.gain * s,
        "estimator.ell": defaults.estimator.ell * s,
        "estimator.inv_b_init": 1.0 / b,
        "estimator.a_over_b_init": _prior(findings, y_step),
        # the projection covers the operating points' spread of B_n, and x0.1 .. x10
        "estimator.inv_b_min": 0.1 / max(gains),
        "estimator.inv_b_max": 10.0 / min(gains),
        "control.Lambda": hurwitz_from_pole(n, omega),
        "control.u_min": request.u_min,
        "control.u_max": request.u_max,
        "scaling.z_scale": sigmas,
        "scaling.u_scale": sigmas[n] / b,
    }
    try:
        return MTNParameters().replace(changes)
    except InputError as exc:  # an invalid value the rules made: an internal failure
        raise TuneError(f"the design rules gave an invalid controller: {exc}") from exc


def u_noise(findings: Findings, params: MTNParameters, sigma: float = 1.0) -> float:
    """Standard deviation of ``u`` that white measurement noise of ``sigma`` makes in the
    loop of the identified linear plant with the controller ``params``, weights frozen at
    the prior (the linear observer, the control law (41) and the prior's cancellation), from
    the discrete Lyapunov equation. ``inf`` if that loop is unstable."""

    n, b, h = findings.order, findings.input_gain, findings.sample_time
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = findings.chain
    bv = np.zeros((n, 1))
    bv[-1, 0] = b
    ap, bp, *_ = cont2discrete((a, bv, np.eye(n), np.zeros((n, 1))), h, "zoh")
    f, ell = linear_observer(n, params.differentiator.bandwidth, h)
    f, ell = np.array(f), np.array(ell)
    lam = params.control.coefficients(n)
    sig = params.scaling.sigmas(n)
    u_scale, k = params.scaling.u_scale, params.control.k
    # u = -k u_scale/sigma_n nu - (1/B)(sum Lambda_i e_(i+1)) - sum (a_i/B) e_i, with
    # nu = sum Lambda_i e_i + e_n and 1/B, a_i/B the prior's (the frozen weights)
    inv_b = params.estimator.inv_b_init
    prior = np.array(params.estimator.a_over_b(n))
    g = k * u_scale / sig[n - 1]
    gain = np.zeros(n + 1)
    for i in range(n - 1):
        gain[i] -= g * lam[i]
        gain[i + 1] -= inv_b * lam[i]
    gain[n - 1] -= g
    gain[:n] -= prior
    m = n + (n + 1)
    t = np.zeros((m, m))
    t[:n, :n] = ap
    t[:n, n:] = np.outer(bp[:, 0], gain)
    t[n:, n:] = f
    t[n:, 0] += ell
    if max(abs(np.linalg.eigvals(t))) >= 1.0:
        return math.inf
    noise_in = np.zeros((m, 1))
    noise_in[n:, 0] = ell
    out = np.zeros(m)
    out[n:] = gain
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # near the unit circle (a slow plant pole)
        x = solve_discrete_lyapunov(t, noise_in @ noise_in.T * sigma**2)
    value = float(out @ x @ out)
    return math.sqrt(value) if value >= 0 and math.isfinite(value) else math.inf


def bandwidth_floor(findings: Findings) -> float:
    """The least loop bandwidth the identified plant needs [rad/s]: :data:`UNSTABLE_MARGIN`
    times its fastest unstable pole, and for a plant that settles its own time scale (the
    step test's rise time: a loop slower than the plant open loop is not a design). No
    bandwidth below it is tried."""
    floor = UNSTABLE_MARGIN * findings.unstable_rate
    test = findings.step_test
    if test is not None and test.settled and test.rise_time > 0:
        floor = max(floor, 1.0 / test.rise_time)
    return floor


#: The largest u ripple the noise may make, a fraction of the input range.
NOISE_RIPPLE = 0.05

#: The noise of the check (and the least the design allows for), a fraction of the step.
CHECK_NOISE = 1e-4


def design(findings: Findings, request: TuneRequest, bandwidth: float | None = None) -> Design:
    """The controller for the identified plant at the loop bandwidth ``bandwidth`` (default:
    the largest the sample time and the measured noise allow; README, "Commissioning").

    The reference prefilter's bandwidth is the one whose lag of the check's sine and
    sampling bias of ``x_d^(n)`` add up to the least (:func:`prefilter_bandwidth`); the
    shaping's limits keep a step of ``y_step`` within half the input room with half the
    least identified input gain (:func:`shaping_limits`).

    Raises
    ------
    TuneInputError
        The identified input gain is negative (the drive's sign is the user's).
    TuneError
        The limits cannot hold the output, or no bandwidth both stabilises the plant and
        fits the sample time, or the rules gave an invalid controller (exit code 1).
    """
    n, b, h = findings.order, findings.input_gain, findings.sample_time
    if not b > 0:
        raise TuneInputError(
            f"the identified input gain B_n = {b:.4g} is not positive: the paper assumes "
            "B_n > 0 (drive the input with the opposite sign)"
        )
    limits = {"sample time": SAMPLE_RATIO / h}
    if request.bandwidth is not None:
        limits["requested"] = request.bandwidth
    if bandwidth is not None:
        limits["check"] = bandwidth
    needed = UNSTABLE_MARGIN * findings.unstable_rate  # an unstable pole needs a faster loop
    ratio = MTNParameters().reference.bandwidth / DEFAULT_BANDWIDTH
    peak = _prefilter_peak(n + 1, n)
    omega = min(limits.values())
    y_step = request.y_step if request.y_step is not None else findings.move
    # the input's room for the step's acceleration (above the input that holds the start)
    # and its braking (below the one that holds the end): measured holding inputs
    u_start = findings.holding_input(findings.y0)
    headroom = 0.5 * min(request.u_max - u_start, u_start - request.u_min)
    if y_step is None:  # the largest step the input range allows at this bandwidth, halved,
        # and never one the noise cannot resolve
        y_step = max(
            0.25 * headroom * b / (peak * (ratio * omega) ** n), 1000.0 * findings.noise_std
        )
    if len(findings.holding) >= 2:  # a plant that settles: the inputs measured to hold it
        hold = findings.holding_input(findings.y0 + y_step)
        how = "the measured holding inputs, extrapolated, give"
    else:  # integrating or unstable: the identified model's input at rest there
        hold = findings.u_rest - findings.chain[0] * y_step / b
        how = "the identified model needs"
    if not (request.u_min < hold < request.u_max):
        raise TuneError(
            f"the input range [{request.u_min:g}, {request.u_max:g}] cannot hold the output "
            f"{y_step:g} away from {findings.y0:g} ({how} u = {hold:.4g}): ask for a smaller "
            "y_step or widen u_min/u_max"
        )
    headroom = 0.5 * min(request.u_max - u_start, hold - request.u_min)
    if len(findings.holding) < 2:
        headroom = 0.5 * min(request.u_max - u_start, u_start - request.u_min)
    if not headroom > 0:
        raise TuneError(
            f"no input room for a step of {y_step:g} from {findings.y0:g}: the input holding "
            f"the start is {u_start:.4g} and the end {hold:.4g} in [{request.u_min:g}, "
            f"{request.u_max:g}]; widen the input range"
        )
    b_low = min([p.input_gain for p in findings.points if p.input_gain > 0], default=b)
    # the measured noise (a small floor: quantisation of a noise-free FMU's output): the
    # largest bandwidth whose u ripple from it stays within NOISE_RIPPLE of the input range
    sigma = max(findings.noise_std, 1e-6 * y_step)
    allowed = NOISE_RIPPLE * (request.u_max - request.u_min) / 2.0
    top = omega
    floor = bandwidth_floor(findings)
    while omega > floor and omega > 1e-3 * top:
        trial = _scaled(findings, omega, ratio * omega, y_step, request)
        ripple = u_noise(findings, trial, sigma)
        # an infinite ripple is a loop of the identified model that is unstable at this
        # bandwidth: not the noise's bound (a lower bandwidth is no cure); the check judges
        if ripple <= allowed or math.isinf(ripple):
            break
        omega = max(0.9 * omega, floor)
    if omega < top:
        limits["noise"] = omega
    omega = min(limits.values())
    # the reference: shaped (rate and acceleration limits) so that a step keeps u within
    # its room with half the least identified gain (the check's case x0.5), through a
    # prefilter fast enough not to lag a sine at the plant's own time scale
    reference = prefilter_bandwidth(n, h, omega, plant_time_scale(findings, omega))
    # the room: the step's (above the input holding its start, below the one holding its
    # end) and the sine's around the input holding the middle of the move
    u_mid = findings.holding_input(findings.y0 + 0.5 * y_step)
    room = min(2.0 * headroom, request.u_max - u_mid, u_mid - request.u_min)
    if not room > 0:
        raise TuneError(
            f"no input room around the middle of the move ({findings.y0 + 0.5 * y_step:.4g}, "
            f"held by u = {u_mid:.4g} in [{request.u_min:g}, {request.u_max:g}]): widen the "
            "input range or ask for a smaller y_step"
        )
    shaping = shaping_limits(
        findings, reference, 0.5 * room * b_low, y_step, plant_time_scale(findings, omega)
    )
    del peak
    if omega < needed:
        bound = min(limits, key=limits.__getitem__)
        raise TuneError(
            f"the plant has an unstable pole at +{findings.unstable_rate:.3g} 1/s and needs a "
            f"loop of at least {needed:.3g} rad/s, but the {bound} allows {omega:.3g} rad/s "
            "(a shorter sample_time, or less noise, would allow it)"
        )
    params = _scaled(findings, omega, reference, y_step, request, shaping)
    return Design(ControllerStructure(n=n, t=1), params, omega, reference, y_step, limits, *shaping)
