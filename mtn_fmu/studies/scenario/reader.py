"""Reading a scenario file (TOML, with ``base`` files merged under it) into a
:class:`~mtn_fmu.studies.scenario.records.Scenario`."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from mtn_fmu.errors import InputError, did_you_mean
from mtn_fmu.outputs import read_input_file
from mtn_fmu.parameter_file import read_parameter_file
from mtn_fmu.reference import SineReference, StepReference, TableReference

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from mtn_fmu.studies.scenario.records import (
    DEFAULT_CONTROLLER_RECORD,
    MAX_SWEEP_RUNS,
    METRICS,
    Connections,
    ControllerBuild,
    FmuSetup,
    GoldenSpec,
    MeasurementSpec,
    NoiseSpec,
    PlantBuild,
    RunSettings,
    Scenario,
    ScenarioError,
    ScenarioReference,
    SignalTolerance,
    SweepParameter,
    SweepSpec,
    Threshold,
    _check,
    _finite,
    _key,
    _pairs,
)

__all__ = [
    "load_scenario",
    "parse_scenario",
]

#: The largest scenario file read (bytes); the shipped ones are below 2 kB.
SCENARIO_FILE_LIMIT = 1024 * 1024
#: How deep tables and arrays may nest in a scenario file (the format needs 4:
#: ``golden.signals.y.atol``); deeper is refused before anything walks it recursively.
MAX_NESTING = 16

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
                    hint = did_you_mean(key, allowed)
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
    if not path.exists():
        raise ScenarioError(None, "scenario file not found", path)
    try:  # a regular file of bounded size: a FIFO or /dev/zero is refused, not read forever
        text = read_input_file(path, "scenario file", limit=SCENARIO_FILE_LIMIT)
    except InputError as exc:  # the message without the path, which ScenarioError adds
        raise ScenarioError(None, str(exc).replace(f" {path}", "", 1), path) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(None, f"not valid TOML: {exc}", path) from exc
    except RecursionError as exc:  # arrays or inline tables nested some hundred deep
        raise ScenarioError(None, "not valid TOML: nested too deeply", path) from exc
    if _depth(data) > MAX_NESTING:
        raise ScenarioError(None, f"tables or arrays nested deeper than {MAX_NESTING}", path)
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
    if len(chain) >= MAX_NESTING:
        raise ScenarioError("extends", f"more than {MAX_NESTING} files extend one another")
    try:
        base = _read_toml(base_path, (*chain, path.resolve()))
    except ScenarioError as exc:
        if exc.path == base_path and exc.key is None:
            raise ScenarioError("extends", f"{base_name}: {exc.problem}") from exc
        raise
    base.pop("scenario", None)  # the name and description are the file's own
    return _merge(base, data)


def _depth(value: object, limit: int = MAX_NESTING + 1) -> int:
    """How deep tables and arrays nest in ``value`` (counted up to ``limit``), without
    recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth >= limit:
            return deepest
        if isinstance(item, dict):
            stack += [(v, depth + 1) for v in item.values()]
        elif isinstance(item, list):
            stack += [(v, depth + 1) for v in item]
    return deepest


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
        run=_run(
            top.table(
                "run", ("stop_time", "step_size", "start_time", "plant_interface", "me_tolerance")
            )
        ),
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
        plant_interface=t.get("plant_interface"),
        me_tolerance=t.get("me_tolerance"),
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
    t = top.table("sweep", ("kind", "runs", "seed", "run_limit", "parameters"))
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
    return SweepSpec(
        kind=kind,
        parameters=tuple(axes),
        runs=t.get("runs"),
        seed=t.get("seed", 0),
        run_limit=t.get("run_limit", MAX_SWEEP_RUNS),
    )
