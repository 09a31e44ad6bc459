"""The experiments on the plant (:func:`identify`): a run at the rest input (noise and
drift); a step test that finds the plant's time scale (held until the output settles; the
cap is a number of samples, a slow plant is sampled longer); doublets sized by it, around
the rest for an integrating or unstable plant, at two points of the move (reached by a
ramped input) for one that settles; then :mod:`~mtn_fmu.commissioning.identification` on
what they measured."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.commissioning.identification import (
    Findings,
    OperatingPoint,
    StepTest,
    _chain_response,
    _doublet,
    _fit_all,
    _fit_chain,
    _lag,
    _noise_std,
    _poles,
)
from mtn_fmu.commissioning.plant import (
    PlantRunner,
)
from mtn_fmu.commissioning.request import (
    DOUBLET,
    TuneError,
    TuneInputError,
    TuneRequest,
)
from mtn_fmu.errors import RunError

__all__ = [
    "AGREEMENT",
    "MAX_SAMPLES",
    "REST_SAMPLES",
    "SETTLED",
    "SampleTimeTooShortError",
    "identify",
]


#: The longest experiment [samples] and the agreement of two successive ones that ends them.
MAX_SAMPLES = 200_000
AGREEMENT = 0.05

#: The rest run [samples]: the output's noise and drift.
REST_SAMPLES = 256

#: A settled output moves by less than this fraction of its change over the last third.
SETTLED = 0.02


#: The share of its range the output keeps away from ``y_min`` and ``y_max``: every
#: experiment ends before the output gets nearer to a limit.
OUTPUT_GUARD = 0.05

#: The share of the output change an input range can hold that a move may use: the loop
#: needs the rest of the range to accelerate and brake.
MOVE_MARGIN = 0.9


def drifting(response: NDArray[np.float64]) -> bool:
    """Whether a step response that has not settled drifts (an integrator, an unstable
    plant: it moves at least as fast over its last third as over its middle third) rather
    than settles slowly (slower and slower)."""
    k = len(response) - 1
    if k < 6:
        return False
    middle = float(response[2 * k // 3] - response[k // 3])
    last = float(response[k] - response[2 * k // 3])
    return middle != 0.0 and last / middle >= 0.8


class SampleTimeTooShortError(RunError):
    """The plant does not settle within :data:`MAX_SAMPLES`: a longer sample time is needed."""


def _step_test(
    runner: PlantRunner,
    request: TuneRequest,
    y0: float,
    noise: float,
    amplitude: float,
    limit: float,
    bounds: tuple[float, float] = (-math.inf, math.inf),
) -> StepTest:
    """Hold ``u_rest + amplitude`` from the initial state until the output settles (moves by
    less than :data:`SETTLED` of its change over the last third of the run, the change well
    above the noise), leaves ``limit`` away from ``y0`` or the output range ``bounds`` (the
    run ends there: the output goes no further), or the run reaches :data:`MAX_SAMPLES`."""
    h = runner.h

    def stop(k: int, y: NDArray[np.float64]) -> bool:
        d = y - y0
        if not np.all(np.isfinite(d)) or abs(d[-1]) > limit:
            return True
        if not bounds[0] < y[-1] < bounds[1]:
            return True
        if k < 256 or not abs(d[-1]) > 20.0 * noise:
            return False
        tail = d[2 * k // 3 :]
        return float(np.max(tail) - np.min(tail)) < SETTLED * abs(d[-1])

    y = runner.run(np.full(MAX_SAMPLES, request.u_rest + amplitude), stop)
    d = y - y0
    finite = d[np.isfinite(d)]
    k = len(finite) - 1
    change = float(finite[-1]) if k > 0 else 0.0
    tail = finite[2 * k // 3 :] if k >= 256 else finite
    settled = (
        k >= 256
        and abs(change) > 20.0 * noise
        and abs(change) <= limit
        and bounds[0] < y0 + change < bounds[1]
        and float(np.max(tail) - np.min(tail)) < SETTLED * abs(change)
    )
    if settled:
        final = float(np.mean(finite[5 * k // 6 :]))
        rise = h * float(np.argmax(np.abs(finite) >= 0.63 * abs(final)))
        outside = np.nonzero(np.abs(finite - final) > 0.05 * abs(final))[0]
        settle = h * float(outside[-1] + 1) if len(outside) else h
        return StepTest(amplitude, True, final, max(rise, h), max(settle, rise, h), k * h, finite)
    reach = 0.5 * min(limit, float(np.max(np.abs(finite)))) if k > 0 else 0.0
    rise = h * float(np.argmax(np.abs(finite) >= reach)) if reach > 0 else k * h
    return StepTest(amplitude, False, change, max(rise, h), k * h, k * h, finite)


def _begin(runner: PlantRunner, experiment: str) -> None:
    """Name the experiment that runs next (in a plant failure's message) and, with a
    clock, check the run's budget and print a progress line for it."""
    runner.experiment = experiment
    if runner.clock is not None:
        runner.clock.enter(f"  {experiment} ...")


def _output_bounds(request: TuneRequest, y0: float) -> tuple[float, float]:
    """The output range the experiments keep to: ``[y_min, y_max]`` less
    :data:`OUTPUT_GUARD` of it at each end (``y0`` must be inside it), or unbounded."""
    lo = -math.inf if request.y_min is None else request.y_min
    hi = math.inf if request.y_max is None else request.y_max
    if not lo < y0 < hi:
        raise TuneInputError(
            f"the output at rest, {y0:.6g}, is outside the safe output range "
            f"[{lo:g}, {hi:g}] (y_min, y_max)"
        )
    guard = OUTPUT_GUARD * (hi - lo) if math.isfinite(hi - lo) else 0.0
    lo, hi = lo + guard, hi - guard
    if not lo < y0 < hi:
        raise TuneInputError(
            f"the output at rest, {y0:.6g}, is within {OUTPUT_GUARD:.0%} of a limit of the "
            f"safe output range [{request.y_min:g}, {request.y_max:g}] (y_min, y_max): widen it"
        )
    return lo, hi


def _check_reach(
    runner: PlantRunner,
    request: TuneRequest,
    y0: float,
    noise: float,
    test: StepTest,
    move: float,
    bounds: tuple[float, float],
) -> None:
    """Refuse, right after the step test, a move the input range cannot hold: where the
    step test's static gain says the range holds less than the move, a step to the end of
    the range measures what it holds; the move may use :data:`MOVE_MARGIN` of that.

    Raises
    ------
    TuneError
        The input range holds less than ``move / MOVE_MARGIN``.
    """
    gain = test.static_gain or 0.0
    if gain == 0.0:
        return
    # the move is upwards: the input goes towards u_max for a positive gain
    end = request.u_max if gain > 0 else request.u_min
    linear = abs(gain * (end - request.u_rest))
    if move <= MOVE_MARGIN * linear:
        return
    _begin(runner, "the step test to the end of the input range")
    full = _step_test(runner, request, y0, noise, end - request.u_rest, 2.0 * move, bounds)
    if not full.settled:  # past twice the move, or still moving: it holds more
        return
    reach = abs(full.change)
    if move <= MOVE_MARGIN * reach:
        return
    raise TuneError(
        f"the input range [{request.u_min:g}, {request.u_max:g}] holds the output at most "
        f"{reach:.4g} away from {y0:.4g} (a step to u = {end:g} settled there; the step "
        f"test's static gain {gain:.4g}): the move y_step = {move:g} needs more than "
        f"{MOVE_MARGIN:.0%} of it. Ask for a y_step of at most {MOVE_MARGIN * reach:.4g}, "
        "or widen u_min/u_max"
    )


def _refine(
    fit: tuple[int, tuple[float, ...], float, dict[int, float]],
    d: NDArray[np.float64],
    v: NDArray[np.float64],
    count: int,
    h: float,
    fixed_order: bool,
) -> tuple[int, tuple[float, ...], float, dict[int, float]]:
    """The fitted chain form made usable: a stable real pole faster than the observer can
    follow (0.25 / h) is a lag the loop need not model (one integrator less: the relative
    degree at the loop's time scale); an unstable pole too slow to have shown in the
    experiment is the static term a_1 left undetermined (fitted without it instead)."""
    order, chain, gain, errors = fit
    errors = dict(errors)
    poles = _poles(chain)
    lam = 4.0 / (count * h)
    while not fixed_order and order > 1 and _lag(poles) > 0.25 / h:
        order -= 1
        chain, gain, errors[order] = _fit_chain(d, v, order, h, lam)
        poles = _poles(chain)
    length = len(v) * h
    if any(0 < p.real < 0.2 / length for p in poles):
        chain, gain, errors[order] = _fit_chain(d, v, order, h, lam, False)
    return order, chain, gain, errors


def _doublets(
    runner: PlantRunner,
    request: TuneRequest,
    u_op: float,
    lead_in: NDArray[np.float64] | None,
    amplitude: float,
    limit: float,
    orders: Sequence[int],
    first: int,
    longest: int,
    noise: float,
    bounds: tuple[float, float] = (-math.inf, math.inf),
) -> tuple[Any, ...] | None:
    """Doublets ``+a, -a`` of ``count`` samples each then ``u_op`` for ``4 count``, after
    the input ``lead_in`` (from rest to ``u_op``; ``None``: none); ``count`` doubles from
    ``first`` up to ``longest`` while the response (the difference from a run at ``u_op``
    alone) stays within ``limit``; without a step to size them by, until two successive
    experiments agree. The last one within that, as ``(base, v, d, count, fit)``, or ``None``."""
    h = runner.h
    count = first
    lead = 0 if lead_in is None else len(lead_in)
    _begin(runner, f"the doublets of {amplitude:.4g} around u = {u_op:.4g}")
    base_all = None
    if lead_in is not None:
        base_all = runner.run(np.concatenate([lead_in, np.full(6 * longest, u_op)]))
    chosen: tuple[Any, ...] | None = None
    previous: tuple[Any, ...] | None = None
    while count <= longest:
        total = 6 * count
        v = _doublet(count, amplitude, total)
        if base_all is not None:
            base = base_all[lead : lead + total + 1]
            y = runner.run(np.concatenate([lead_in, u_op + v]))[lead:]
        else:
            base = runner.run(np.full(total, u_op))
            y = runner.run(u_op + v)
        if len(y) < total + 1 or len(base) < total + 1:  # ended part way (past the safe
            break  # output range, or FMI 3.0's terminate): treated as leaving the range
        if not np.all((bounds[0] < y) & (y < bounds[1])):
            break  # the output left the safe range: the last one that did not is taken
        d = y - base
        if not np.all(np.isfinite(d)) or float(np.max(np.abs(d))) > limit:
            break  # as large as it may get: the last one that was not is the experiment
        peak = float(np.max(np.abs(d)))
        if peak > 20.0 * noise and np.any(d):
            fit = _fit_all(d, v, orders, h, 4.0 / (count * h))
            current = (base, v, d, count, fit)
            chosen = current
            # without a step to size them by, two experiments that agree end the series;
            # with one, the largest within the limit is taken (the response then reaches
            # the speeds of a step, where a friction's slope at rest no longer rules)
            if previous is not None and request.y_step is None:
                _, _, gain_a, err_a = previous[4]
                order, _, gain_b, err_b = fit
                agree = previous[4][0] == order and abs(gain_b / gain_a - 1.0) < AGREEMENT
                if agree and err_a[previous[4][0]] < 0.05 and err_b[order] < 0.05:
                    break
            previous = current
        count *= 2
    return chosen


def identify(runner: PlantRunner, request: TuneRequest) -> Findings:
    """Experiments and the identified chain form (see the module docstring).

    1. A run at the rest input: the output's noise and drift.
    2. The **step test** (:func:`_step_test`): a step of :data:`DOUBLET` of the input's
       room on its larger side (a one-sided range: into it), held until the output settles;
       its rise time is the plant's time scale, and every later experiment is sized by it.
       Without ``--y-step`` the move is derived here: for a plant that settles, the change
       that a step of 80 % of the room holds, halved (or the first step's change if that
       one does not settle); it is never below 1000 times the noise.
    3. **Doublets** (:func:`_doublets`), ``+a, -a`` for ``T`` each, then ``4 T`` at the held
       input; ``T`` doubles from the sample time until the response (the difference from a
       run at the held input alone: what drifts cancels, to first order) reaches a quarter
       of the move (half, around rest), or two experiments agree, up to twice the settling
       time (four times the rise time, around rest). A plant that settles is identified at
       **two points of the move**, a quarter and three quarters of the way, each reached by
       holding the input the step test's static gain says for it for 1.5 settling times
       (secant: the second from the first); the model of the design is their geometric mean
       in ``B_n`` and mean in ``a_i``, the report gives the spread. An integrating or
       unstable plant (it does not settle) is identified around its rest.

    Every input stays inside ``[u_min, u_max]``: the runner clips, and the amplitudes fit
    the room around the held input.

    Raises
    ------
    TuneError
        The plant does not respond to the doublets (no gain, or only noise).
    SampleTimeTooShortError
        The step test does not settle, and the output has not moved half its limit, within
        :data:`MAX_SAMPLES` (a longer sample time is needed).
    """
    h = runner.h
    u0 = request.u_rest
    span = request.u_max - request.u_min
    _begin(runner, "the rest run")
    rest = runner.run(np.full(REST_SAMPLES, u0))
    noise = _noise_std(rest)
    y0 = float(rest[0])
    bounds = _output_bounds(request, y0)
    runner.bounds = bounds  # every run ends at the first sample past them
    orders = [request.order] if request.order is not None else [1, 2, 3, 4]
    up, down = request.u_max - u0, u0 - request.u_min
    room = max(up, down)
    direction = 1.0 if up >= down else -1.0
    move = request.y_step
    limit = 2.0 * move if move is not None else math.inf
    _begin(runner, "the step test")
    test = _step_test(runner, request, y0, noise, direction * DOUBLET * room, limit, bounds)
    at_bound = not bounds[0] < y0 + test.change < bounds[1]
    if (
        not test.settled
        and not at_bound
        and test.length >= MAX_SAMPLES * h
        and not (abs(test.change) >= 0.5 * limit)
    ):
        if not (math.isinf(limit) and abs(test.change) > 20.0 * noise):
            raise SampleTimeTooShortError(test.length)
        if not drifting(test.response):  # slower and slower: a slow plant, sample longer
            raise SampleTimeTooShortError(test.length)
    if not test.settled and request.y_min is None and request.y_max is None and move is None:
        raise TuneError(
            f"the output does not settle at a constant input: it moved {test.change:.4g} from "
            f"{y0:.4g} in {test.length:.4g} s of the step test (u = {u0 + test.amplitude:.4g}) "
            "and was still moving (an integrating or unstable plant); give the safe output "
            "range y_min/y_max (every experiment then stops before it) or a y_step"
        )
    no_range = request.y_min is None and request.y_max is None
    if not test.settled and no_range and runner.clock is not None:
        runner.clock.say(
            f"  the output does not settle (an integrating or unstable plant): the experiments "
            f"keep within 2 y_step = {limit:g} of {y0:.4g}; y_min/y_max give a safe range"
        )
    derived = move is None
    if derived and test.settled:
        _begin(runner, "the step test at 80 % of the input range")
        big = _step_test(runner, request, y0, noise, direction * 0.8 * room, math.inf, bounds)
        held = big.change if big.settled else test.change
        move = max(0.5 * abs(held), 1000.0 * noise)
        if bounds[1] < math.inf:
            move = min(move, 0.5 * (bounds[1] - y0))
    elif derived and bounds[1] < math.inf:  # an integrator within a safe range: half of it
        move = 0.5 * (bounds[1] - y0)
    if move is not None and bounds[1] < math.inf and y0 + move > bounds[1]:
        raise TuneInputError(
            f"the move y_step = {move:g} from the output at rest {y0:.4g} leaves the safe "
            f"output range (its guard at {bounds[1]:.4g}, y_max = {request.y_max:g}): ask for "
            "a smaller y_step or a larger y_max"
        )
    if test.settled and move is not None and not derived:
        _check_reach(runner, request, y0, noise, test, move, bounds)
    holding: list[tuple[float, float]] = []
    if abs(float(rest[-1]) - y0) <= max(20.0 * noise, 1e-9 * max(1.0, abs(y0))):
        holding.append((y0, u0))
    points: list[OperatingPoint] = []
    chosen_first: tuple[Any, ...] | None = None
    if test.settled and move is not None:
        gain = test.static_gain or 1.0
        # to each point: a ramp over one settling time (no overshoot past it, over the top
        # of a gravity arm), then 1.5 settling times held
        ramp = max(32, math.ceil(test.settle_time / h))
        hold = max(64, math.ceil(1.5 * test.settle_time / h))
        first = max(4, 2 ** math.floor(math.log2(max(test.rise_time / (8.0 * h), 1.0))))
        longest = max(
            first, min((MAX_SAMPLES - ramp - hold) // 6, math.ceil(2.0 * test.settle_time / h))
        )
        margin = 0.1 * span
        found_all = []
        for fraction in (0.25, 0.75):
            target = y0 + fraction * move
            u_op = u0 + (target - y0) / gain
            u_op = min(max(u_op, request.u_min + margin), request.u_max - margin)
            amplitude = min(
                DOUBLET * span / 2.0, 0.8 * (u_op - request.u_min), 0.8 * (request.u_max - u_op)
            )
            lead_in = np.concatenate([np.linspace(u0, u_op, ramp), np.full(hold, u_op)])
            found = _doublets(
                runner, request, u_op, lead_in, amplitude, 0.25 * move, orders, first, longest,
                noise, bounds,
            )  # fmt: skip
            if found is None:
                raise TuneError(
                    f"the plant does not respond to input doublets of {amplitude:g} around "
                    f"u = {u_op:.4g} above its noise ({noise:.3g})"
                )
            found_all.append((u_op, amplitude, found))
        # one relative degree for the plant: the lowest that a point found
        common = min(found[4][0] for _, _, found in found_all)
        for u_op, amplitude, (base, v, d, count, fit) in found_all:
            if fit[0] != common:
                lam = 4.0 / (count * h)
                chain_c, gain_c, error_c = _fit_chain(d, v, common, h, lam)
                fit = (common, chain_c, gain_c, {**fit[3], common: error_c})
            order, chain, b, errors = _refine(
                fit, d, v, count, h, bool(points) or request.order is not None
            )
            common = order
            points.append(
                OperatingPoint(
                    float(base[0]), u_op, order, b, chain, _poles(chain), errors[order],
                    (amplitude, count * h),
                )
            )  # fmt: skip
            holding.append((float(base[-1]), u_op))
            if chosen_first is None:
                chosen_first = (base, v, d, count, (order, chain, b, errors))
    else:
        amplitude = DOUBLET * span / 2.0
        amplitude = min(amplitude, 0.8 * up, 0.8 * down) if min(up, down) > 0 else amplitude
        longest = max(4, min(MAX_SAMPLES // 6, math.ceil(4.0 * test.rise_time / h)))
        half = 0.5 * move if move is not None else math.inf
        found = _doublets(
            runner, request, u0, None, amplitude, half, orders, 4, longest, noise, bounds
        )
        if found is None:
            raise TuneError(
                f"the plant does not respond to input doublets of {amplitude:g} above its noise "
                f"({noise:.3g}) before its output leaves half the step"
            )
        base, v, d, count, fit = found
        order, chain, b, errors = _refine(fit, d, v, count, h, request.order is not None)
        points.append(
            OperatingPoint(
                y0, u0, order, b, chain, _poles(chain), errors[order], (amplitude, count * h)
            )
        )
        chosen_first = (base, v, d, count, (order, chain, b, errors))
    base, v, d, count, (order, chain, gain, errors) = chosen_first
    if len(points) > 1:
        gains = [p.input_gain for p in points]
        if all(g > 0 for g in gains):
            gain = float(math.exp(np.mean(np.log(gains))))
        chain = tuple(float(c) for c in np.mean([p.chain for p in points], axis=0))
    if not (math.isfinite(gain) and gain != 0):
        raise TuneError(f"the identified input gain is {gain!r}")
    return Findings(
        sample_time=h,
        y0=y0,
        u_rest=u0,
        order=order,
        input_gain=gain,
        chain=chain,
        poles=_poles(chain),
        noise_std=noise,
        fit_error=errors,
        doublet=(points[0].doublet[0], count * h),
        restore=runner.restore,
        runs=runner.instances if runner.restore == "instance" else runner.runs,
        doublet_input=v,
        response=d,
        model_response=_chain_response(chain, gain, v, h),
        step_test=test,
        move=move,
        move_derived=derived and move is not None,
        points=tuple(points),
        holding=tuple(holding),
        input_span=runner.applied,
        experiment_time=runner.samples * h,
    )
