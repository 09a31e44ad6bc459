"""Parameter sweeps and Monte Carlo studies over a scenario (``mtn-fmu sweep``).

The ``[sweep]`` table of a scenario file (``scenarios/README.md``) is expanded into runs
(:func:`expand_runs`): the full grid of its value lists, or ``runs`` Monte Carlo draws from
one seeded generator. :func:`run_sweep` co-simulates every run, in this process
(``workers=1``), in local worker processes (``concurrent.futures``, the default: one per
CPU) or on a Dask cluster (``scheduler="tcp://host:8786"``, through ``dask.distributed``),
and writes into its output directory:

* ``sweep.json``: what the sweep is (its fingerprint, the runs);
* ``runs.jsonl``: one line per finished run, appended and flushed as each finishes;
* ``results.csv``: the table, one row per run in run order, every float exact (``repr``);
* ``summary.md``, ``metrics.png`` (metric distributions), ``worst.png`` (the worst runs),
  ``parameters.png`` (each metric against each swept parameter).

A run that fails (the co-simulation stops, a parameter is refused) is a row with
``status = failed`` and its message; one whose worker dies (a signal: ``crashed``) or
that has no result within its timeout (``timeout``) too; the sweep goes on
(:mod:`mtn_fmu.studies.runs`). Running the same sweep again into the same directory resumes
it: runs already in ``runs.jsonl`` are not redone, except the ``crashed`` and ``timeout``
ones (and the ``failed`` ones with ``retry_failed``). The table does not depend on where or
in which order the runs ran.

Every file is written atomically (:mod:`mtn_fmu.outputs`), the journal a whole line at a
time; the output directory is locked for the run (a second sweep into it refuses); the
previous ``summary.md``, table and plots are removed when a run starts, so that a run that
fails or is interrupted never leaves an earlier verdict behind. Interrupted (SIGINT,
SIGTERM: :class:`~mtn_fmu.studies.runs.StudyInterrupted`), the sweep writes the table and
the summary of the runs done so far before it stops.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import itertools
import math
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from fmpy import read_model_description
from tqdm import tqdm

from mtn_fmu.outputs import (
    OutputLock,
    atomic_write,
    atomic_write_text,
    markdown_cell,
    remove_outputs,
)
from mtn_fmu.plotting import subplots
from mtn_fmu.studies.journal import Journal
from mtn_fmu.studies.runs import (
    CRASHED,
    OK,
    TIMEOUT,
    RunOutcome,
    RunTask,
    StudyInterrupted,
    SweepError,
    SweepRun,
    check_run_timeout,
    run_tasks,
)
from mtn_fmu.studies.scenario import (
    METRICS,
    FmuBuilder,
    NoiseSpec,
    Scenario,
    ScenarioError,
    SweepParameter,
    plant_interface,
    resolve_fmus,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "RunOutcome",
    "RunTask",
    "SweepError",
    "SweepResult",
    "SweepRun",
    "apply_run",
    "expand_runs",
    "nominal_values",
    "run_sweep",
    "run_tasks",
]


@dataclass(frozen=True)
class SweepResult:
    """The sweep after this invocation: counts, timing, the table and where it is."""

    output_dir: Path
    total: int
    done: int
    failed: int
    violated: int
    new_runs: int
    wall_time: float
    rows: tuple[dict[str, Any], ...]
    columns: tuple[str, ...]
    crashed: int = 0  #: of ``failed``: the worker died (a signal)
    timed_out: int = 0  #: of ``failed``: no result within the run timeout
    #: how the plant ran (``describe_interface``)
    plant_interface: str = "co-simulation"

    @property
    def complete(self) -> bool:
        return self.done == self.total

    @property
    def runs_per_minute(self) -> float:
        """Throughput of this invocation (new runs only)."""
        return 60.0 * self.new_runs / self.wall_time if self.wall_time > 0 else float("nan")

    @property
    def table_path(self) -> Path:
        return self.output_dir / "results.csv"

    def headline(self) -> str:
        state = "complete" if self.complete else f"incomplete ({self.total - self.done} to go)"
        how = ", ".join(
            f"{n} {what}"
            for n, what in ((self.crashed, "crashed"), (self.timed_out, "timeout"))
            if n
        )
        return (
            f"{self.done} of {self.total} runs done, {state}: {self.failed} failed"
            f"{f' ({how})' if how else ''}, {self.violated} outside the thresholds; "
            f"{self.new_runs} run(s) now in "
            f"{self.wall_time:.1f} s ({self.runs_per_minute:.1f} runs/min)"
        )


# --------------------------------------------------------------------------------------
# expanding the study


def nominal_values(
    scenario: Scenario, controller_fmu: str | Path, plant_fmu: str | Path
) -> dict[str, float | int]:
    """Each swept parameter's nominal value: the scenario's override, else the FMU's start.

    Raises
    ------
    ScenarioError
        A swept variable is not a parameter of its FMU, or ``relative``/``uniform`` is
        asked of a variable that is not a Real.
    """

    spec = scenario.sweep
    if spec is None:
        raise SweepError(f"{scenario.name}: the scenario has no [sweep] table")
    descriptions: dict[str, Any] = {}
    out: dict[str, float | int] = {}
    for p in spec.parameters:
        key = f'sweep.parameters."{p.name}"'
        if p.target == "noise":
            out[p.name] = getattr(scenario.noise, p.variable)
            continue
        if p.target not in descriptions:
            path = controller_fmu if p.target == "controller" else plant_fmu
            descriptions[p.target] = {
                v.name: v for v in read_model_description(str(path)).modelVariables
            }
        variables = descriptions[p.target]
        var = variables.get(p.variable)
        if var is None or var.causality != "parameter":
            names = [n for n, v in variables.items() if v.causality == "parameter"]
            raise ScenarioError(
                key,
                f"the {p.target} FMU has no parameter {p.variable!r}; its parameters are "
                + ", ".join(names),
                scenario.path,
            )
        real = var.type in ("Real", "Float64")  # FMI 2.0, FMI 3.0
        if p.values is None and not real:
            raise ScenarioError(key, f"relative/uniform need a Real, {p.variable} is {var.type}")
        setup = scenario.controller if p.target == "controller" else scenario.plant
        override = setup.parameter_dict().get(p.variable)
        if override is not None:
            out[p.name] = override  # type: ignore[assignment]
        elif real:
            out[p.name] = float(var.start)
        else:
            out[p.name] = var.start
    return out


def _draw(p: SweepParameter, nominal: float | int, rng: np.random.Generator) -> float | int:
    if p.relative is not None:
        return float(rng.uniform(nominal * (1 - p.relative), nominal * (1 + p.relative)))
    if p.uniform is not None:
        return float(rng.uniform(*p.uniform))
    values = p.values or ()
    return values[int(rng.integers(len(values)))]


def expand_runs(scenario: Scenario, nominal: Mapping[str, float | int]) -> tuple[SweepRun, ...]:
    """The runs of the scenario's ``[sweep]``, in their fixed order.

    A grid is the Cartesian product of the value lists, the first parameter varying
    slowest. Monte Carlo draws run by run, parameter by parameter, from
    ``numpy.random.default_rng(seed)``; when measurement noise is on (``noise.std > 0``
    in the scenario or swept) and ``noise.seed`` is not swept, each run also draws its own
    noise seed.
    """
    spec = scenario.sweep
    if spec is None:
        raise SweepError(f"{scenario.name}: the scenario has no [sweep] table")
    names = [p.name for p in spec.parameters]
    if spec.kind == "grid":
        grid = itertools.product(*(p.values or () for p in spec.parameters))
        return tuple(
            SweepRun(i, tuple(zip(names, combo, strict=True))) for i, combo in enumerate(grid)
        )
    rng = np.random.default_rng(spec.seed)
    noisy = (scenario.noise.std > 0 or "noise.std" in names) and "noise.seed" not in names
    runs = []
    for i in range(spec.runs or 0):
        values: list[tuple[str, float | int]] = [
            (p.name, _draw(p, nominal.get(p.name, 0.0), rng)) for p in spec.parameters
        ]
        if noisy:
            values.append(("noise.seed", int(rng.integers(2**31))))
        runs.append(SweepRun(i, tuple(values)))
    return tuple(runs)


def apply_run(scenario: Scenario, run: SweepRun) -> Scenario:
    """The scenario with the run's parameter values and noise."""
    ctrl: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    noise = {"std": scenario.noise.std, "seed": scenario.noise.seed}
    for name, value in run.values:
        target, _, variable = name.partition(".")
        {"controller": ctrl, "plant": plant, "noise": noise}[target][variable] = value
    return scenario.with_changes(
        controller_parameters=ctrl,
        plant_parameters=plant,
        noise=NoiseSpec(std=float(noise["std"]), seed=int(noise["seed"])),
    )


