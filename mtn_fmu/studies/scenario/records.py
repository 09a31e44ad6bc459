"""The scenario records: frozen dataclasses that validate themselves on construction;
every problem raises :class:`ScenarioError` naming the key."""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mtn_fmu.cosim.loader import INTERFACES
from mtn_fmu.cosim.model_exchange import ModelExchangeSettings
from mtn_fmu.errors import InputError, did_you_mean
from mtn_fmu.parameters import ControllerStructure, ParameterValue
from mtn_fmu.reference import SineReference, StepReference, TableReference
from mtn_fmu.validation import is_number, require, require_integer, require_number

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - Python 3.10
    pass


__all__ = [
    "DEFAULT_CONTROLLER_RECORD",
    "MAX_SWEEP_RUNS",
    "METRICS",
    "Connections",
    "ControllerBuild",
    "FmuSetup",
    "GoldenSpec",
    "MeasurementSpec",
    "NoiseSpec",
    "PlantBuild",
    "RunSettings",
    "Scenario",
    "ScenarioError",
    "SignalTolerance",
    "SweepParameter",
    "SweepSpec",
    "Threshold",
]

ScenarioReference = StepReference | SineReference | TableReference

#: What the controller records when a scenario does not say (``cosimulate``'s default).
DEFAULT_CONTROLLER_RECORD = ("u", "nu", "inv_b_hat", "w_norm")

#: Metrics a threshold can bound: :func:`scenario_metrics` computes them. Over the second
#: half of the run (the steady state): ``mean_error``, ``|mean(y - y_ref)|``, and
#: ``u_ripple``, the standard deviation of the control about its moving average over
#: :data:`RIPPLE_WINDOW` (what the valve sees as chatter, without the slow motion a moving
#: reference asks for); ``u_peak`` is the largest ``|u|``.
METRICS = ("RMSE", "MAE", "MAPE", "final_error", "mean_error", "u_ripple", "u_peak")

#: The window [s] of the moving average about which ``u_ripple`` is measured.
RIPPLE_WINDOW = 0.01

PLANT_MODELS = ("hydraulic",)


class ScenarioError(InputError):
    """A scenario file is unusable: missing, not TOML, or a key with a bad value.

    Parameters
    ----------
    key : str or None
        The offending key, dotted as in the file (``golden.signals.y.atol``).
    problem : str
        What is wrong with it.
    path : path, optional
        The scenario file.
    """

    def __init__(self, key: str | None, problem: str, path: str | Path | None = None) -> None:
        self.key = key
        self.problem = problem
        self.path = None if path is None else Path(path)
        where = ": ".join(str(p) for p in (self.path, key) if p is not None)
        super().__init__(f"{where}: {problem}" if where else problem)

    def with_path(self, path: str | Path) -> ScenarioError:
        """The same error, naming ``path`` as the file (when it names none yet)."""
        return self if self.path is not None else ScenarioError(self.key, self.problem, path)


def _key(prefix: str, *parts: str) -> str:
    """``prefix`` (an already written key) and more parts, quoted when not bare keys."""
    quoted = [p if re.fullmatch(r"[A-Za-z0-9_-]+", p) else f'"{p}"' for p in parts if p]
    return ".".join([prefix, *quoted] if prefix else quoted)


# the project's number checks (mtn_fmu.validation), raising ScenarioError with the key
def _check(ok: bool, key: str, problem: str, value: object) -> None:
    require(ok, key, problem, value, ScenarioError)


def _finite(key: str, value: object, minimum: float | None = None, strict: bool = False) -> float:
    return require_number(key, value, minimum=minimum, strict=strict, error=ScenarioError)


def _integer(key: str, value: object, minimum: int | None = None) -> int:
    return require_integer(key, value, minimum=minimum, error=ScenarioError)


def _pairs(values: Mapping[str, Any] | Iterable[tuple[str, Any]]) -> tuple[tuple[str, Any], ...]:
    items = values.items() if isinstance(values, Mapping) else values
    return tuple((str(k), v) for k, v in items)


# the records


def _structure_default(name: str) -> Any:
    return getattr(ControllerStructure(), name)


@dataclass(frozen=True)
class ControllerBuild:
    """Build options of the controller FMU (``mtn-fmu build -n -t --approximator``)."""

    n: int = field(default_factory=lambda: _structure_default("n"))
    t: int = field(default_factory=lambda: _structure_default("t"))
    approximator: str = field(default_factory=lambda: _structure_default("approximator"))

    def __post_init__(self) -> None:
        try:
            ControllerStructure(n=self.n, t=self.t, approximator=self.approximator)
        except ValueError as exc:  # "n must be ...", "approximator must be one of ..."
            text = str(exc)
            name = text.split(" ", 1)[0]
            name = name if name in ("n", "t", "approximator") else ""
            raise ScenarioError(_key("controller", "build", name), text) from exc

    @property
    def label(self) -> str:
        return f"controller-n{self.n}-t{self.t}-{self.approximator}"


