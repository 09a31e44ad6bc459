"""Commissioning a plant FMU: experiments on it, a controller designed from them, checked in
co-simulation (``mtn-fmu tune``).

The plant is a black box: :func:`tune` knows only the FMU, the connections and the user's
limits (:class:`TuneRequest`). It

1. **experiments** on the plant from its initial state each time (FMU state get/set where
   the FMU supports it, a fresh instance where it does not), every input clipped to
   ``[u_min, u_max]``: a run at the rest input (noise and drift); a step test that finds
   the plant's time scale (held until the output settles; the cap is a number of samples,
   a slow plant is sampled longer); doublets sized by it, around the rest for an
   integrating or unstable plant, at two points of the move (reached by a ramped input)
   for one that settles (:func:`identify`);
2. **identifies** from the responses to the doublets the chain form (7) of the paper
   linearised there, ``d^n y/dt^n = a_1 y + .. + a_n y^(n-1) + B_n u``, by least squares
   on state-variable-filtered signals (Young 1981), for each order ``n`` in turn; the
   relative degree is the lowest order that explains the response (:class:`Findings`,
   one :class:`OperatingPoint` per point, their spread);
3. **designs** the controller (:func:`design`): the package defaults, which are tuned for the
   paper's plant at the loop bandwidth ``omega_c = 150`` rad/s, scaled in time by
   ``omega_c`` and in the input by ``B_n``; ``omega_c`` is the largest bandwidth the sample
   time and the measured noise allow; the reference shaped (``reference.max_rate``,
   ``reference.max_accel``, ``reference.lead``: :mod:`mtn_fmu.shaping`) so that a step of
   ``y_step`` keeps ``u`` in its room with half the gain, the prefilter between its lag of
   a sine at the plant's time scale and the sampling bias of its top derivative (README,
   "Commissioning");
4. **checks** the design in co-simulation against the plant FMU (:func:`check`): a step of
   ``y_step`` (its error after settling within 1 % of it), a sine of ``0.4 y_step`` at the
   plant's time scale (its error after the transient within 10 % of its amplitude), ``u``
   at its limit on at most 1 % of the samples where the reference moves, and the
   robustness cases of the margins study that do not need the plant's constants:
   measurement noise, a sample of extra delay, the plant's input gain times 0.5 and 2
   (through a scaled drive). A design that fails is retried at a lower bandwidth; the one
   that passed most runs is kept; if none passes, the result says what failed.

:func:`write_tuned_parameters` writes the result as a TOML file of FMU parameter values by
name (with the findings and the check's figures in a ``[tune]`` table), which ``mtn-fmu
cosim --parameters``, scenario files, ``mtn-fmu sweep`` and ``mtn-fmu build --parameters``
read with :func:`mtn_fmu.parameter_file.read_parameter_file`.

References
----------
P. C. Young, "Parameter estimation for continuous-time models - a survey", Automatica 17
(1981) 23-39 (state-variable filters).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.parameter_file import toml_value
from mtn_fmu.parameters import ControllerStructure, MTNParameters, hurwitz_from_pole

__all__ = [
    "DEFAULT_BANDWIDTH",
    "CheckRun",
    "Design",
    "Findings",
    "TuneError",
    "TuneInputError",
    "TuneRequest",
    "TuneResult",
    "check",
    "design",
    "identify",
    "tune",
    "write_tuned_parameters",
]

ParameterValue = float | int | bool | str

#: The loop bandwidth the package defaults are tuned for on the paper's plant (the error
#: poles); every rate of the design scales with it (see :func:`design`).
DEFAULT_BANDWIDTH = 150.0

#: ``omega_c h`` of the defaults (150 rad/s at 0.1 ms): the observer's poles are then at
#: ``exp(-0.25)``, 16.7 times the loop bandwidth; a larger ``omega_c h`` is not designed.
SAMPLE_RATIO = 0.015

#: How many times its fastest unstable pole a loop must be to hold an unstable plant.
UNSTABLE_MARGIN = 3.0

#: The doublet's amplitude, a fraction of the input range: large enough to move a plant
#: against its static friction, small enough to stay near the initial state.
DOUBLET = 0.3


class TuneInputError(ValueError):
    """Unusable input: a missing or refusing FMU, an unknown variable, limits that cannot
    hold the output (exit code 2)."""


class TuneError(RuntimeError):
    """The experiments could not identify the plant (exit code 1)."""


@dataclass(frozen=True)
class TuneRequest:
    """What the user gives: the plant, the connections, the limits, optional wishes.

    Attributes
    ----------
    plant_fmu : Path
        An FMI 2.0 or 3.0 co-simulation FMU.
    output, input : str
        The plant output fed back as ``y`` and the plant input ``u`` drives.
    u_min, u_max : float
        The input range; every experiment and the design stay within it.
    y_step : float, optional
        The size of the reference steps to design and check for (in the output's unit);
        default: the largest the input range allows at the chosen bandwidth, halved.
    bandwidth : float, optional
        The wanted loop bandwidth ``omega_c`` [rad/s]; default: the largest allowed.
    sample_time : float, optional
        The controller's sample time (and communication step); default: the plant FMU's
        ``DefaultExperiment`` step size, or smaller if the plant's unstable poles need it.
    order : int, optional
        The relative degree ``n``; default: found by the experiments.
    plant_parameters : tuple of (name, value)
        Start values for the plant FMU (the plant as it will be run).
    """

    plant_fmu: Path
    output: str = "y"
    input: str = "u"
    u_min: float = -1.0
    u_max: float = 1.0
    y_step: float | None = None
    bandwidth: float | None = None
    sample_time: float | None = None
    order: int | None = None
    plant_parameters: tuple[tuple[str, ParameterValue], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "plant_fmu", Path(self.plant_fmu))
        object.__setattr__(self, "plant_parameters", tuple(self.plant_parameters))

        def need(ok: bool, text: str) -> None:
            if not ok:
                raise TuneInputError(text)

        need(
            all(math.isfinite(v) for v in (self.u_min, self.u_max)) and self.u_min < self.u_max,
            f"--u-min must be below --u-max, both finite, got {self.u_min!r}, {self.u_max!r}",
        )
        for name in ("y_step", "bandwidth", "sample_time"):
            v = getattr(self, name)
            need(
                v is None or (math.isfinite(v) and v > 0),
                f"--{name.replace('_', '-')} must be a finite number > 0, got {v!r}",
            )
        need(
            self.order is None or (isinstance(self.order, int) and 1 <= self.order <= 5),
            f"--order must be an integer in 1..5, got {self.order!r}",
        )
        need(bool(self.output) and bool(self.input), "the connections must name variables")

    @property
    def u_rest(self) -> float:
        """The input at rest for the experiments: 0 if the range holds it, else its middle."""
        return 0.0 if self.u_min <= 0.0 <= self.u_max else 0.5 * (self.u_min + self.u_max)


# --------------------------------------------------------------------------------------
# running the plant open loop


class PlantRunner:
    """The plant FMU (FMI 2.0 or 3.0 co-simulation) driven open loop, each run from its
    initial state.

    ``restore`` is ``"state"`` when the FMU can get and set its state (one instance, its
    initial state set back before each run), else ``"instance"`` (a fresh instance each run).
    The instances are made as :func:`mtn_fmu.cosim.cosimulate` makes them, their start values
    set as it sets them (typed, checked), so both versions run the same experiments.
    """

    def __init__(self, request: TuneRequest, step_size: float) -> None:
        from fmpy import extract, read_model_description

        from mtn_fmu.cosim import _is_pythonfmu, _needed

        path = request.plant_fmu
        if not path.is_file():
            raise TuneInputError(f"FMU not found: {path}")
        try:
            md = read_model_description(str(path), validate=True)
        except Exception as exc:  # a zip without a model description, invalid XML, ...
            raise TuneInputError(f"{path} is not a valid FMU: {exc}") from exc
        if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
            raise TuneInputError(f"{path} is not an FMI 2.0 or 3.0 co-simulation FMU")
        self.description = md
        #: the FMI version, 2 or 3
        self.version = 2 if md.fmiVersion == "2.0" else 3
        real = "Real" if self.version == 2 else "Float64"  # FMI 3.0's Real is Float64
        variables = {v.name: v for v in md.modelVariables}
        for name, role in ((request.output, "output"), (request.input, "input")):
            var = variables.get(name)
            if var is None or var.causality != role or var.type != real:
                listed = [n for n, v in variables.items() if v.causality == role]
                raise TuneInputError(
                    f"{path.name} has no Real {role} {name!r}; its {role}s are: "
                    + (", ".join(listed) or "none")
                )
        for name, _ in request.plant_parameters:
            if name not in variables or variables[name].causality != "parameter":
                raise TuneInputError(f"{path.name} has no parameter {name!r}")
        self.vr_out = variables[request.output].valueReference
        self.vr_in = variables[request.input].valueReference
        self.refs = {n: (v.valueReference, v.type) for n, v in variables.items()}
        self.request = request
        self.h = step_size
        self.unzipped = Path(extract(str(path), include=_needed))
        # PythonFMU's runtime dereferences its resource file unchecked (see cosim._load)
        script = self.unzipped / "resources" / "slavemodule.txt"
        if _is_pythonfmu(self.unzipped, md) and not script.is_file():
            shutil.rmtree(self.unzipped, ignore_errors=True)
            raise TuneInputError(f"{path} is a Python FMU without resources/slavemodule.txt")
        self.restore = "state" if md.coSimulation.canGetAndSetFMUstate else "instance"
        # FMPy's names of the state calls: fmi2GetFMUstate, fmi3GetFMUState
        self._state = "FMUstate" if self.version == 2 else "FMUState"
        self.instances = 0
        self._fmu: Any = None
        self._initial: Any = None
        #: the FMU's log messages since its last instance was made
        self.log: list[str] = []
        #: the least and largest input applied to the plant in any run (inside the range)
        self.applied = (math.inf, -math.inf)
        #: the samples run, over all experiments, and the runs
        self.samples = 0
        self.runs = 0

    def _instantiate(self) -> Any:
        from mtn_fmu.cosim import FmuLoadError, _Fmu, _instantiate, _set_parameters

        self.log = []
        name = f"plant{self.instances}"
        try:
            fmu = _instantiate(self.description, self.unzipped, name, self.log)
        except FmuLoadError as exc:  # no binary for this platform, or instantiate failed
            raise TuneInputError(f"the plant FMU refuses to start: {exc}") from exc
        try:
            if self.version == 2:
                fmu.setupExperiment(startTime=0.0)
                fmu.enterInitializationMode()
            else:
                fmu.enterInitializationMode(startTime=0.0)
            loaded = _Fmu(self.request.plant_fmu, self.description, fmu, self.refs, self.unzipped)
            _set_parameters(loaded, dict(self.request.plant_parameters))
            fmu.exitInitializationMode()
        except FmuLoadError as exc:  # a start value of the wrong type: the user's, not the FMU's
            fmu.freeInstance()
            raise TuneInputError(str(exc)) from exc
        except Exception as exc:  # FMPy's FMICallException: the FMU refused a call
            fmu.freeInstance()
            detail = "; ".join(m for m in self.log if "[ERROR]" in m or "[FATAL]" in m)
            raise TuneInputError(
                f"the plant FMU refuses to start: {exc}" + (f" ({detail})" if detail else "")
            ) from exc
        self.instances += 1
        return fmu

    def run(
        self,
        u: NDArray[np.float64],
        stop: Callable[[int, NDArray[np.float64]], bool] | None = None,
    ) -> NDArray[np.float64]:
        """``y`` at the points ``0 .. len(u)``: ``u[k]`` held over ``[t_k, t_k+1)``. A run
        that the plant refuses part way (or, FMI 3.0, asks to terminate) returns what it
        recorded, then NaN.

        ``u`` is clipped to ``[u_min, u_max]`` (no experiment leaves the range; what was
        applied is kept in :attr:`applied`). ``stop(k, y)``, asked every 64 samples with
        the output so far (``y[:k + 1]``), ends the run early: the result is then
        ``y[:k + 1]``."""
        req = self.request
        self.runs += 1
        u = np.clip(np.asarray(u, dtype=float), req.u_min, req.u_max)
        if len(u):
            self.applied = (
                min(self.applied[0], float(u.min())),
                max(self.applied[1], float(u.max())),
            )
        if self._fmu is None or self.restore == "instance":
            self.close()
            self._fmu = self._instantiate()
            if self.restore == "state":
                self._initial = getattr(self._fmu, f"get{self._state}")()
        else:
            getattr(self._fmu, f"set{self._state}")(self._initial)
        fmu, h, v3 = self._fmu, self.h, self.version == 3
        get, set_ = (fmu.getFloat64, fmu.setFloat64) if v3 else (fmu.getReal, fmu.setReal)
        y = np.full(len(u) + 1, np.nan)
        try:
            y[0] = get([self.vr_out])[0]
            for k, value in enumerate(u):
                set_([self.vr_in], [float(value)])
                done = fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
                if v3 and done[1]:  # terminateSimulation: the state at t_k+1 is not valid
                    self.close()
                    return y
                y[k + 1] = get([self.vr_out])[0]
                self.samples += 1
                if stop is not None and (k + 1) % 64 == 0 and stop(k + 1, y[: k + 2]):
                    return y[: k + 2]
        except Exception:  # the plant refused a step (a diverging response): keep the record
            self.close()
        return y

    def close(self) -> None:
        if self._fmu is not None:
            try:
                if self._initial is not None:
                    getattr(self._fmu, f"free{self._state}")(self._initial)
                self._fmu.terminate()
            except Exception:  # a refused step may have left it unable to terminate
                pass
            self._fmu.freeInstance()
            self._fmu, self._initial = None, None

    def dispose(self) -> None:
        """Free the instance and remove the unzipped FMU."""
        self.close()
        shutil.rmtree(self.unzipped, ignore_errors=True)

    def __enter__(self) -> PlantRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.dispose()


# --------------------------------------------------------------------------------------
# identification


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
    from scipy.signal import cont2discrete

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
    from scipy.signal import cont2discrete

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
    for _ in range(order):
        if not keep:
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
MAX_SAMPLES = 200_000
AGREEMENT = 0.05

#: The rest run [samples]: the output's noise and drift.
REST_SAMPLES = 256

#: A settled output moves by less than this fraction of its change over the last third.
SETTLED = 0.02


class SampleTimeTooShortError(Exception):
    """The plant does not settle within :data:`MAX_SAMPLES`: a longer sample time is needed."""


def _step_test(
    runner: PlantRunner,
    request: TuneRequest,
    y0: float,
    noise: float,
    amplitude: float,
    limit: float,
) -> StepTest:
    """Hold ``u_rest + amplitude`` from the initial state until the output settles (moves by
    less than :data:`SETTLED` of its change over the last third of the run, the change well
    above the noise), leaves ``limit`` away from ``y0``, or the run reaches
    :data:`MAX_SAMPLES`."""
    h = runner.h

    def stop(k: int, y: NDArray[np.float64]) -> bool:
        d = y - y0
        if not np.all(np.isfinite(d)) or abs(d[-1]) > limit:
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
) -> tuple[Any, ...] | None:
    """Doublets ``+a, -a`` of ``count`` samples each then ``u_op`` for ``4 count``, after
    the input ``lead_in`` (from rest to ``u_op``; ``None``: none); ``count`` doubles from
    ``first`` up to ``longest`` while the response (the difference from a run at ``u_op``
    alone) stays within ``limit``; without a step to size them by, until two successive
    experiments agree. The last one within that, as ``(base, v, d, count, fit)``, or ``None``."""
    h = runner.h
    count = first
    lead = 0 if lead_in is None else len(lead_in)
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
        if len(y) < len(base):  # refused part way: treated as leaving the range
            break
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
    rest = runner.run(np.full(REST_SAMPLES, u0))
    noise = _noise_std(rest)
    y0 = float(rest[0])
    orders = [request.order] if request.order is not None else [1, 2, 3, 4]
    up, down = request.u_max - u0, u0 - request.u_min
    room = max(up, down)
    direction = 1.0 if up >= down else -1.0
    move = request.y_step
    limit = 2.0 * move if move is not None else math.inf
    test = _step_test(runner, request, y0, noise, direction * DOUBLET * room, limit)
    if (
        not test.settled
        and test.length >= MAX_SAMPLES * h
        and not (abs(test.change) >= 0.5 * limit)
    ):
        if math.isinf(limit) and abs(test.change) > 20.0 * noise:
            pass  # moving steadily without a limit to reach: integrating, sized by the run
        else:
            raise SampleTimeTooShortError(test.length)
    derived = move is None
    if derived and test.settled:
        big = _step_test(runner, request, y0, noise, direction * 0.8 * room, math.inf)
        held = big.change if big.settled else test.change
        move = max(0.5 * abs(held), 1000.0 * noise)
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
                noise,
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
        found = _doublets(runner, request, u0, None, amplitude, half, orders, 4, longest, noise)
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


# --------------------------------------------------------------------------------------
# design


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
        from controller_fmu.variables import parameter_values

        return parameter_values(self.params, self.structure)


def _prefilter_peak(order: int, derivative: int) -> float:
    """``max |d^derivative/dt^derivative|`` of the unit step response of ``1/(s + 1)^order``."""
    from scipy.signal import lti, step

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


def prefilter_errors(n: int, h: float, omega: float, sine: float, w: float) -> tuple[float, float]:
    """The two errors the prefilter ``w^m/(s + w)^m`` (``m = n + 1``, the lead
    :data:`SHAPING_LEAD`) makes on a sine at ``sine`` rad/s tracked by the loop at ``omega``
    at the sample time ``h``, each a fraction of the sine's amplitude:

    * its **lag**: with the lead the first terms of ``(1 + s/w)^m`` are made up for, the
      next one is left, ``C(m, 3) (sine / w)^3``;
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
    lag = math.comb(m, 3) * (sine / w) ** 3
    bias = w**m * h * h * sine / (16.0 * omega**n)
    return lag, bias


def prefilter_bandwidth(n: int, h: float, omega: float, sine: float) -> float:
    """The prefilter's bandwidth: the one whose two errors (:func:`prefilter_errors`) add up
    to the least, at most ``0.25/h``. Their sum ``C (sine/w)^3 + D w^m`` is least at
    ``w^(m+3) = 3 C sine^3 / (m D)``."""
    m = n + 1
    c = math.comb(m, 3) * sine**3
    d = h * h * sine / (16.0 * omega**n)
    best = (3.0 * c / (m * d)) ** (1.0 / (m + 3))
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
    from scipy.signal import cont2discrete

    from mtn_fmu.shaping import TrajectoryShaper, lead_coefficients, minimum_time

    n, h = findings.order, findings.sample_time
    m = n + 1
    shaper = TrajectoryShaper(max_rate, max_accel, h)
    lead = SHAPING_LEAD if max_accel > 0 else 0
    c1, c2 = lead_coefficients(lead, m, reference) or (0.0, 0.0)
    samples = round((minimum_time(y_step, max_rate, max_accel) + 20.0 * m / reference) / h) + 8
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
    return MTNParameters().replace(
        {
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
    )


def u_noise(findings: Findings, params: MTNParameters, sigma: float = 1.0) -> float:
    """Standard deviation of ``u`` that white measurement noise of ``sigma`` makes in the
    loop of the identified linear plant with the controller ``params``, weights frozen at
    the prior (the linear observer, the control law (41) and the prior's cancellation), from
    the discrete Lyapunov equation. ``inf`` if that loop is unstable."""
    from scipy.linalg import solve_discrete_lyapunov
    from scipy.signal import cont2discrete

    from mtn_fmu.differentiator import linear_observer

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
            "--y-step or widen --u-min/--u-max"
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
    while omega > needed and omega > 1e-3 * top:
        trial = _scaled(findings, omega, ratio * omega, y_step, request)
        if u_noise(findings, trial, sigma) <= allowed:
            break
        omega *= 0.9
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
            "input range or ask for a smaller --y-step"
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
            "(a shorter --sample-time, or less noise, would allow it)"
        )
    try:
        params = _scaled(findings, omega, reference, y_step, request, shaping)
    except ValueError as exc:  # an internal failure: not the user's input
        raise TuneError(f"the design rules gave an invalid controller: {exc}") from exc
    return Design(ControllerStructure(n=n, t=1), params, omega, reference, y_step, limits, *shaping)


# --------------------------------------------------------------------------------------
# the check in co-simulation


@dataclass(frozen=True)
class CheckRun:
    """One co-simulation of the check."""

    name: str
    passed: bool
    failures: tuple[str, ...]
    metrics: dict[str, float]
    stopped_at: float | None = None
    #: time, y_ref, the plant output and u at every point (what the run recorded)
    trace: NDArray[np.void] | None = field(default=None, repr=False, compare=False)


#: The longest step run of the check, and the longest sine run [samples].
CHECK_SAMPLES = 40_000
SINE_SAMPLES = 100_000

#: The check's targets: the step's error after settling (over the run's last 10 %), a
#: fraction of the step; the sine's after the transient (over its last period), a fraction
#: of its amplitude.
STEP_TARGET = 0.01
SINE_TARGET = 0.1

#: The saturation criterion: the share of the samples at which ``u`` sits at its clip (the
#: controller clips the command exactly to ``u_min`` or ``u_max``, so a sample there is one
#: at which the command left the range: the FMU's ``saturated``), over the part of the run
#: where the reference moves: the step's shaped move and :data:`SATURATION_SETTLE` loop time
#: constants after it, the sine's judged period. At most this share on the step and the
#: sine (what the user will run); printed for every run.
SATURATION_TARGET = 0.01

#: Loop time constants after the step's shaped move that the saturation criterion covers.
SATURATION_SETTLE = 10.0

#: The sine's amplitude, a fraction of the step, around the middle of the move.
SINE_AMPLITUDE = 0.4


@dataclass(frozen=True)
class SinePlan:
    """The check's sine: what the user will run at the plant's own time scale."""

    omega: float  #: [rad/s]
    offset: float
    amplitude: float
    transient: int  #: samples before the error is judged
    samples: int
    why: str  #: what set ``omega``
    target: float = math.nan  #: the plant's time scale [rad/s] (``omega`` if not slowed)


def sine_plan(design: Design, findings: Findings, request: TuneRequest) -> SinePlan:
    """The sine of the check: amplitude ``0.4 y_step`` around the middle of the move, at the
    plant's time scale (:func:`plant_time_scale`: the frequency of the slowest identified
    pole or a third of the loop bandwidth, the lower); slower where the input range cannot
    drive it: where the shaping's limits, sized so that a step of ``y_step`` keeps ``u`` in
    its room with half the least identified gain (:func:`shaping_limits`), pass only a
    slower sine with :data:`SINE_SHARE` of them (or, without shaping, where its peak
    ``d^n y/dt^n`` with half the least identified gain leaves the room around the input
    that holds the middle). It starts at its lowest point, at rest (:data:`SINE_PHASE`)."""
    h, n = findings.sample_time, findings.order
    target = plant_time_scale(findings, design.bandwidth)
    if target < LOOP_SHARE * design.bandwidth:
        why = "the slowest identified pole"
    else:
        why = f"{LOOP_SHARE:.3g} of the loop bandwidth"
    omega = target
    amplitude = SINE_AMPLITUDE * design.y_step
    middle = findings.y0 + 0.5 * design.y_step
    if design.max_accel > 0 or design.max_rate > 0:  # what the shaping lets through
        share = SINE_SHARE * (1.0 + 1e-9)  # the design's own sine, not below it by rounding
        drivable = min(
            share * design.max_rate / amplitude if design.max_rate > 0 else math.inf,
            math.sqrt(share * design.max_accel / amplitude) if design.max_accel > 0 else math.inf,
        )
    else:
        u_mid = findings.holding_input(middle)
        room = 0.5 * min(request.u_max - u_mid, u_mid - request.u_min)
        b_low = min(
            [p.input_gain for p in findings.points if p.input_gain > 0],
            default=findings.input_gain,
        )
        drivable = (room * 0.5 * b_low / amplitude) ** (1.0 / n) if room > 0 else 0.0
    if drivable < omega:
        omega = drivable
        why = (
            f"the input range: {drivable / target:.2f} of the plant's time scale, "
            f"{target:.4g} rad/s ({why})"
        )
    transient = _step_samples(design, findings)
    period = 2.0 * math.pi / omega / h if omega > 0 else math.inf
    samples = min(SINE_SAMPLES, transient + math.ceil(2.0 * period))
    return SinePlan(omega, middle, amplitude, transient, samples, why, target)


def _step_samples(design: Design, findings: Findings) -> int:
    """The step runs' length: 100 time constants of the slower of the loop and the
    prefilter, at least 500 samples, at most :data:`CHECK_SAMPLES`."""
    from mtn_fmu.shaping import minimum_time

    h = findings.sample_time
    slower = min(design.bandwidth, design.reference_bandwidth)
    move = 0.0
    if design.max_accel > 0 or design.max_rate > 0:
        move = minimum_time(design.y_step, design.max_rate, design.max_accel)
    return int(min(max(round((move + 100.0 / slower) / h), 500), CHECK_SAMPLES))


def _check_runs(
    design: Design, findings: Findings, request: TuneRequest
) -> list[tuple[str, Any, float, dict[str, Any]]]:
    """``(name, reference, stop time, cosimulate options)`` of the check."""
    from mtn_fmu.reference import SineReference, StepReference

    y0, dy = findings.y0, design.y_step
    h = findings.sample_time
    steps = _step_samples(design, findings)
    step_time = h * steps
    plan = sine_plan(design, findings, request)
    step = StepReference(y0 + dy)
    sine = SineReference(plan.offset, plan.amplitude, plan.omega, SINE_PHASE)
    noise = np.random.default_rng(1).standard_normal(steps + 1) * CHECK_NOISE * dy
    return [
        ("step", step, step_time, {}),
        ("sine", sine, h * plan.samples, {}),
        ("input gain x0.5", step, step_time, {"drive_scale": 0.5}),
        ("input gain x2", step, step_time, {"drive_scale": 2.0}),
        ("noise 1e-4 of the step", step, step_time, {"measurement_noise": noise}),
        ("1 sample of delay", step, step_time, {"measurement_delay": 1}),
    ]


#: The runs the saturation criterion judges (it is printed for all).
SATURATION_JUDGED = ("step", "sine")


def judged_part(signal: NDArray[np.float64], plan: SinePlan, h: float) -> NDArray[np.float64]:
    """The sine run's judged part of ``signal``: its last period, after the transient."""
    period = max(1, round(2.0 * math.pi / plan.omega / h))
    return signal[max(plan.transient, len(signal) - period) :]


def _move_samples(design: Design, findings: Findings) -> int:
    """The samples of a step run the saturation criterion covers: the shaped move and
    :data:`SATURATION_SETTLE` loop time constants after it."""
    from mtn_fmu.shaping import minimum_time

    move = 0.0
    if design.max_accel > 0 or design.max_rate > 0:
        move = minimum_time(design.y_step, design.max_rate, design.max_accel)
    return max(1, math.ceil((move + SATURATION_SETTLE / design.bandwidth) / findings.sample_time))


def check(
    design: Design,
    findings: Findings,
    request: TuneRequest,
    controller_fmu: Path,
) -> list[CheckRun]:
    """Co-simulate the design against the plant FMU on the check's runs. A step run passes
    if it does not diverge and its error over its last 10 % stays within :data:`STEP_TARGET`
    of the step; the sine if its error over its last period (after the transient) stays
    within :data:`SINE_TARGET` of its amplitude; the step and the sine, moreover, if ``u``
    sits at its limit on at most :data:`SATURATION_TARGET` of the samples where the
    reference moves (``saturated_ratio``, printed for every run)."""
    from mtn_fmu.cosim import CosimulationError, cosimulate

    values = design.values()
    plan = sine_plan(design, findings, request)
    out = []
    for name, reference, stop, options in _check_runs(design, findings, request):
        try:
            result = cosimulate(
                controller_fmu,
                request.plant_fmu,
                reference,
                stop,
                findings.sample_time,
                plant_to_controller={request.output: "y"},
                controller_to_plant={"u": request.input},
                controller_parameters=values,
                plant_parameters=dict(request.plant_parameters),
                record_controller=("u", "inv_b_hat"),
                **options,
            )
        except CosimulationError as exc:
            at = float(exc.partial["time"][-1]) if exc.partial is not None else None
            out.append(CheckRun(name, False, (f"diverged ({exc})",), {}, at, exc.partial))
            continue
        y, r, u = result[request.output], result["y_ref"], result["u"]
        error = np.abs(y - r)
        metrics = {
            "rmse": result.metrics().rmse,
            "final_error": float(error[-1]),
            "u_min": float(np.min(u)),
            "u_max": float(np.max(u)),
            "inv_b_ratio": float(result["inv_b_hat"][-1] * findings.input_gain),
        }
        failures = []
        if name == "sine":
            judged = judged_part(error, plan, findings.sample_time)
            metrics["tracking_error"] = float(np.max(judged))
            metrics["tracking_ratio"] = metrics["tracking_error"] / plan.amplitude
            metrics["omega"] = plan.omega
            metrics["omega_target"] = plan.target
            if not metrics["tracking_ratio"] <= SINE_TARGET:
                failures.append(
                    f"sine error {metrics['tracking_error']:.3g} > {SINE_TARGET:.0%} of its "
                    f"amplitude {plan.amplitude:.3g} at {plan.omega:.3g} rad/s"
                )
        else:
            settled = float(np.max(error[len(error) - max(1, len(error) // 10) :]))
            metrics["settled_error"] = settled
            metrics["settled_ratio"] = settled / design.y_step
            if not settled <= STEP_TARGET * design.y_step:
                failures.append(
                    f"error after settling {settled:.3g} > {STEP_TARGET:.0%} of the step "
                    f"{design.y_step:.3g}"
                )
        window = (
            judged_part(u, plan, findings.sample_time)
            if name == "sine"
            else u[: _move_samples(design, findings)]
        )
        clipped = (window <= request.u_min) | (window >= request.u_max)
        metrics["saturated_ratio"] = float(np.mean(clipped)) if len(window) else 0.0
        if name in SATURATION_JUDGED and not metrics["saturated_ratio"] <= SATURATION_TARGET:
            failures.append(
                f"u at its limit on {metrics['saturated_ratio']:.1%} of the samples "
                f"> {SATURATION_TARGET:.0%} (the command leaves the input range)"
            )
        out.append(CheckRun(name, not failures, tuple(failures), metrics, None, result.data))
    return out


# --------------------------------------------------------------------------------------
# the whole


@dataclass(frozen=True)
class TuneResult:
    """The findings, the design that passed (or the last one tried), its check, the
    attempts, and the time it took."""

    request: TuneRequest
    findings: Findings
    design: Design
    checks: tuple[CheckRun, ...]
    attempts: tuple[tuple[float, tuple[str, ...]], ...]  #: (bandwidth, failed runs) each
    wall_time: float

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def plot(self, path: str | Path) -> Path:
        """A PNG: the doublet experiment with the identified model's response, the check's
        outputs against their references, and its inputs (matplotlib, no display)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        f, req = self.findings, self.request
        fig, axes = plt.subplots(4, 1, figsize=(9, 11))
        t = f.sample_time * np.arange(len(f.response))
        ax = axes[0]
        ax.plot(t, f.response, lw=1, label="measured")
        ax.plot(t, f.model_response, "--", lw=1, label=f"model, n = {f.order}")
        ax.set_title(f"{req.plant_fmu.name}: response to a doublet of {f.doublet[0]:.3g}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"change of {req.output}")
        ax.legend(loc="best", fontsize=8)
        for c in self.checks:
            if c.trace is None or not len(c.trace):
                continue
            data = c.trace
            ax = axes[2] if c.name == "sine" else axes[1]
            ax.plot(data["time"], data[req.output], lw=1, label=c.name)
            if c.name in ("step", "sine"):
                ax.plot(data["time"], data["y_ref"], "k--", lw=0.8, label="y_ref")
            axes[3].plot(data["time"], data["u"], lw=0.8, label=c.name)
        axes[1].set_title(f"check at {self.design.bandwidth:.4g} rad/s: the step runs")
        axes[2].set_title("the sine")
        for ax in axes[1:3]:
            ax.set_ylabel(req.output)
            ax.legend(loc="best", fontsize=7)
        axes[3].set_ylabel("u")
        axes[3].set_xlabel("time [s]")
        axes[3].legend(loc="best", fontsize=7)
        for ax in axes:
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return path

    def report(self) -> str:
        """A short report for the terminal."""
        f, d = self.findings, self.design
        poles = ", ".join(_complex(p) for p in f.poles)
        restore = "FMU state get/set" if f.restore == "state" else "a fresh instance"
        lines = [
            f"plant: {self.request.plant_fmu.name} ({f.runs} experiments, each from the "
            f"initial state by {restore})",
            f"  relative degree n = {f.order} (fit error by order: "
            + ", ".join(f"{k}: {v:.2g}" for k, v in f.fit_error.items())
            + ")",
            f"  input gain B_n = {f.input_gain:.5g}, poles [1/s]: {poles}",
            f"  output {f.y0:.4g} at rest, noise std {f.noise_std:.3g}; doublets of "
            f"{f.doublet[0]:.3g} for {f.doublet[1]:.3g} s",
            f"  time scale {f.time_scale:.4g} s (step test: "
            + (
                f"settled in {f.step_test.settle_time:.4g} s, static gain "
                f"{f.step_test.static_gain:.4g}"
                if f.step_test is not None and f.step_test.settled
                else "no rest: integrating or unstable"
            )
            + f"); experiments {f.experiment_time:.4g} s of plant time, u applied in "
            f"[{f.input_span[0]:.4g}, {f.input_span[1]:.4g}]",
        ]
        for p in f.points:
            lines.append(
                f"  at {self.request.output} = {p.output:.4g} (u = {p.input:.4g}): B_n = "
                f"{p.input_gain:.5g}, poles " + ", ".join(_complex(z) for z in p.poles)
            )
        if len(f.points) > 1:
            lines.append(
                f"  B_n spread over the move: x{f.gain_spread:.3g} (the design: their "
                "geometric mean; the projection covers both)"
            )
        if f.move_derived:
            lines.append(f"  the move, derived from the plant: {f.move:.4g}")
        lines += [
            f"design: loop bandwidth {d.bandwidth:.4g} rad/s (bounded by "
            + ", ".join(f"{k} {v:.4g}" for k, v in d.limits.items())
            + f"), prefilter {d.reference_bandwidth:.4g} rad/s, sample time "
            f"{f.sample_time:g} s, steps of {d.y_step:.4g}; shaping: rate <= "
            f"{d.max_rate:.4g}, acceleration <= {d.max_accel:.4g}",
        ]
        for omega, failed in self.attempts[:-1]:
            lines.append(f"  {omega:.4g} rad/s failed: {', '.join(failed)}")
        lines.append(
            f"check (targets: step error after settling <= {STEP_TARGET:.0%} of the step, "
            f"sine error after its transient <= {SINE_TARGET:.0%} of its amplitude, u at its "
            f"limit on <= {SATURATION_TARGET:.0%} of the step's move and the sine's period):"
        )
        for c in self.checks:
            m = c.metrics
            if not m:
                figures = ""
            elif c.name == "sine":
                slowed = m["omega"] < m.get("omega_target", m["omega"]) * (1.0 - 1e-9)
                figures = (
                    f"at {m['omega']:.4g} rad/s"
                    + (
                        f" ({m['omega'] / m['omega_target']:.2f} of the plant's time scale "
                        f"{m['omega_target']:.4g} rad/s: the input range cannot drive it "
                        "faster)"
                        if slowed
                        else ""
                    )
                    + f": error {m['tracking_error']:.3g} = {m['tracking_ratio']:.2%} of "
                    "the amplitude"
                )
            else:
                figures = f"error after settling {m['settled_ratio']:.2%} of the step"
            if m:
                figures += (
                    f", u in [{m['u_min']:.4g}, {m['u_max']:.4g}], at its limit "
                    f"{m['saturated_ratio']:.1%}"
                    + (f" (<= {SATURATION_TARGET:.0%})" if c.name in SATURATION_JUDGED else "")
                    + f", 1/B_n {m['inv_b_ratio']:.3f} of the prior"
                )
            verdict = "ok" if c.passed else "FAILED: " + "; ".join(c.failures)
            lines.append(f"  {c.name:24s} {verdict}  {figures}")
        lines.append(f"{'passed' if self.passed else 'no design passed'} in {self.wall_time:.1f} s")
        return "\n".join(lines)


def _complex(p: complex) -> str:
    if abs(p.imag) < 1e-9 * max(1.0, abs(p)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g}{p.imag:+.4g}j"


def _step_size(request: TuneRequest) -> float:
    from fmpy import read_model_description

    if request.sample_time is not None:
        return request.sample_time
    try:
        md = read_model_description(str(request.plant_fmu))
    except Exception as exc:  # not a zip, no description: the runner says it properly
        raise TuneInputError(f"{request.plant_fmu} is not a valid FMU: {exc}") from exc
    ex = md.defaultExperiment
    return float(ex.stepSize) if ex is not None and ex.stepSize else 1e-3


def _identify_at(request: TuneRequest, h: float, say: Callable[[str], None]) -> Findings:
    """:func:`identify` at the sample time ``h``, or at 8 and 64 times it for a plant too
    slow to settle within :data:`MAX_SAMPLES` samples (unless the user chose ``h``)."""
    for attempt in range(3):
        with PlantRunner(request, h) as runner:
            try:
                return identify(runner, request)
            except SampleTimeTooShortError as exc:
                if request.sample_time is not None or attempt == 2:
                    raise TuneError(
                        f"the output does not settle within {MAX_SAMPLES} samples "
                        f"({float(exc.args[0]):.4g} s of plant time) at the sample time {h:g} "
                        "s: give a longer --sample-time"
                    ) from exc
        h *= 8.0
        say(f"the plant is slow: sampling at {h:g} s")
    raise AssertionError("unreachable")


def tune(
    request: TuneRequest,
    *,
    retries: int = 4,
    work_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> TuneResult:
    """Experiments, design, check; at a lower bandwidth (times 0.6) after a failed check,
    up to ``retries`` times.

    Raises
    ------
    TuneInputError
        Unusable input (exit 2).
    TuneError
        The experiments did not identify the plant (exit 1).
    """
    from controller_fmu.native.build import LINUX64, build_native_fmu, controller_model

    say = progress or (lambda text: None)
    t0 = time.perf_counter()
    if not request.plant_fmu.is_file():
        raise TuneInputError(f"FMU not found: {request.plant_fmu}")
    h = _step_size(request)
    say("experiments ...")
    findings = _identify_at(request, h, say)
    h = findings.sample_time
    needed = UNSTABLE_MARGIN * findings.unstable_rate
    if request.sample_time is None and needed > SAMPLE_RATIO / h:
        # the unstable pole needs a faster loop than the FMU's step allows: sample faster
        h = SAMPLE_RATIO / (2.0 * needed)
        say(f"unstable pole at {findings.unstable_rate:.3g} 1/s: sampling at {h:.3g} s")
        with PlantRunner(request, h) as runner:
            findings = identify(runner, request)
    base = design(findings, request)
    if findings.move_derived:
        say(f"the move, derived from the plant: {findings.move:.4g}")
    with tempfile.TemporaryDirectory(prefix="mtn-fmu-tune-", dir=work_dir) as tmp:
        say(f"building the native controller for n = {findings.order} ...")
        controller = build_native_fmu(
            controller_model(base.structure), tmp, 2, platforms=(LINUX64,)
        )
        attempts: list[tuple[float, tuple[str, ...]]] = []
        current = base
        best: tuple[Design, list[CheckRun]] | None = None
        for attempt in range(retries + 1):
            say(f"checking at {current.bandwidth:.4g} rad/s ...")
            runs = check(current, findings, request, controller)
            failed = tuple(r.name for r in runs if not r.passed)
            attempts.append((current.bandwidth, failed))
            # the design kept is the one that passed most runs (the faster, of equals)
            if best is None or sum(r.passed for r in runs) > sum(r.passed for r in best[1]):
                best = (current, runs)
            if not failed or attempt == retries:
                break
            lower = current.bandwidth * 0.6
            if lower < UNSTABLE_MARGIN * findings.unstable_rate:
                break
            try:
                current = design(findings, request, lower)
            except TuneError:  # no design at the lower bandwidth: the best so far stands
                break
    current, runs = best
    return TuneResult(
        request, findings, current, tuple(runs), tuple(attempts), time.perf_counter() - t0
    )


# --------------------------------------------------------------------------------------
# the tuned-parameters file


def write_tuned_parameters(result: TuneResult, path: str | Path) -> Path:
    """Write the design as a parameters file (:mod:`mtn_fmu.parameter_file`): a
    ``[structure]`` table, ``[parameters]`` (every controller parameter by FMU variable
    name) and ``[tune]`` with the findings, the design's bandwidth and the check."""
    f, d, req = result.findings, result.design, result.request
    lines = [
        "# Controller parameters from `mtn-fmu tune` (mtn_fmu.tune): by FMU variable name, the",
        "# names --set-controller takes. Use: mtn-fmu cosim --parameters FILE, a scenario's",
        '# [controller] parameters_file = "FILE", mtn-fmu build --parameters FILE.',
        f"# {'The check passed.' if result.passed else 'NO DESIGN PASSED THE CHECK.'}",
        "",
        "[structure]",
        f"n = {d.structure.n}",
        f"t = {d.structure.t}",
        f'approximator = "{d.structure.approximator}"',
        "",
        "[parameters]",
    ]
    lines += [f'"{name}" = {toml_value(value)}' for name, value in d.values().items()]
    lines += [
        "",
        "[tune]",
        f'plant = "{req.plant_fmu.name}"',
        f'connections = ["{req.output} -> y", "u -> {req.input}"]',
        f"u_limits = {toml_value([req.u_min, req.u_max])}",
        f"passed = {toml_value(result.passed)}",
        f"relative_degree = {f.order}",
        f"input_gain = {toml_value(f.input_gain)}",
        f"chain = {toml_value(list(f.chain))}",
        f"poles_real = {toml_value([p.real for p in f.poles])}",
        f"poles_imag = {toml_value([p.imag for p in f.poles])}",
        f"noise_std = {toml_value(f.noise_std)}",
        f"output_at_rest = {toml_value(f.y0)}",
        f"input_at_rest = {toml_value(f.u_rest)}",
        f"sample_time = {toml_value(f.sample_time)}",
        f"bandwidth = {toml_value(d.bandwidth)}",
        f"reference_bandwidth = {toml_value(d.reference_bandwidth)}",
        f"y_step = {toml_value(d.y_step)}",
        f"y_step_derived = {toml_value(f.move_derived)}",
        *_check_lengths(result),
        f"max_rate = {toml_value(d.max_rate)}",
        f"max_accel = {toml_value(d.max_accel)}",
        f"time_scale = {toml_value(f.time_scale)}",
        f"experiment_time = {toml_value(f.experiment_time)}",
        f"input_applied = {toml_value(list(f.input_span))}",
        f"points_output = {toml_value([p.output for p in f.points])}",
        f"points_input = {toml_value([p.input for p in f.points])}",
        f"points_input_gain = {toml_value([p.input_gain for p in f.points])}",
        f'state_restore = "{f.restore}"',
        f"wall_time = {toml_value(round(result.wall_time, 2))}",
    ]
    for c in result.checks:
        lines += ["", "[[tune.check]]", f'name = "{c.name}"', f"passed = {toml_value(c.passed)}"]
        lines += [f"{k} = {toml_value(v)}" for k, v in c.metrics.items()]
        if c.failures:
            lines.append(f"failures = {toml_value(list(c.failures))}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", "utf-8")
    return path


def _check_lengths(result: TuneResult) -> list[str]:
    """``step_time``, ``sine_time``, ``sine_omega``, ``sine_phase`` of the check, as TOML
    lines (what ``mtn-fmu margins --parameters`` runs again)."""
    lines = []
    for c in result.checks:
        if c.trace is None or not len(c.trace):
            continue
        if c.name == "step":
            lines.append(f"step_time = {toml_value(float(c.trace['time'][-1]))}")
        elif c.name == "sine" and c.metrics:
            lines.append(f"sine_time = {toml_value(float(c.trace['time'][-1]))}")
            lines.append(f"sine_omega = {toml_value(float(c.metrics['omega']))}")
            lines.append(f"sine_phase = {toml_value(SINE_PHASE)}")
    return lines