# --------------------------------------------------------------------------------------
# journal, table, summary


def _fingerprint(scenario: Scenario, runs: Sequence[SweepRun]) -> str:
    """What identifies the sweep's results: the runs and everything that shapes them."""
    core = dataclasses.replace(
        scenario, golden=None, thresholds=(), description="", path=None, name="-"
    )
    return hashlib.sha256(repr((core, runs)).encode()).hexdigest()


def _table(
    scenario: Scenario,
    runs: Sequence[SweepRun],
    done: Mapping[int, RunOutcome],
    check_thresholds: bool,
) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
    names = list(dict.fromkeys(n for r in runs for n, _ in r.values))
    thresholds = scenario.thresholds if check_thresholds else ()
    columns = ("run", "status", *names, *METRICS, "thresholds", "stopped_at", "message")
    rows = []
    for run in runs:
        outcome = done.get(run.index)
        if outcome is None:
            continue
        metrics = dict(outcome.metrics)
        verdict = ""
        if thresholds and outcome.status == OK:
            bad = [t.metric for t in thresholds if not t.holds(metrics.get(t.metric, math.nan))]
            verdict = "violated: " + " ".join(bad) if bad else "ok"
        row: dict[str, Any] = {"run": run.index, "status": outcome.status, **dict(run.values)}
        row.update({m: metrics.get(m, math.nan) for m in METRICS})
        row.update(
            thresholds=verdict,
            stopped_at="" if outcome.stopped_at is None else outcome.stopped_at,
            message=outcome.message,
        )
        rows.append(row)
    return columns, rows


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _write_table(path: Path, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    with atomic_write(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(c, "")) for c in columns])


