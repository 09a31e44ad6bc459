"""Robustness margins of a controller setup on a plant FMU (``mtn-fmu margins``).

An adaptive controller is judged by how much plant change, sensor imperfection and loop
delay it takes before it stops tracking. :func:`run_margins` co-simulates a controller FMU
(with a parameter set) against a plant FMU over the cases of :func:`margin_cases`, each on
every scenario of the study (the paper's unit step and sine by default):

========== ===========================================================================
group      cases
========== ===========================================================================
nominal    the plant as it is
plant      each plant constant alone times 0.5, 0.67, 1.5 and 2
monte      all constants at once, each uniform within +-30 % (200 seeded variants)
noise      white Gaussian noise on the measured output, std 1e-6, 1e-5, 1e-4
quantise   the measured output rounded to 16 bits over the travel
delay      1, 2 and 3 extra samples of loop delay
u_limit    ``u`` limited to +-0.5 (a valve's range)
========== ===========================================================================

Each run gives the metrics of :func:`mtn_fmu.scenario.scenario_metrics` (RMSE, final error,
mean error and ``u`` ripple over the second half, peak ``|u|``) or the time at which it
stopped (diverged), and is judged by :class:`MarginTargets` against the nominal run of its
scenario. The runs go through the sweep machinery (:func:`mtn_fmu.sweep.run_tasks`: local
worker processes or a Dask cluster). Written to the output directory: ``margins.csv``
(every run), ``margins.md`` (the summary by group and scenario, then every failing run)
and ``margins.png``.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mtn_fmu.paper import SCENARIOS
from mtn_fmu.paper import Scenario as StudyScenario
from mtn_fmu.scenario import (
    Connections,
    FmuSetup,
    MeasurementSpec,
    NoiseSpec,
    RunSettings,
    Scenario,
)

__all__ = [
    "GROUPS",
    "MarginCase",
    "MarginRow",
    "MarginSpec",
    "MarginTargets",
    "MarginsResult",
    "TunedStudy",
    "margin_cases",
    "plant_constants",
    "run_margins",
    "tuned_study",
]

ParameterValue = float | int | bool | str

#: The case groups, in the order of the tables.
GROUPS = ("nominal", "plant", "monte_carlo", "noise", "quantisation", "delay", "u_limit")


@dataclass(frozen=True)
class MarginSpec:
    """What the study varies. The defaults are the full study of the README.

    Attributes
    ----------
    factors : tuple of float
        Multipliers of each plant constant, one at a time.
    monte_carlo_runs, spread, seed : int, float, int
        Variants with every constant uniform within ``nominal (1 +- spread)``, drawn from
        NumPy's PCG64 generator with ``seed`` (which also seeds the noise).
    noise_levels : tuple of float
        Standard deviations of the measurement noise.
    quantization_bits, travel : int, float
        The measured output rounded to ``travel / 2**bits``.
    delays : tuple of int
        Extra samples of loop delay.
    u_limit : float
        ``control.u_min = -u_limit``, ``control.u_max = u_limit``.
    scenarios : tuple of mtn_fmu.paper.Scenario
        Reference, horizon and communication step of each scenario.
    """

    factors: tuple[float, ...] = (0.5, 0.67, 1.5, 2.0)
    monte_carlo_runs: int = 200
    spread: float = 0.3
    seed: int = 0
    noise_levels: tuple[float, ...] = (1e-6, 1e-5, 1e-4)
    quantization_bits: int = 16
    travel: float = 2.0
    delays: tuple[int, ...] = (1, 2, 3)
    u_limit: float = 0.5
    scenarios: tuple[StudyScenario, ...] = field(
        default_factory=lambda: (SCENARIOS["step"], SCENARIOS["tracking"])
    )
    #: the ``u`` limit case as a range ``(u_min, u_max)`` instead of ``+-u_limit`` (a
    #: tuned plant's: its own input range narrowed)
    u_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, rule: str, value: object) -> None:
            if not ok:
                raise ValueError(f"margins: {name} {rule}, got {value!r}")

        for f in self.factors:
            need(math.isfinite(f) and f > 0, "factors", "must be finite numbers > 0", self.factors)
        need(
            isinstance(self.monte_carlo_runs, int) and self.monte_carlo_runs >= 0,
            "monte_carlo_runs",
            "must be an integer >= 0",
            self.monte_carlo_runs,
        )
        need(0 < self.spread < 1, "spread", "must be in (0, 1)", self.spread)
        for s in self.noise_levels:
            need(math.isfinite(s) and s > 0, "noise_levels", "must be > 0", self.noise_levels)
        need(
            isinstance(self.quantization_bits, int) and 1 <= self.quantization_bits <= 52,
            "quantization_bits",
            "must be an integer in 1..52",
            self.quantization_bits,
        )
        need(math.isfinite(self.travel) and self.travel > 0, "travel", "must be > 0", self.travel)
        for d in self.delays:
            need(isinstance(d, int) and d >= 1, "delays", "must be integers >= 1", self.delays)
        need(
            math.isfinite(self.u_limit) and self.u_limit > 0, "u_limit", "must be > 0", self.u_limit
        )
        need(bool(self.scenarios), "scenarios", "must not be empty", self.scenarios)

    @property
    def u_bound(self) -> float:
        """The largest ``|u|`` the ``u`` limit case allows."""
        if self.u_range is not None:
            return max(abs(self.u_range[0]), abs(self.u_range[1]))
        return self.u_limit

    @property
    def quantization(self) -> float:
        """The quantisation step ``travel / 2**bits``."""
        return self.travel / 2**self.quantization_bits

    @classmethod
    def quick(cls) -> MarginSpec:
        """A short study for tests: two factors, four variants, the middle noise level,
        the largest delay, horizons of 1 s (step) and 2 s (sine)."""
        step, sine = SCENARIOS["step"], SCENARIOS["tracking"]
        return cls(
            factors=(0.5, 2.0),
            monte_carlo_runs=4,
            noise_levels=(1e-5, 1e-4),
            delays=(3,),
            scenarios=(
                dataclasses.replace(step, stop_time=1.0),
                dataclasses.replace(sine, stop_time=2.0),
            ),
        )


@dataclass(frozen=True)
class MarginTargets:
    """What each run must achieve (the robustness issue's targets), relative to the nominal
    run of the same scenario where a ratio is asked.

    * every run: no divergence;
    * nominal, plant, Monte Carlo: ``final_error <= final_error``, ``RMSE <= plant_rmse_ratio``
      times nominal; the nominal also ``u_ripple <= nominal_ripple``;
    * noise up to ``moderate_noise``: ``RMSE <= noise_rmse_ratio`` times nominal,
      ``u_ripple <= noise_ripple``; stronger noise and quantisation:
      ``mean_error <= mean_error``;
    * delay and the ``u`` limit: ``final_error <= final_error`` (still tracking); the limit
      also ``u_peak <= u_limit``.
    """

    final_error: float = 1e-3
    plant_rmse_ratio: float = 1.5
    nominal_ripple: float = 1e-3
    moderate_noise: float = 1e-5
    noise_rmse_ratio: float = 1.1
    noise_ripple: float = 1e-2
    mean_error: float = 1e-3

    def failures(self, row: MarginRow, nominal: MarginRow | None, u_limit: float) -> list[str]:
        """The targets ``row`` misses (empty if it meets them all)."""
        m = row.metrics
        if row.diverged:
            at = "" if row.stopped_at is None else f" at {row.stopped_at:.4g} s"
            return [f"diverged{at}"]
        out: list[str] = []

        def at_most(name: str, value: float, bound: float) -> None:
            if not value <= bound:  # NaN fails
                out.append(f"{name} {value:.3g} > {bound:.3g}")

        base = nominal.metrics["RMSE"] if nominal is not None and not nominal.diverged else math.nan
        group = row.case.group
        if group in ("nominal", "plant", "monte_carlo"):
            at_most("final error", m["final_error"], self.final_error)
            at_most("RMSE", m["RMSE"], self.plant_rmse_ratio * base)
            if group == "nominal":
                at_most("u ripple", m["u_ripple"], self.nominal_ripple)
        elif group == "noise" and row.case.noise_std <= self.moderate_noise:
            at_most("RMSE", m["RMSE"], self.noise_rmse_ratio * base)
            at_most("u ripple", m["u_ripple"], self.noise_ripple)
        elif group in ("noise", "quantisation"):
            at_most("mean error", m["mean_error"], self.mean_error)
        elif group in ("delay", "u_limit"):
            at_most("final error", m["final_error"], self.final_error)
            if group == "u_limit":
                at_most("peak |u|", m["u_peak"], u_limit * (1 + 1e-12))
        return out


@dataclass(frozen=True)
class MarginCase:
    """One perturbation of the loop (applied to every scenario of the study)."""

    group: str
    label: str
    plant_parameters: tuple[tuple[str, float], ...] = ()
    controller_parameters: tuple[tuple[str, float], ...] = ()
    noise_std: float = 0.0
    noise_seed: int = 0
    delay: int = 0
    quantization: float = 0.0

    def __post_init__(self) -> None:
        if self.group not in GROUPS:
            raise ValueError(f"margin case group must be one of {GROUPS}, got {self.group!r}")


@dataclass(frozen=True)
class MarginRow:
    """The outcome of one case on one scenario."""

    index: int
    scenario: str
    case: MarginCase
    diverged: bool
    stopped_at: float | None
    metrics: Mapping[str, float]
    message: str = ""
    failures: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass(frozen=True)
class MarginsResult:
    """All rows, the tables and where they were written."""

    rows: tuple[MarginRow, ...]
    summary: str
    output_dir: Path | None
    wall_time: float
    workers: int

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    @property
    def failed(self) -> tuple[MarginRow, ...]:
        return tuple(r for r in self.rows if not r.passed)

    def headline(self) -> str:
        bad = len(self.failed)
        verdict = "every run meets its targets" if not bad else f"{bad} run(s) miss a target"
        return (
            f"{len(self.rows)} runs in {self.wall_time:.0f} s ({self.workers} workers): {verdict}"
        )


def _initial_state(name: str) -> bool:
    """Whether a parameter's name says it is an initial state (``x0..``, ``.._0``,
    ``.._start``, ``theta0``-like), not a physical constant."""
    import re

    return bool(
        name.startswith("x0") or name.endswith(("_0", "_start")) or re.fullmatch(r"[a-z]+0", name)
    )


def plant_constants(plant_fmu: str | Path) -> dict[str, float]:
    """The plant's physical constants: its Real parameters with a finite, non-zero start
    value, without the initial state (names starting ``x0``, ending ``_0`` or ``_start``,
    or a lower-case word and ``0``)."""
    from fmpy import read_model_description

    md = read_model_description(str(plant_fmu))
    out = {}
    for v in md.modelVariables:
        real = v.type in ("Real", "Float64")  # FMI 2.0, FMI 3.0
        if v.causality != "parameter" or not real or _initial_state(v.name):
            continue
        value = float(v.start) if v.start is not None else math.nan
        if math.isfinite(value) and value != 0.0:
            out[v.name] = value
    return out


def margin_cases(spec: MarginSpec, constants: Mapping[str, float]) -> list[MarginCase]:
    """The cases of the study, in table order (see the module docstring)."""
    cases = [MarginCase("nominal", "nominal")]
    for name, value in constants.items():
        for f in spec.factors:
            cases.append(MarginCase("plant", f"{name} x{f:g}", ((name, value * f),)))
    rng = np.random.default_rng(spec.seed)
    for i in range(spec.monte_carlo_runs):
        draws = rng.uniform(1 - spec.spread, 1 + spec.spread, len(constants))
        values = tuple((n, v * d) for (n, v), d in zip(constants.items(), draws, strict=True))
        cases.append(MarginCase("monte_carlo", f"variant {i}", values))
    for j, std in enumerate(spec.noise_levels):
        cases.append(
            MarginCase("noise", f"noise std {std:g}", noise_std=std, noise_seed=spec.seed + j + 1)
        )
    cases.append(
        MarginCase(
            "quantisation",
            f"{spec.quantization_bits} bits over {spec.travel:g}",
            quantization=spec.quantization,
        )
    )
    for d in spec.delays:
        cases.append(MarginCase("delay", f"{d} sample(s) of delay", delay=d))
    if spec.u_range is not None:
        lo, hi = spec.u_range
        cases.append(
            MarginCase(
                "u_limit",
                f"u in [{lo:.4g}, {hi:.4g}]",
                controller_parameters=(("control.u_min", lo), ("control.u_max", hi)),
            )
        )
        return cases
    limit = spec.u_limit
    cases.append(
        MarginCase(
            "u_limit",
            f"|u| <= {limit:g}",
            controller_parameters=(("control.u_min", -limit), ("control.u_max", limit)),
        )
    )
    return cases


def _base_scenario(
    study: StudyScenario,
    controller_fmu: Path,
    plant_fmu: Path,
    controller_parameters: Mapping[str, ParameterValue],
    plant_parameters: Mapping[str, ParameterValue],
    connections: Connections,
) -> Scenario:
    control = connections.controller_to_plant[0][0]
    return Scenario(
        name=study.name,
        controller=FmuSetup(
            "controller",
            path=controller_fmu,
            parameters=tuple(controller_parameters.items()),
            record=(control,),
        ),
        plant=FmuSetup("plant", path=plant_fmu, parameters=tuple(plant_parameters.items())),
        reference=study.reference,
        run=RunSettings(stop_time=study.stop_time, step_size=study.step_size),
        connections=connections,
    )


def run_margins(
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    *,
    spec: MarginSpec | None = None,
    targets: MarginTargets | None = None,
    controller_parameters: Mapping[str, ParameterValue] | None = None,
    plant_parameters: Mapping[str, ParameterValue] | None = None,
    connections: Connections | None = None,
    constants: Mapping[str, float] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    output_dir: str | Path | None = None,
    progress: bool = False,
    title: str = "",
) -> MarginsResult:
    """Run the study and judge every run.

    Parameters
    ----------
    controller_fmu, plant_fmu : path
        FMI 2.0 or 3.0 co-simulation FMUs (the native ones run in cosimulate's native loop,
        many times faster).
    spec, targets : MarginSpec, MarginTargets, optional
        What to vary and what each run must meet (defaults: the full study).
    controller_parameters, plant_parameters : mapping, optional
        Start values, by variable name (the setup under study); the cases' own values
        (a plant constant, the ``u`` limit) are set on top.
    connections : mtn_fmu.scenario.Connections, optional
        By variable name; default ``y -> y``, ``u -> u``, ``y_ref``.
    constants : mapping, optional
        The plant constants to vary and their nominal values (default: every physical
        constant of the plant FMU, :func:`plant_constants`, with ``plant_parameters``
        applied).
    workers, scheduler : int, str, optional
        As :func:`mtn_fmu.sweep.run_tasks`.
    output_dir : path, optional
        Where ``margins.csv``, ``margins.md`` and ``margins.png`` go (none if ``None``).
    progress : bool
        A progress bar (``tqdm``).
    title : str
        The heading of ``margins.md``.

    Raises
    ------
    ValueError, mtn_fmu.cosim.FmuLoadError
        An FMU is missing or unusable, a name is unknown (raised by the nominal run, before
        the study).
    """
    from tqdm import tqdm

    from mtn_fmu.sweep import RunOutcome, RunTask, SweepRun, execute_run, run_tasks

    spec = spec or MarginSpec()
    targets = targets or MarginTargets()
    controller_fmu, plant_fmu = Path(controller_fmu), Path(plant_fmu)
    for path in (controller_fmu, plant_fmu):
        if not path.is_file():
            raise ValueError(f"FMU not found: {path}")
    connections = connections or Connections()
    plant_parameters = dict(plant_parameters or {})
    if constants is None:
        constants = {**plant_constants(plant_fmu)}
        constants.update(
            {k: float(v) for k, v in plant_parameters.items() if k in constants}  # type: ignore[arg-type]
        )
    cases = margin_cases(spec, constants)
    bases = {
        s.name: _base_scenario(
            s,
            controller_fmu,
            plant_fmu,
            dict(controller_parameters or {}),
            plant_parameters,
            connections,
        )
        for s in spec.scenarios
    }
    tasks = []
    index = 0
    for case in cases:
        for base in bases.values():
            scenario = base.with_changes(
                controller_parameters=dict(case.controller_parameters),
                plant_parameters=dict(case.plant_parameters),
                noise=NoiseSpec(std=case.noise_std, seed=case.noise_seed),
                measurement=MeasurementSpec(delay=case.delay, quantization=case.quantization),
            )
            run = SweepRun(index, (("case", index),))
            tasks.append(RunTask(scenario, run, str(controller_fmu), str(plant_fmu)))
            index += 1
    # the nominal runs first, in this process: an unusable FMU or name raises here
    t0 = time.perf_counter()
    outcomes: dict[int, RunOutcome] = {}
    first = len(bases)
    for task in tasks[:first]:
        outcome = execute_run(task)
        if outcome.status != "ok" and outcome.stopped_at is None:
            raise ValueError(
                f"margins: the nominal {task.scenario.name} run failed: {outcome.message}"
            )
        outcomes[outcome.index] = outcome
    bar = tqdm(total=len(tasks), initial=first, unit="run", disable=None if progress else True)

    def sink(outcome: RunOutcome) -> None:
        outcomes[outcome.index] = outcome
        bar.update(1)

    try:
        run_tasks(tasks[first:], sink, workers=workers, scheduler=scheduler)
    finally:
        bar.close()
    wall = time.perf_counter() - t0

    rows = _rows(tasks, cases, list(bases), outcomes, targets, spec.u_bound)
    summary = _summary(rows, spec, targets, title)
    used = 1 if len(tasks) <= first + 1 else (workers or _cpu_count())
    result = MarginsResult(tuple(rows), summary, None, wall, used)
    if output_dir is not None:
        out = Path(output_dir)
        out.mkdir(parents=True, exist_ok=True)
        _write_csv(out / "margins.csv", rows)
        _plot(out / "margins.png", rows, targets, title)
        (out / "margins.md").write_text(summary, "utf-8")
        result = dataclasses.replace(result, output_dir=out)
    return result


@dataclass(frozen=True)
class TunedStudy:
    """The margins study of a plant commissioned by ``mtn-fmu tune``, from its file."""

    spec: MarginSpec
    targets: MarginTargets
    controller_parameters: dict[str, ParameterValue]
    structure: Any  #: mtn_fmu.parameters.ControllerStructure
    connections: Connections
    plant: str  #: the plant FMU's file name, as the file records it


def tuned_study(path: str | Path, quick: bool = False) -> TunedStudy:
    """The study for the plant a parameters file of ``mtn-fmu tune`` was made for: its
    controller values and structure, its connections, and cases scaled to the plant:

    * the scenarios are the check's step of ``y_step`` from the output at rest and its sine
      (0.4 ``y_step`` around the middle of the move at the frequency it was checked at),
      at the file's sample time;
    * noise of 1e-6, 1e-5, 1e-4 times ``y_step``; 16 bits over ``4 y_step``;
    * the ``u`` limit case: the input range narrowed by 12.5 % of its span at each end;
    * targets in proportion: final and mean errors within 4 % of ``y_step`` (the check's
      sine target, 10 % of its amplitude; its step target is 1 %), ``u`` ripples in
      proportion to the input span (the hydraulic study's over its span of 10).

    ``quick``: as :meth:`MarginSpec.quick` (two factors, four variants, two noise levels,
    the largest delay), the sine one period after its transient.

    Raises
    ------
    ValueError
        The file is not a parameters file of ``mtn-fmu tune`` (no ``[tune]`` table with
        the step, the output at rest, the sample time and the input range).
    """
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]

    from mtn_fmu.reference import SineReference, StepReference
    from mtn_fmu.tune import read_parameters_file

    path = Path(path)
    tuned = read_parameters_file(path)
    table = tomllib.loads(path.read_text("utf-8")).get("tune", {})
    need = ("y_step", "output_at_rest", "sample_time", "u_limits", "connections")
    missing = [k for k in need if k not in table]
    if missing or tuned.structure is None:
        raise ValueError(
            f"{path} is not a file of mtn-fmu tune (its [tune] table lacks "
            f"{', '.join(missing) or '[structure]'}); --parameters needs one"
        )
    y_step, y0, h = (
        float(table["y_step"]),
        float(table["output_at_rest"]),
        float(table["sample_time"]),
    )
    lo, hi = (float(v) for v in table["u_limits"])
    step_time = float(table.get("step_time", 100.0 / float(table.get("bandwidth", 1.0 / h))))
    omega = float(table.get("sine_omega", float(table.get("bandwidth", 1.0)) / 12.0))
    phase = float(table.get("sine_phase", 0.0))  # the check's: from its lowest point, at rest
    period = 2.0 * math.pi / omega
    sine_time = float(table.get("sine_time", step_time + 2.0 * period))
    if quick:
        sine_time = min(sine_time, step_time + period)
    whole = lambda t: h * max(1, round(t / h))  # noqa: E731 - whole samples
    scenarios = (
        StudyScenario(
            "step", f"step of {y_step:g}", StepReference(y0 + y_step), whole(step_time), h
        ),
        StudyScenario(
            "tracking",
            f"sine 0.4 x {y_step:g} at {omega:.3g} rad/s",
            SineReference(y0 + 0.5 * y_step, 0.4 * y_step, omega, phase),
            whole(sine_time),
            h,
        ),
    )
    span = hi - lo
    base = MarginSpec.quick() if quick else MarginSpec()
    spec = dataclasses.replace(
        base,
        noise_levels=tuple(level * y_step for level in base.noise_levels),
        travel=4.0 * y_step,
        scenarios=scenarios,
        u_range=(lo + 0.125 * span, hi - 0.125 * span),
        u_limit=max(abs(lo), abs(hi)),
    )
    defaults = MarginTargets()
    targets = MarginTargets(
        final_error=0.04 * y_step,
        plant_rmse_ratio=defaults.plant_rmse_ratio,
        nominal_ripple=defaults.nominal_ripple * span / 10.0,
        moderate_noise=defaults.moderate_noise * y_step,
        noise_rmse_ratio=defaults.noise_rmse_ratio,
        noise_ripple=defaults.noise_ripple * span / 10.0,
        mean_error=0.04 * y_step,
    )
    out_name, in_name = _connection_names(table["connections"])
    connections = Connections(
        plant_to_controller=((out_name, "y"),), controller_to_plant=(("u", in_name),)
    )
    return TunedStudy(
        spec, targets, dict(tuned.values), tuned.structure, connections, str(table.get("plant", ""))
    )


def _connection_names(pairs: Sequence[str]) -> tuple[str, str]:
    """``(plant output, plant input)`` of the file's ``["out -> y", "u -> in"]``."""
    try:
        out_name = pairs[0].split("->")[0].strip()
        in_name = pairs[1].split("->")[1].strip()
    except (IndexError, AttributeError) as exc:
        raise ValueError(f"the file's connections {pairs!r} are not 'out -> y', 'u -> in'") from exc
    return out_name, in_name


def _cpu_count() -> int:
    import os

    return os.cpu_count() or 1


def _rows(
    tasks: Sequence[Any],
    cases: Sequence[MarginCase],
    scenarios: Sequence[str],
    outcomes: Mapping[int, Any],
    targets: MarginTargets,
    u_limit: float,
) -> list[MarginRow]:
    raw: list[MarginRow] = []
    for task in tasks:
        i = task.run.index
        o = outcomes[i]
        case = cases[i // len(scenarios)]
        metrics = dict(o.metrics)
        diverged = o.status != "ok" or not all(
            math.isfinite(metrics.get(k, math.nan)) for k in ("RMSE", "final_error")
        )
        raw.append(
            MarginRow(i, task.scenario.name, case, diverged, o.stopped_at, metrics, o.message)
        )
    nominal = {r.scenario: r for r in raw if r.case.group == "nominal"}
    return [
        dataclasses.replace(
            r, failures=tuple(targets.failures(r, nominal.get(r.scenario), u_limit))
        )
        for r in raw
    ]


_COLUMNS = ("RMSE", "final_error", "mean_error", "u_ripple", "u_peak")


def _write_csv(path: Path, rows: Sequence[MarginRow]) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "index",
                "scenario",
                "group",
                "case",
                "diverged",
                "stopped_at",
                *_COLUMNS,
                "passed",
                "failures",
                "parameters",
            ]
        )
        for r in rows:
            params = "; ".join(
                f"{k}={v!r}" for k, v in (*r.case.plant_parameters, *r.case.controller_parameters)
            )
            w.writerow(
                [
                    r.index,
                    r.scenario,
                    r.case.group,
                    r.case.label,
                    int(r.diverged),
                    "" if r.stopped_at is None else repr(r.stopped_at),
                    *(repr(float(r.metrics.get(c, math.nan))) for c in _COLUMNS),
                    int(r.passed),
                    "; ".join(r.failures),
                    params,
                ]
            )


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "-"
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.1e}"