@dataclass(frozen=True)
class PlantBuild:
    """Build options of the project's plant FMU (only the hydraulic servo so far)."""

    model: str = "hydraulic"

    def __post_init__(self) -> None:
        _check(
            self.model in PLANT_MODELS,
            "plant.build.model",
            f"must be one of {PLANT_MODELS}",
            self.model,
        )

    @property
    def label(self) -> str:
        return f"plant-{self.model}"


@dataclass(frozen=True)
class FmuSetup:
    """One FMU of the loop: a file or build options, start values, extra recorded outputs.

    Exactly one of ``path`` and ``build``. ``parameters`` are ``(name, value)`` pairs set
    before initialisation.
    """

    role: str
    path: Path | None = None
    build: ControllerBuild | PlantBuild | None = None
    parameters: tuple[tuple[str, ParameterValue], ...] = ()
    record: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _check(
            self.role in ("controller", "plant"), "role", "must be controller or plant", self.role
        )
        if (self.path is None) == (self.build is None):
            raise ScenarioError(self.role, "needs exactly one of 'fmu' (a path) and 'build'")
        wanted = ControllerBuild if self.role == "controller" else PlantBuild
        if self.build is not None and not isinstance(self.build, wanted):
            raise ScenarioError(_key(self.role, "build"), f"must be {wanted.__name__}")
        object.__setattr__(self, "parameters", _pairs(self.parameters))
        object.__setattr__(self, "record", tuple(self.record))
        for name, value in self.parameters:
            key = _key(self.role, "parameters", name)
            _check(
                isinstance(value, ParameterValue), key, "must be a number, bool or string", value
            )
        names = [n for n, _ in self.parameters]
        dupes = sorted({n for n in names if names.count(n) > 1})
        _check(not dupes, _key(self.role, "parameters"), "names a variable twice", dupes)

    def parameter_dict(self) -> dict[str, ParameterValue]:
        return dict(self.parameters)


@dataclass(frozen=True)
class Connections:
    """Connections by variable name: ``{plant output: controller input}`` and back."""

    plant_to_controller: tuple[tuple[str, str], ...] = (("y", "y"),)
    controller_to_plant: tuple[tuple[str, str], ...] = (("u", "u"),)
    reference_input: str = "y_ref"

    def __post_init__(self) -> None:
        for name in ("plant_to_controller", "controller_to_plant"):
            pairs = _pairs(getattr(self, name))
            object.__setattr__(self, name, pairs)
            _check(bool(pairs), _key("connections", name), "needs at least one connection", {})
            for src, dst in pairs:
                _check(
                    isinstance(dst, str) and bool(dst) and bool(src),
                    _key("connections", name, src),
                    "must name a variable",
                    dst,
                )
        _check(
            isinstance(self.reference_input, str) and bool(self.reference_input),
            "connections.reference_input",
            "must name the controller's reference input",
            self.reference_input,
        )