def _stats(values: Sequence[float]) -> str:
    v = np.asarray([x for x in values if math.isfinite(x)])
    if v.size == 0:
        return "| | | | |"
    return f"| {v.min():.5g} | {np.median(v):.5g} | {np.percentile(v, 95):.5g} | {v.max():.5g} |"


def _worst(rows: Sequence[Mapping[str, Any]], count: int) -> list[Mapping[str, Any]]:
    """Failed runs first, then by decreasing RMSE."""

    def badness(row: Mapping[str, Any]) -> tuple[int, float]:
        rmse = row["RMSE"]
        return (row["status"] != OK, rmse if math.isfinite(rmse) else math.inf)

    return sorted(rows, key=badness, reverse=True)[:count]


def _summary(
    scenario: Scenario,
    result: SweepResult,
    names: Sequence[str],
    plots: Sequence[Path],
) -> str:
    rows = result.rows
    ok = [r for r in rows if r["status"] == OK]
    lines = [
        f"# Sweep `{scenario.name}`",
        "",
        result.headline(),
        "",
        f"Scenario: `{scenario.path}`; {scenario.sweep.kind if scenario.sweep else ''} over "
        + ", ".join(f"`{n}`" for n in names)
        + f"; the plant through {result.plant_interface}",
        "",
        "| metric | min | median | 95 % | max |",
        "|---|---|---|---|---|",
    ]
    for m in METRICS:
        lines.append(f"| {m} " + _stats([r[m] for r in ok]))
    header = ["run", "status", *names, "RMSE", "note"]
    lines += ["", "## Worst runs", "", "| " + " | ".join(markdown_cell(h) for h in header) + " |"]
    lines.append("|---" * (len(names) + 4) + "|")
    for r in _worst(rows, 10):
        note = str(r["message"] or r["thresholds"])[:160]
        cells = [r["run"], r["status"], *(_short(r[n]) for n in names), _short(r["RMSE"]), note]
        lines.append("| " + " | ".join(markdown_cell(c) for c in cells) + " |")
    if plots:
        lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in plots]
    return "\n".join(lines) + "\n"


