"""Scenario files: one closed-loop co-simulation, what to record and what it must satisfy.

A scenario is a TOML file (format in ``scenarios/README.md``) read by :func:`load_scenario`
into a :class:`Scenario`, a frozen dataclass whose parts validate themselves on
construction. Every problem raises :class:`ScenarioError` (a ``ValueError``) naming the file
and the offending key, e.g. ``scenarios/x.toml: run.stop_time: must be a finite number > 0,
got -1``.

``mtn-fmu regress`` (:mod:`mtn_fmu.studies.regress`) runs scenarios against their thresholds and
golden results; ``mtn-fmu sweep`` (:mod:`mtn_fmu.studies.sweep`) runs the ``[sweep]`` study of one.
:func:`resolve_fmus` and :func:`run_scenario` are what both use to run a scenario.
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import math
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d

from controller_fmu.build import build_controller_fmu
from mtn_fmu.build import build_plant_fmu
from mtn_fmu.cosim import cosimulate
from mtn_fmu.errors import InputError
from mtn_fmu.metrics import tracking_metrics
from mtn_fmu.parameter_file import read_parameter_file
from mtn_fmu.parameters import ControllerStructure, ParameterValue
from mtn_fmu.reference import SineReference, StepReference, TableReference

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "DEFAULT_CONTROLLER_RECORD",
    "METRICS",
    "Connections",
    "ControllerBuild",
    "FmuBuilder",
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
    "load_scenario",
    "parse_scenario",
    "read_signal_csv",
    "resolve_fmus",
    "run_scenario",
    "scenario_metrics",
    "write_signal_csv",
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


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check(ok: bool, key: str, problem: str, value: object) -> None:
    if not ok:
        raise ScenarioError(key, f"{problem}, got {value!r}")


def _finite(key: str, value: object, minimum: float | None = None, strict: bool = False) -> float:
    bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
    ok = _is_number(value) and math.isfinite(value)  # type: ignore[arg-type]
    if ok and minimum is not None:
        ok = value > minimum if strict else value >= minimum  # type: ignore[operator]
    _check(ok, key, f"must be a finite number{bound}", value)
    return float(value)  # type: ignore[arg-type]


def _integer(key: str, value: object, minimum: int | None = None) -> int:
    ok = isinstance(value, int) and not isinstance(value, bool)
    if ok and minimum is not None:
        ok = value >= minimum  # type: ignore[operator]
    bound = "" if minimum is None else f" >= {minimum}"
    _check(ok, key, f"must be an integer{bound}", value)
    return int(value)  # type: ignore[arg-type]


def _pairs(values: Mapping[str, Any] | Iterable[tuple[str, Any]]) -> tuple[tuple[str, Any], ...]:
    items = values.items() if isinstance(values, Mapping) else values
    return tuple((str(k), v) for k, v in items)


# --------------------------------------------------------------------------------------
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
    """The time grid: ``[start_time, stop_time]`` in communication steps ``step_size``."""

    stop_time: float
    step_size: float = 1e-4
    start_time: float = 0.0

    def __post_init__(self) -> None:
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
                len(lo_hi) == 2 and all(_is_number(v) and math.isfinite(v) for v in lo_hi),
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


@dataclass(frozen=True)
class SweepSpec:
    """A parameter study over the scenario: a full ``grid`` or ``monte_carlo`` draws."""

    kind: str
    parameters: tuple[SweepParameter, ...]
    runs: int | None = None
    seed: int = 0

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


# --------------------------------------------------------------------------------------
# reading TOML


class _Table:
    """A TOML table being read: typed access by key, every unknown key an error."""

    def __init__(self, data: object, where: str, allowed: Iterable[str] | None = None) -> None:
        _check(isinstance(data, dict), where or "file", "must be a table", data)
        self.data: dict[str, Any] = data  # type: ignore[assignment]
        self.where = where
        if allowed is not None:
            allowed = tuple(allowed)
            for key in self.data:
                if key not in allowed:
                    close = difflib.get_close_matches(key, allowed, n=1)
                    hint = f" (did you mean {close[0]!r}?)" if close else ""
                    raise ScenarioError(
                        _key(where, key), f"unknown key{hint}; known keys: {', '.join(allowed)}"
                    )

    def key(self, name: str) -> str:
        return _key(self.where, name)

    def get(self, name: str, default: Any = None) -> Any:
        return self.data.get(name, default)

    def require(self, name: str) -> Any:
        if name not in self.data:
            raise ScenarioError(self.key(name), "is required")
        return self.data[name]

    def string(self, name: str, default: str | None = None, required: bool = False) -> str | None:
        if required:
            self.require(name)
        if name not in self.data:
            return default
        value = self.data[name]
        _check(isinstance(value, str) and bool(value), self.key(name), "must be a string", value)
        return value

    def table(self, name: str, allowed: Iterable[str] | None = None) -> _Table:
        return _Table(self.data.get(name, {}), self.key(name), allowed)

    def strings(self, name: str, default: Sequence[str] = ()) -> tuple[str, ...]:
        value = self.data.get(name, list(default))
        ok = isinstance(value, list) and all(isinstance(v, str) and v for v in value)
        _check(ok, self.key(name), "must be a list of variable names", value)
        return tuple(value)


_TOP = (
    "extends",
    "scenario",
    "controller",
    "plant",
    "connections",
    "reference",
    "run",
    "noise",
    "measurement",
    "thresholds",
    "golden",
    "sweep",
)
#: Keys holding a path, resolved against the directory of the file that sets them.
_PATH_KEYS = (
    ("controller", "fmu"),
    ("controller", "parameters_file"),
    ("plant", "fmu"),
    ("reference", "file"),
    ("golden", "file"),
)


def _read_toml(path: Path, chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The file's table with ``extends`` merged in and its paths made absolute."""
    if not path.is_file():
        raise ScenarioError(None, "scenario file not found", path)
    try:
        data = tomllib.loads(path.read_text("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(None, f"not valid TOML: {exc}", path) from exc
    _Table(data, "", _TOP)
    for section, name in _PATH_KEYS:
        table = data.get(section)
        if isinstance(table, dict) and isinstance(table.get(name), str):
            table[name] = str((path.parent / table[name]).resolve())
    base_name = data.pop("extends", None)
    if base_name is None:
        return data
    _check(isinstance(base_name, str) and bool(base_name), "extends", "must be a path", base_name)
    base_path = (path.parent / base_name).resolve()
    if base_path in chain or base_path == path.resolve():
        raise ScenarioError("extends", f"{base_name} extends itself (a cycle)")
    try:
        base = _read_toml(base_path, (*chain, path.resolve()))
    except ScenarioError as exc:
        if exc.path == base_path and exc.key is None:
            raise ScenarioError("extends", f"{base_name}: {exc.problem}") from exc
        raise
    base.pop("scenario", None)  # the name and description are the file's own
    return _merge(base, data)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : path
        The TOML file. ``extends = "other.toml"`` merges the file over another one
        (tables key by key, everything else replaced); relative paths in either are
        relative to the file that writes them.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        The file is missing or not TOML, or a key is unknown, missing or bad; the message
        names the file and the key.
    """
    path = Path(path)
    try:
        return parse_scenario(_read_toml(path), name=path.stem, path=path)
    except ScenarioError as exc:
        raise exc.with_path(path) from exc


def parse_scenario(data: Mapping[str, Any], name: str, path: Path | None = None) -> Scenario:
    """Build a :class:`Scenario` from a TOML table (paths already absolute)."""
    top = _Table(dict(data), "", [k for k in _TOP if k != "extends"])
    meta = top.table("scenario", ("description",))
    return Scenario(
        name=name,
        controller=_fmu(top, "controller"),
        plant=_fmu(top, "plant"),
        reference=_reference(top.table("reference", None)),
        run=_run(top.table("run", ("stop_time", "step_size", "start_time"))),
        connections=_connections(
            top.table(
                "connections", ("plant_to_controller", "controller_to_plant", "reference_input")
            )
        ),
        noise=_noise(top.table("noise", ("std", "seed"))),
        measurement=_measurement(top.table("measurement", ("delay", "quantization"))),
        thresholds=_thresholds(top.table("thresholds", METRICS)),
        golden=_golden(top) if "golden" in data else None,
        sweep=_sweep(top) if "sweep" in data else None,
        description=meta.string("description", "") or "",
        path=path,
    )


def _fmu(top: _Table, role: str) -> FmuSetup:
    if role not in top.data:
        raise ScenarioError(role, "is required (a table with 'fmu' or 'build')")
    keys = ("fmu", "build", "parameters", "record")
    t = top.table(role, (*keys, "parameters_file") if role == "controller" else keys)
    path = t.string("fmu")
    build: ControllerBuild | PlantBuild | None = None
    tuned: dict[str, Any] = {}
    if "parameters_file" in t.data:
        tuned_structure, tuned = _parameters_file(t)
        if tuned_structure is not None and "build" not in t.data and path is None:
            build = ControllerBuild(
                n=tuned_structure.n, t=tuned_structure.t, approximator=tuned_structure.approximator
            )
    if "build" in t.data:
        if role == "controller":
            b = t.table("build", ("n", "t", "approximator"))
            build = ControllerBuild(
                **{k: b.get(k) for k in ("n", "t", "approximator") if k in b.data}
            )
        else:
            b = t.table("build", ("model",))
            build = PlantBuild(model=b.get("model", "hydraulic"))
    params = t.table("parameters", None)
    default_record = DEFAULT_CONTROLLER_RECORD if role == "controller" else ()
    if tuned and build is not None and isinstance(build, ControllerBuild):
        structure = (build.n, build.t, build.approximator)
        if tuned_structure is not None and structure != (
            tuned_structure.n,
            tuned_structure.t,
            tuned_structure.approximator,
        ):
            raise ScenarioError(
                _key(role, "parameters_file"),
                f"is for n = {tuned_structure.n}, t = {tuned_structure.t}, "
                f"{tuned_structure.approximator}; the build is n = {build.n}, t = {build.t}, "
                f"{build.approximator}",
            )
    return FmuSetup(
        role=role,
        path=None if path is None else Path(path),
        build=build,
        parameters=_pairs({**tuned, **params.data}),
        record=t.strings("record", default_record),
    )


def _parameters_file(t: _Table) -> tuple[Any, dict[str, Any]]:
    """``(structure or None, values)`` of ``[controller] parameters_file``."""

    key = t.key("parameters_file")
    file = t.string("parameters_file")
    try:
        tuned = read_parameter_file(Path(file or ""))
    except ValueError as exc:
        raise ScenarioError(key, str(exc)) from exc
    return tuned.structure, tuned.values


def _reference(t: _Table) -> ScenarioReference:
    kinds = {
        "step": ("final", "time", "initial"),
        "sine": ("offset", "amplitude", "omega", "phase"),
        "table": ("file", "column"),
    }
    kind = t.require("kind")
    _check(kind in kinds, t.key("kind"), f"must be one of {tuple(kinds)}", kind)
    _Table(t.data, t.where, ("kind", *kinds[kind]))
    if kind == "table":
        file = Path(t.string("file", required=True) or "")
        column = t.string("column")
        try:
            return TableReference.from_csv(file, column)
        except (OSError, ValueError, StopIteration) as exc:
            raise ScenarioError(t.key("file"), str(exc) or f"cannot read {file}") from exc
    values = {k: _finite(t.key(k), v) for k, v in t.data.items() if k != "kind"}
    return StepReference(**values) if kind == "step" else SineReference(**values)


def _run(t: _Table) -> RunSettings:
    return RunSettings(
        stop_time=t.require("stop_time"),
        step_size=t.get("step_size", 1e-4),
        start_time=t.get("start_time", 0.0),
    )


def _connections(t: _Table) -> Connections:
    out: dict[str, Any] = {}
    for name in ("plant_to_controller", "controller_to_plant"):
        if name in t.data:
            out[name] = _pairs(t.table(name, None).data)
    if "reference_input" in t.data:
        out["reference_input"] = t.string("reference_input")
    return Connections(**out)


def _noise(t: _Table) -> NoiseSpec:
    return NoiseSpec(std=t.get("std", 0.0), seed=t.get("seed", 0))


def _measurement(t: _Table) -> MeasurementSpec:
    return MeasurementSpec(delay=t.get("delay", 0), quantization=t.get("quantization", 0.0))


def _thresholds(t: _Table) -> tuple[Threshold, ...]:
    out = []
    for metric, value in t.data.items():
        if isinstance(value, dict):
            b = _Table(value, t.key(metric), ("max", "min"))
            out.append(Threshold(metric, b.get("max"), b.get("min")))
        else:
            out.append(Threshold(metric, maximum=_finite(t.key(metric), value)))
    return tuple(out)


def _golden(top: _Table) -> GoldenSpec:
    t = top.table("golden", ("file", "signals", "every", "dense_until"))
    file = t.string("file", required=True)
    signals = t.table("signals", None)
    tolerances = []
    for name, value in signals.data.items():
        band = _Table(value, signals.key(name), ("atol", "rtol"))
        tolerances.append(SignalTolerance(name, band.get("atol", 0.0), band.get("rtol", 0.0)))
    return GoldenSpec(
        file=Path(file or ""),
        signals=tuple(tolerances),
        every=t.get("every", 10),
        dense_until=t.get("dense_until"),
    )


def _sweep(top: _Table) -> SweepSpec:
    t = top.table("sweep", ("kind", "runs", "seed", "parameters"))
    kind = t.require("kind")
    params = t.table("parameters", None)
    axes = []
    for name, value in params.data.items():
        key = params.key(name)
        if isinstance(value, list):
            axes.append(SweepParameter(name, values=tuple(value)))
        elif isinstance(value, dict):
            d = _Table(value, key, ("values", "relative", "uniform"))
            values = d.get("values")
            _check(
                values is None or isinstance(values, list),
                _key(key, "values"),
                "must be a list",
                values,
            )
            uniform = d.get("uniform")
            _check(
                uniform is None or isinstance(uniform, list),
                _key(key, "uniform"),
                "must be [low, high]",
                uniform,
            )
            axes.append(
                SweepParameter(
                    name,
                    values=None if values is None else tuple(values),
                    relative=d.get("relative"),
                    uniform=None if uniform is None else tuple(uniform),
                )
            )
        else:
            raise ScenarioError(key, f"must be a list or a table, got {value!r}")
    return SweepSpec(kind=kind, parameters=tuple(axes), runs=t.get("runs"), seed=t.get("seed", 0))


# --------------------------------------------------------------------------------------
# running


class FmuBuilder:
    """Builds the project's FMUs on demand into ``directory``, each option set once."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._built: dict[object, Path] = {}

    def path(self, setup: FmuSetup) -> Path:
        """The FMU file of ``setup``: its own path, or the FMU built for its options."""
        if setup.path is not None:
            return setup.path
        build = setup.build
        if build not in self._built:
            out = self.directory / build.label  # type: ignore[union-attr]
            if isinstance(build, ControllerBuild):

                structure = ControllerStructure(
                    n=build.n, t=build.t, approximator=build.approximator
                )
                self._built[build] = build_controller_fmu(out, structure)
            else:

                self._built[build] = build_plant_fmu(out)
        return self._built[build]


def resolve_fmus(scenario: Scenario, builder: FmuBuilder) -> tuple[Path, Path]:
    """``(controller_fmu, plant_fmu)`` for the scenario, building what it asks to build."""
    return builder.path(scenario.controller), builder.path(scenario.plant)


def run_scenario(scenario: Scenario, controller_fmu: str | Path, plant_fmu: str | Path):
    """Co-simulate the scenario with :func:`mtn_fmu.cosim.cosimulate`.

    Returns
    -------
    mtn_fmu.cosim.CosimulationResult

    Raises
    ------
    mtn_fmu.cosim.FmuLoadError, mtn_fmu.cosim.CosimulationError
        As :func:`~mtn_fmu.cosim.cosimulate`.
    """

    run = scenario.run
    return cosimulate(
        controller_fmu,
        plant_fmu,
        scenario.reference,
        run.stop_time,
        run.step_size,
        start_time=run.start_time,
        plant_to_controller=dict(scenario.connections.plant_to_controller),
        controller_to_plant=dict(scenario.connections.controller_to_plant),
        reference_input=scenario.connections.reference_input,
        controller_parameters=scenario.controller.parameter_dict(),
        plant_parameters=scenario.plant.parameter_dict(),
        record_controller=scenario.controller.record,
        record_plant=scenario.plant.record,
        measurement_noise=scenario.noise.samples(run.steps + 1),
        measurement_delay=scenario.measurement.delay,
        quantization=scenario.measurement.quantization,
    )


def scenario_metrics(
    data: NDArray[np.void], output: str, reference: str, control: str | None = None
) -> dict[str, float]:
    """The metrics of :data:`METRICS` of one result (NaN where undefined); the ``u_*``
    metrics need the ``control`` column."""

    nan = float("nan")
    y = np.asarray(data[output], dtype=float)
    r = np.asarray(data[reference], dtype=float)
    out = dict.fromkeys(METRICS, nan)
    if y.size == 0 or not (np.all(np.isfinite(y)) and np.all(np.isfinite(r))):
        return out
    m = tracking_metrics(y, r)
    half = slice(len(y) // 2, None)
    out.update(
        RMSE=m.rmse,
        MAE=m.mae,
        MAPE=m.mape,
        final_error=float(abs(y[-1] - r[-1])),
        mean_error=float(abs(np.mean(y[half] - r[half]))),
    )
    if control is not None and control in (data.dtype.names or ()):
        u = np.asarray(data[control], dtype=float)
        if np.all(np.isfinite(u)):
            out.update(u_ripple=u_ripple(u[half], data["time"]), u_peak=float(np.max(np.abs(u))))
    return out


def u_ripple(u: NDArray[np.float64], time: NDArray[np.float64]) -> float:
    """Standard deviation of ``u`` about its centred moving average over
    :data:`RIPPLE_WINDOW` (SciPy's ``uniform_filter1d``, edges reflected)."""

    if len(u) < 2:
        return 0.0
    h = float(time[1] - time[0])
    width = max(1, round(RIPPLE_WINDOW / h)) if h > 0 else 1
    return float(np.std(u - uniform_filter1d(u, width, mode="reflect")))


# --------------------------------------------------------------------------------------
# signal CSV files (golden results)


def write_signal_csv(path: str | Path, columns: Mapping[str, NDArray[np.float64]]) -> Path:
    """Write columns (``time`` first) as CSV with every float exact (``repr``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(names)
        writer.writerows([[repr(float(v)) for v in row] for row in table])
    return path


def read_signal_csv(path: str | Path) -> dict[str, NDArray[np.float64]]:
    """Read a CSV written by :func:`write_signal_csv` (or FMPy): ``{name: column}``.

    Raises
    ------
    FileNotFoundError, ValueError
        No such file, or not a CSV of numbers with a header row.
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows or not rows[0]:
        raise InputError(f"{path}: empty CSV")
    names = [n.strip().strip('"') for n in rows[0]]
    try:
        table = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    except ValueError as exc:
        raise InputError(f"{path}: not a CSV of numbers: {exc}") from exc
    if table.ndim != 2 or table.shape[1] != len(names) or table.shape[0] == 0:
        raise InputError(f"{path}: expected rows of {len(names)} numbers under the header")
    return {n: table[:, j] for j, n in enumerate(names)}