@dataclass(frozen=True)
class RunSettings:
    """The time grid: ``[start_time, stop_time]`` in communication steps ``step_size``; how
    the plant runs: ``plant_interface`` (``"cs"``, ``"me"``; ``None``: co-simulation where
    the plant FMU has it, else model exchange) and ``me_tolerance``, CVODE's relative
    tolerance for a model-exchange plant (``None``: ``RELATIVE_TOLERANCE``)."""

    stop_time: float
    step_size: float = 1e-4
    start_time: float = 0.0
    plant_interface: str | None = None
    me_tolerance: float | None = None

    def __post_init__(self) -> None:
        iface = self.plant_interface
        if iface is not None:
            hint = did_you_mean(iface, INTERFACES) if isinstance(iface, str) else ""
            _check(
                iface in INTERFACES,
                "run.plant_interface",
                f"must be one of {', '.join(map(repr, INTERFACES))}{hint}",
                iface,
            )
        if self.me_tolerance is not None:
            _check(
                iface != "cs",
                "run.me_tolerance",
                "applies to a model-exchange plant, and plant_interface is 'cs'",
                self.me_tolerance,
            )
            tol = _finite("run.me_tolerance", self.me_tolerance, 0.0, True)
            _check(tol < 1e-2, "run.me_tolerance", "must be below 1e-2", tol)
            object.__setattr__(self, "me_tolerance", tol)
        start = _finite("run.start_time", self.start_time)
        object.__setattr__(self, "start_time", start)
        object.__setattr__(self, "step_size", _finite("run.step_size", self.step_size, 0.0, True))
        object.__setattr__(self, "stop_time", _finite("run.stop_time", self.stop_time, start, True))
        span = self.stop_time - self.start_time
        steps = round(span / self.step_size)
        _check(
            steps >= 1 and abs(steps * self.step_size - span) <= 1e-9 * span,
            "run.stop_time",
            f"stop_time - start_time must be a whole number of steps of {self.step_size:g} s",
            self.stop_time,
        )

    @property
    def steps(self) -> int:
        """The number of communication steps."""
        return round((self.stop_time - self.start_time) / self.step_size)

    def times(self) -> NDArray[np.float64]:
        """The communication points, exactly as the runner computes them."""
        return self.start_time + self.step_size * np.arange(self.steps + 1)

    @property
    def me_settings(self) -> ModelExchangeSettings | None:
        """The settings of a model-exchange plant: ``None`` without ``me_tolerance``."""
        if self.me_tolerance is None:
            return None
        return ModelExchangeSettings(relative_tolerance=self.me_tolerance)


@dataclass(frozen=True)
class NoiseSpec:
    """White Gaussian measurement noise on the fed-back signal: ``std`` and the seed."""

    std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", _finite("noise.std", self.std, 0.0))
        _integer("noise.seed", self.seed, 0)

    def samples(self, count: int) -> NDArray[np.float64] | None:
        """``count`` noise samples (NumPy's PCG64 generator), or ``None`` when ``std = 0``."""
        if self.std == 0.0:
            return None
        return self.std * np.random.default_rng(self.seed).standard_normal(count)


@dataclass(frozen=True)
class MeasurementSpec:
    """What the sensor does besides noise: ``delay`` points of extra loop delay (a parallel
    master adds one) and rounding to a ``quantization`` step (0: none)."""

    delay: int = 0
    quantization: float = 0.0

    def __post_init__(self) -> None:
        _integer("measurement.delay", self.delay, 0)
        object.__setattr__(
            self, "quantization", _finite("measurement.quantization", self.quantization, 0.0)
        )


@dataclass(frozen=True)
class Threshold:
    """Bounds on one metric of :data:`METRICS`: ``minimum <= value <= maximum``."""

    metric: str
    maximum: float | None = None
    minimum: float | None = None

    def __post_init__(self) -> None:
        key = _key("thresholds", self.metric)
        _check(self.metric in METRICS, key, f"unknown metric; known are {METRICS}", self.metric)
        _check(
            self.maximum is not None or self.minimum is not None,
            key,
            "needs max or min",
            None,
        )
        for bound in ("maximum", "minimum"):
            value = getattr(self, bound)
            if value is not None:
                object.__setattr__(self, bound, _finite(_key(key, bound[:3]), value))
        if self.maximum is not None and self.minimum is not None:
            _check(self.minimum <= self.maximum, key, "needs min <= max", self.minimum)

    def holds(self, value: float) -> bool:
        """Whether ``value`` is within the bounds (a NaN never is)."""
        if not math.isfinite(value):
            return False
        return (self.maximum is None or value <= self.maximum) and (
            self.minimum is None or value >= self.minimum
        )

    def describe(self) -> str:
        if self.minimum is None:
            return f"<= {self.maximum:g}"
        if self.maximum is None:
            return f">= {self.minimum:g}"
        return f"in [{self.minimum:g}, {self.maximum:g}]"


@dataclass(frozen=True)
class SignalTolerance:
    """The band around a golden signal: ``|actual - golden| <= atol + rtol |golden|``."""

    signal: str
    atol: float = 0.0
    rtol: float = 0.0

    def __post_init__(self) -> None:
        key = _key("golden", "signals", self.signal)
        object.__setattr__(self, "atol", _finite(_key(key, "atol"), self.atol, 0.0))
        object.__setattr__(self, "rtol", _finite(_key(key, "rtol"), self.rtol, 0.0))
        _check(self.atol > 0 or self.rtol > 0, key, "needs atol > 0 or rtol > 0", 0)

    def allowed(self, golden: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.atol + self.rtol * np.abs(golden)


@dataclass(frozen=True)
class GoldenSpec:
    """The golden result: its CSV, which points it keeps and each signal's band.

    The file keeps the communication points ``k`` with ``k % every == 0``, every point up
    to ``dense_until`` (the transient, where a changed parameter shows first) and the last.
    """

    file: Path
    signals: tuple[SignalTolerance, ...]
    every: int = 10
    dense_until: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "file", Path(self.file))
        object.__setattr__(self, "signals", tuple(self.signals))
        _check(bool(self.signals), "golden.signals", "needs at least one signal", {})
        _integer("golden.every", self.every, 1)
        if self.dense_until is not None:
            object.__setattr__(self, "dense_until", _finite("golden.dense_until", self.dense_until))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.signal for s in self.signals)

    def indices(self, run: RunSettings) -> NDArray[np.intp]:
        """Indices of the communication points the golden file keeps."""
        times = run.times()
        keep = np.arange(times.size) % self.every == 0
        if self.dense_until is not None:
            keep |= times <= self.dense_until
        keep[-1] = True
        return np.flatnonzero(keep)