def _short(value: Any) -> str:
    return f"{value:.5g}" if isinstance(value, float) else str(value)


def _metrics_figure(
    scenario: Scenario,
    ok: Sequence[Mapping[str, Any]],
    shown: Sequence[str],
    bounds: Mapping[str, Any],
) -> Figure:
    """``metrics.png``: a histogram per metric in a grid of up to three columns, its bins
    spanning the data; a threshold a line where it falls within them, else named."""
    ncols = min(3, len(shown))
    nrows = math.ceil(len(shown) / ncols)
    fig, axes = subplots(nrows, ncols, figsize=(4.2 * ncols, 3.2 * nrows + 0.6), squeeze=False)
    for ax, m in zip(axes.flat, shown, strict=False):
        values = np.array([r[m] for r in ok if math.isfinite(r[m])], dtype=float)
        low, high = float(values.min()), float(values.max())
        if high <= low:  # one value: a bin about it
            low, high = low - 0.5 * max(abs(low), 1e-12), high + 0.5 * max(abs(high), 1e-12)
        # the bins span the data, not the threshold (which is drawn where it falls inside)
        ax.hist(values, bins=min(30, max(5, len(values) // 3)), range=(low, high), alpha=0.8)
        t = bounds.get(m)
        for bound, side in ((t.maximum, "max"), (t.minimum, "min")) if t else ():
            if bound is None:
                continue
            if low <= bound <= high:
                ax.axvline(bound, color="tab:red", ls="--", lw=1, label=f"threshold ({side})")
                ax.legend(loc="best", fontsize=7)
            else:
                ax.text(
                    0.98,
                    0.95,
                    f"threshold {side} {bound:.3g}: off the data",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    fontsize=7,
                    color="tab:red",
                )
        ax.set_xlabel(m)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        ax.grid(True, alpha=0.3)
    for ax in axes.flat[len(shown) :]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_ylabel("runs")
    fig.suptitle(f"sweep {scenario.name}: metric distributions ({len(ok)} runs)")
    fig.tight_layout()
    return fig


def _plots(
    out: Path, scenario: Scenario, rows: Sequence[Mapping[str, Any]], names: Sequence[str]
) -> list[Path]:
    """``metrics.png``, ``worst.png``, ``parameters.png`` (matplotlib, Agg backend)."""

    ok = [r for r in rows if r["status"] == OK]
    if not ok:
        return []
    shown = [m for m in METRICS if any(math.isfinite(r[m]) for r in ok)]
    bounds = {t.metric: t for t in scenario.thresholds}
    paths = []

    fig = _metrics_figure(scenario, ok, shown, bounds)
    paths.append(out / "metrics.png")
    fig.savefig(paths[-1], dpi=100)

    worst = [r for r in _worst(rows, 12) if r["status"] == OK and math.isfinite(r["RMSE"])]
    fig, ax = subplots(figsize=(8, 0.45 * len(worst) + 1.2))
    labels = [f"run {r['run']}" for r in worst]  # the parameters: summary.md
    ax.barh(range(len(worst)), [r["RMSE"] for r in worst], color="tab:orange")
    ax.set_yticks(range(len(worst)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("RMSE")
    failed = len(rows) - len(ok)
    ax.set_title("worst runs by RMSE" + (f" ({failed} failed runs not shown)" if failed else ""))
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    paths.append(out / "worst.png")
    fig.savefig(paths[-1], dpi=100)

    numeric = [n for n in names if all(isinstance(r[n], int | float) for r in ok)]
    if numeric:
        fig, axes = subplots(1, len(numeric), figsize=(3.2 * len(numeric), 3), sharey=True)
        for ax, n in zip(np.atleast_1d(axes), numeric, strict=True):
            ax.scatter([r[n] for r in ok], [r["RMSE"] for r in ok], s=10)
            ax.set_xlabel(n)
            ax.grid(True, alpha=0.3)
        np.atleast_1d(axes)[0].set_ylabel("RMSE")
        fig.tight_layout()
        paths.append(out / "parameters.png")
        fig.savefig(paths[-1], dpi=100)
    return paths


# --------------------------------------------------------------------------------------


#: The reports a run writes at its end, removed when it starts.
REPORTS = ("results.csv", "summary.md", "metrics.png", "worst.png", "parameters.png")


def _write_plots(
    out: Path, scenario: Scenario, rows: Sequence[Mapping[str, Any]], names: Sequence[str]
) -> list[Path]:
    """:func:`_plots` drawn in a staging directory beside the outputs, each file then
    renamed into place (atomic: never a half-written PNG under its name)."""
    stage = Path(tempfile.mkdtemp(prefix=".plots-", dir=out))
    try:
        drawn = _plots(stage, scenario, rows, names)
        placed = []
        for path in drawn:
            os.replace(path, out / path.name)
            placed.append(out / path.name)
        return placed
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def run_sweep(
    scenario: Scenario,
    output_dir: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    max_runs: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    check_thresholds: bool = True,
    plots: bool = True,
    run_timeout: float | None = None,
    retry_failed: bool = False,
    note: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run (or resume) the scenario's ``[sweep]`` study.

    Parameters
    ----------
    scenario : Scenario
        With a ``[sweep]`` table (:func:`mtn_fmu.studies.scenario.load_scenario`).
    output_dir : path, optional
        Results and the resume journal; default ``out/sweep/<scenario name>``. Holding the
        results of the same sweep, it is resumed; of another one, :class:`SweepError`.
        Locked for the run: another run into it raises :class:`~mtn_fmu.errors.InputError`.
    workers : int, optional
        Local worker processes (default: the CPU count). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler to run on instead.
    max_runs : int, optional
        Stop after this many new runs (the first ones not yet done); run again to resume.
    progress : bool
        Show a progress bar (``tqdm``, on a terminal).
    overwrite : bool
        Discard earlier results in ``output_dir``.
    check_thresholds : bool
        Judge each run by the scenario's ``[thresholds]`` (column ``thresholds``).
    plots : bool
        Write the summary plots.
    run_timeout : float, optional
        Seconds a run may take before it is killed (``timeout``); default
        :func:`mtn_fmu.studies.runs.default_run_timeout`.
    retry_failed : bool
        Redo the runs the journal records ``failed`` (``crashed`` and ``timeout`` ones are
        always redone).
    note : callable, optional
        Called with a sentence when runs of the journal are redone.

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepError, mtn_fmu.studies.scenario.ScenarioError, mtn_fmu.errors.InputError
        Unusable input: no ``[sweep]``, an unknown swept variable, another sweep's output,
        an output directory that is not writable or is in use by another run.
    StudyInterrupted
        SIGINT (``KeyboardInterrupt``) or SIGTERM (within
        :func:`~mtn_fmu.studies.runs.stop_on_signals`): after the journal, the table and
        the summary of the runs done so far were written; ``kept`` says so.
    mtn_fmu.outputs.OutputError
        An output could not be written (a full disk).
    """

    if scenario.sweep is None:
        raise SweepError(f"{scenario.path or scenario.name}: the scenario has no [sweep] table")
    if max_runs is not None and max_runs < 0:
        raise SweepError(f"max_runs must be >= 0, got {max_runs}")
    workers = workers if workers is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise SweepError(f"workers must be >= 1, got {workers}")
    check_run_timeout(run_timeout)
    out = Path(output_dir or Path("out/sweep") / scenario.name)
    with OutputLock(out):  # checks that it is writable first
        return _locked_sweep(
            scenario,
            out,
            workers=workers,
            scheduler=scheduler,
            max_runs=max_runs,
            progress=progress,
            overwrite=overwrite,
            check_thresholds=check_thresholds,
            plots=plots,
            run_timeout=run_timeout,
            retry_failed=retry_failed,
            note=note,
        )


def _locked_sweep(
    scenario: Scenario,
    out: Path,
    *,
    workers: int,
    scheduler: str | None,
    max_runs: int | None,
    progress: bool,
    overwrite: bool,
    check_thresholds: bool,
    plots: bool,
    run_timeout: float | None,
    retry_failed: bool,
    note: Callable[[str], None] | None,
) -> SweepResult:
    assert scenario.sweep is not None
    controller, plant = resolve_fmus(scenario, FmuBuilder(out / "fmus"))
    interface = plant_interface(scenario, plant)  # the interface the plant lacks: refused now
    nominal = nominal_values(scenario, controller, plant)
    runs = expand_runs(scenario, nominal)
    names = list(dict.fromkeys(n for r in runs for n, _ in r.values))
    manifest = {
        "scenario": str(scenario.path),
        "kind": scenario.sweep.kind,
        "parameters": names,
        "nominal": nominal,
        "runs": [dict(r.values) for r in runs],
    }
    journal = Journal(out, "sweep.json", "sweep")
    done = journal.open(
        _fingerprint(scenario, runs), manifest, overwrite=overwrite, retry_failed=retry_failed
    )
    with journal:
        if journal.redo and note is not None:
            note(journal.redo_note())
        remove_outputs(*(out / name for name in REPORTS))  # no stale verdict survives
        pending = [r for r in runs if r.index not in done]
        if max_runs is not None:
            pending = pending[:max_runs]
        tasks = [RunTask(apply_run(scenario, r), r, str(controller), str(plant)) for r in pending]

        bar = tqdm(
            total=len(runs),
            initial=len(done),
            unit="run",
            desc=scenario.name,
            disable=None if progress else True,
            dynamic_ncols=True,
        )
        new = 0
        t0 = time.perf_counter()

        def sink(outcome: RunOutcome) -> None:
            nonlocal new
            journal.append(outcome)
            done[outcome.index] = outcome
            new += 1
            bar.update(1)
            failed = sum(o.status != OK for o in done.values())
            if failed:
                bar.set_postfix(failed=failed)

        interrupted: KeyboardInterrupt | None = None
        try:
            run_tasks(tasks, sink, workers=workers, scheduler=scheduler, run_timeout=run_timeout)
        except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM through stop_on_signals
            interrupted = exc
        finally:
            bar.close()
            wall = time.perf_counter() - t0
            columns, rows = _table(scenario, runs, done, check_thresholds)
            _write_table(out / "results.csv", columns, rows)
            result = SweepResult(
                output_dir=out,
                total=len(runs),
                done=len(rows),
                failed=sum(r["status"] != OK for r in rows),
                violated=sum(r["thresholds"].startswith("violated") for r in rows),
                new_runs=new,
                wall_time=wall,
                rows=tuple(rows),
                columns=columns,
                crashed=sum(r["status"] == CRASHED for r in rows),
                timed_out=sum(r["status"] == TIMEOUT for r in rows),
                plant_interface=interface,
            )
            figures = _write_plots(out, scenario, rows, names) if plots else []
            atomic_write_text(out / "summary.md", _summary(scenario, result, names, figures))
    if interrupted is not None:
        signum = getattr(interrupted, "signum", signal.SIGINT)
        raise StudyInterrupted(
            signum,
            f"interrupted ({signal.Signals(signum).name}): {result.done} of {result.total} "
            f"runs kept in {journal.path}, results.csv and summary.md written for them; "
            "run the same command again to resume",
        ) from None
    return result