def _summary(
    rows: Sequence[MarginRow], spec: MarginSpec, targets: MarginTargets, title: str
) -> str:
    """The summary table (one row per group and scenario, with the case itself for the
    groups of one case per level) and the failing runs."""
    lines = [f"# Margins{': ' + title if title else ''}", ""]
    nominal = {r.scenario: r for r in rows if r.case.group == "nominal"}
    lines.append(
        "| scenario | case | runs | diverged | RMSE (worst) | RMSE / nominal | final error (worst) "
        "| mean error (worst) | u ripple (worst) | peak abs(u) (worst) | meets targets |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for scenario in dict.fromkeys(r.scenario for r in rows):
        base = nominal.get(scenario)
        base_rmse = base.metrics["RMSE"] if base is not None and not base.diverged else math.nan
        for label, group_rows in _groups(rows, scenario):
            ok = [r for r in group_rows if not r.diverged]

            def worst(key: str, rows_: Sequence[MarginRow] = ok) -> float:
                values = [float(r.metrics.get(key, math.nan)) for r in rows_]
                values = [v for v in values if math.isfinite(v)]
                return max(values) if values else math.nan

            diverged = len(group_rows) - len(ok)
            passed = sum(r.passed for r in group_rows)
            lines.append(
                f"| {scenario} | {label} | {len(group_rows)} | {diverged} | "
                f"{_fmt(worst('RMSE'))} | {_fmt(worst('RMSE') / base_rmse)} | "
                f"{_fmt(worst('final_error'))} | {_fmt(worst('mean_error'))} | "
                f"{_fmt(worst('u_ripple'))} | {_fmt(worst('u_peak'))} | "
                f"{'yes' if passed == len(group_rows) else f'no ({len(group_rows) - passed})'} |"
            )
    failing = [r for r in rows if not r.passed]
    lines += ["", f"{len(rows)} runs, {len(failing)} missing a target.", ""]
    if failing:
        lines += ["| scenario | group | case | what |", "|---|---|---|---|"]
        for r in failing:
            lines.append(
                f"| {r.scenario} | {r.case.group} | {r.case.label} | {'; '.join(r.failures)} |"
            )
        lines.append("")
    t = targets
    lines.append(
        "Targets: no divergence; nominal, plant and Monte Carlo: "
        f"final error <= {t.final_error:g}, "
        f"RMSE <= {t.plant_rmse_ratio:g} x nominal, nominal u ripple <= {t.nominal_ripple:g}; "
        f"noise std <= {t.moderate_noise:g}: RMSE <= {t.noise_rmse_ratio:g} x nominal, u ripple "
        f"<= {t.noise_ripple:g}; stronger noise and quantisation: mean error <= {t.mean_error:g}; "
        f"delay and u limit: final error <= {t.final_error:g}, peak |u| <= {spec.u_limit:g}. "
        "Mean error and u ripple over the second half of each run."
    )
    return "\n".join(lines) + "\n"


def _groups(rows: Sequence[MarginRow], scenario: str) -> list[tuple[str, list[MarginRow]]]:
    """``(label, rows)`` in table order: one line per group, but one per case for the groups
    whose cases are levels (noise, quantisation, delay, u limit)."""
    out: list[tuple[str, list[MarginRow]]] = []
    mine = [r for r in rows if r.scenario == scenario]
    for group in GROUPS:
        group_rows = [r for r in mine if r.case.group == group]
        if not group_rows:
            continue
        if group in ("plant", "monte_carlo"):
            name = (
                "each constant x "
                + ", ".join(dict.fromkeys(r.case.label.split(" x")[1] for r in group_rows))
                if group == "plant"
                else f"Monte Carlo, {len(group_rows)} variants"
            )
            out.append((name, group_rows))
        else:
            out += [(r.case.label, [r]) for r in group_rows]
    return out


def _plot(path: Path, rows: Sequence[MarginRow], targets: MarginTargets, title: str) -> None:
    """Per scenario: RMSE over nominal and final error of every run, by group."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r.scenario for r in rows))
    fig, axes = plt.subplots(2, len(scenarios), figsize=(6 * len(scenarios), 6.5), squeeze=False)
    for j, scenario in enumerate(scenarios):
        mine = [r for r in rows if r.scenario == scenario]
        nominal = next((r for r in mine if r.case.group == "nominal"), None)
        base = nominal.metrics["RMSE"] if nominal is not None and not nominal.diverged else math.nan
        for i, (key, bound, label) in enumerate(
            (
                ("RMSE", targets.plant_rmse_ratio, "RMSE / nominal"),
                ("final_error", targets.final_error, "final error"),
            )
        ):
            ax = axes[i][j]
            for g, group in enumerate(GROUPS):
                pts = [r for r in mine if r.case.group == group]
                values = [
                    (float(r.metrics.get(key, math.nan)) / (base if key == "RMSE" else 1.0))
                    for r in pts
                    if not r.diverged
                ]
                xs = (
                    g + np.linspace(-0.3, 0.3, len(values))
                    if len(values) > 1
                    else [g] * len(values)
                )
                ax.scatter(xs, values, s=8)
                diverged = sum(r.diverged for r in pts)
                if diverged:
                    ax.annotate(
                        f"{diverged} diverged",
                        (g, 1.0),
                        xycoords=("data", "axes fraction"),
                        ha="center",
                        va="top",
                        color="red",
                        fontsize=7,
                    )
            ax.axhline(bound, color="k", ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set_xticks(range(len(GROUPS)), GROUPS, rotation=30, fontsize=7)
            ax.set_ylabel(label)
            ax.set_title(f"{scenario}" if i == 0 else "")
            ax.grid(True, alpha=0.3)
    fig.suptitle(f"Margins{': ' + title if title else ''}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