@dataclass(frozen=True)
class SweepParameter:
    """One axis of a sweep: grid ``values``, or Monte Carlo ``relative``/``uniform``/``values``.

    ``name`` is ``controller.<variable>``, ``plant.<variable>``, ``noise.std`` or
    ``noise.seed``. ``relative = r`` draws uniformly within ``nominal (1 +- r)``, the nominal
    being the scenario's override or the FMU's start value.
    """

    name: str
    values: tuple[float | int, ...] | None = None
    relative: float | None = None
    uniform: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        key = _key("sweep", "parameters", self.name)
        target, _, variable = self.name.partition(".")
        _check(
            target in ("controller", "plant", "noise") and bool(variable),
            key,
            "must be controller.<variable>, plant.<variable>, noise.std or noise.seed",
            self.name,
        )
        if target == "noise":
            _check(variable in ("std", "seed"), key, "noise has only std and seed", self.name)
        given = [x is not None for x in (self.values, self.relative, self.uniform)]
        _check(sum(given) == 1, key, "needs exactly one of values, relative, uniform", self.name)
        if self.values is not None:
            values = tuple(self.values)
            object.__setattr__(self, "values", values)
            _check(bool(values), key, "needs at least one value", values)
            for i, v in enumerate(values):
                if self.name == "noise.seed":
                    _integer(f"{key}[{i}]", v, 0)
                else:
                    _finite(f"{key}[{i}]", v, 0.0 if self.name == "noise.std" else None)
        if self.relative is not None:
            _finite(_key(key, "relative"), self.relative, 0.0, strict=True)
            _check(target != "noise", key, "noise.* takes values or uniform", self.name)
        if self.uniform is not None:
            lo_hi = tuple(self.uniform)
            _check(
                len(lo_hi) == 2 and all(is_number(v) and math.isfinite(v) for v in lo_hi),
                _key(key, "uniform"),
                "must be [low, high], two finite numbers",
                self.uniform,
            )
            _check(lo_hi[0] <= lo_hi[1], _key(key, "uniform"), "needs low <= high", self.uniform)
            _check(self.name != "noise.seed", key, "noise.seed takes values", self.name)
            object.__setattr__(self, "uniform", (float(lo_hi[0]), float(lo_hi[1])))

    @property
    def target(self) -> str:
        return self.name.partition(".")[0]

    @property
    def variable(self) -> str:
        return self.name.partition(".")[2]


#: The most runs a sweep may plan unless its ``run_limit`` says more: a grid's size (the
#: product of its axes' lengths) and a Monte Carlo count are checked against it before a
#: single run is expanded (a 300^4 grid is 8.1e9 runs: refused at once, not a MemoryError).
MAX_SWEEP_RUNS = 100_000


@dataclass(frozen=True)
class SweepSpec:
    """A parameter study over the scenario: a full ``grid`` or ``monte_carlo`` draws;
    ``run_limit`` bounds its number of runs (default :data:`MAX_SWEEP_RUNS`)."""

    kind: str
    parameters: tuple[SweepParameter, ...]
    runs: int | None = None
    seed: int = 0
    # not part of what the sweep is (its journal's fingerprint is the repr): a bound on it
    run_limit: int = field(default=MAX_SWEEP_RUNS, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", tuple(self.parameters))
        _check(
            self.kind in ("grid", "monte_carlo"),
            "sweep.kind",
            "must be grid or monte_carlo",
            self.kind,
        )
        _check(bool(self.parameters), "sweep.parameters", "needs at least one parameter", {})
        _integer("sweep.seed", self.seed, 0)
        if self.kind == "grid":
            _check(
                self.runs is None,
                "sweep.runs",
                "is for monte_carlo (a grid has its size)",
                self.runs,
            )
            for p in self.parameters:
                _check(
                    p.values is not None,
                    _key("sweep", "parameters", p.name),
                    "a grid axis must be a list of values",
                    p.relative if p.uniform is None else p.uniform,
                )
        else:
            _integer("sweep.runs", self.runs, 1)
        _integer("sweep.run_limit", self.run_limit, 1)
        if self.kind == "grid":
            lengths = [len(p.values or ()) for p in self.parameters]
            count, what = math.prod(lengths), "x".join(map(str, lengths)) + " grid"
        else:
            count, what = int(self.runs or 0), "Monte Carlo study"
        if count > self.run_limit:  # before a single run is expanded
            raise ScenarioError(
                "sweep",
                f"a {what} of {count} runs is over the limit of {self.run_limit} runs (set "
                f"run_limit = {count} in the [sweep] table to run it all the same)",
            )


@dataclass(frozen=True)
class Scenario:
    """One scenario file, validated: everything a run, a check or a sweep needs."""

    name: str
    controller: FmuSetup
    plant: FmuSetup
    reference: ScenarioReference
    run: RunSettings
    connections: Connections = field(default_factory=Connections)
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    measurement: MeasurementSpec = field(default_factory=MeasurementSpec)
    thresholds: tuple[Threshold, ...] = ()
    golden: GoldenSpec | None = None
    sweep: SweepSpec | None = None
    description: str = ""
    path: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "thresholds", tuple(self.thresholds))
        _check(bool(self.name), "scenario.name", "must not be empty", self.name)
        for role in ("controller", "plant"):
            setup = getattr(self, role)
            _check(
                isinstance(setup, FmuSetup) and setup.role == role,
                role,
                f"must be the {role}",
                setup,
            )
        metrics = [t.metric for t in self.thresholds]
        dupes = sorted({m for m in metrics if metrics.count(m) > 1})
        _check(not dupes, "thresholds", "bounds a metric twice", dupes)
        if self.golden is not None:
            columns = self.columns
            for s in self.golden.signals:
                _check(
                    s.signal in columns and s.signal != "time",
                    _key("golden", "signals", s.signal),
                    f"is not recorded; the recorded signals are {columns[1:]}",
                    s.signal,
                )

    @property
    def plant_outputs(self) -> tuple[str, ...]:
        """The plant's recorded outputs: the connected ones, then ``plant.record``."""
        return tuple(
            dict.fromkeys(
                [*(s for s, _ in self.connections.plant_to_controller), *self.plant.record]
            )
        )

    @property
    def controller_outputs(self) -> tuple[str, ...]:
        names = [*(s for s, _ in self.connections.controller_to_plant), *self.controller.record]
        return tuple(dict.fromkeys(names))

    @property
    def control_output(self) -> str:
        """The controller output that drives the plant (the first connection's source)."""
        return self.connections.controller_to_plant[0][0]

    @property
    def columns(self) -> tuple[str, ...]:
        """The result's columns, in :func:`~mtn_fmu.cosim.cosimulate`'s order."""
        plant = self.plant_outputs
        ctrl = [c for c in self.controller_outputs if c not in plant]
        return ("time", self.connections.reference_input, *plant, *ctrl)

    def with_changes(
        self,
        *,
        controller_parameters: Mapping[str, ParameterValue] | None = None,
        plant_parameters: Mapping[str, ParameterValue] | None = None,
        noise: NoiseSpec | None = None,
        measurement: MeasurementSpec | None = None,
        stop_time: float | None = None,
        controller_fmu: str | Path | None = None,
        plant_fmu: str | Path | None = None,
    ) -> Scenario:
        """A copy with parameters overridden (merged into the file's), noise, stop time or
        FMU files (instead of the file's ``fmu`` or ``build``)."""
        changes: dict[str, Any] = {}
        for role, extra in (("controller", controller_parameters), ("plant", plant_parameters)):
            setup: FmuSetup = getattr(self, role)
            if extra:
                merged = {**setup.parameter_dict(), **extra}
                setup = dataclasses.replace(setup, parameters=_pairs(merged))
            fmu = controller_fmu if role == "controller" else plant_fmu
            if fmu is not None:
                setup = dataclasses.replace(setup, path=Path(fmu), build=None)
            changes[role] = setup
        if noise is not None:
            changes["noise"] = noise
        if measurement is not None:
            changes["measurement"] = measurement
        if stop_time is not None:
            changes["run"] = dataclasses.replace(self.run, stop_time=stop_time)
        return dataclasses.replace(self, **changes)
