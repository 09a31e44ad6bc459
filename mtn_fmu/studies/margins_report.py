"""The margins study's report: ``margins.csv`` (every run), ``margins.md`` (the summary by
group and scenario, then every failing run) and ``margins.png``."""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mtn_fmu.outputs import atomic_write, markdown_cell, save_figure
from mtn_fmu.plotting import case_colours, plain_log_ticks, subplots
from mtn_fmu.studies.margins_records import (
    GROUPS,
    MarginCase,
    MarginRow,
    MarginSpec,
    MarginTargets,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = []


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
    broken = {  # the worker died or the run overran its timeout: that, not "diverged"
        task.run.index: (f"{outcomes[task.run.index].status}: {outcomes[task.run.index].message}",)
        for task in tasks
        if outcomes[task.run.index].status in ("crashed", "timeout")
    }
    return [
        dataclasses.replace(
            r,
            failures=broken.get(r.index)
            or tuple(targets.failures(r, nominal.get(r.scenario), u_limit)),
        )
        for r in raw
    ]


_COLUMNS = ("RMSE", "final_error", "mean_error", "u_ripple", "u_peak")


def _write_csv(path: Path, rows: Sequence[MarginRow]) -> None:
    with atomic_write(path, "w", newline="") as f:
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
                f"{k}={float(v)!r}"
                for k, v in (*r.case.plant_parameters, *r.case.controller_parameters)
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
            cells = (
                scenario,
                label,
                len(group_rows),
                diverged,
                _fmt(worst("RMSE")),
                _fmt(worst("RMSE") / base_rmse),
                _fmt(worst("final_error")),
                _fmt(worst("mean_error")),
                _fmt(worst("u_ripple")),
                _fmt(worst("u_peak")),
                "yes" if passed == len(group_rows) else f"no ({len(group_rows) - passed})",
            )
            lines.append(_table_row(cells))
    failing = [r for r in rows if not r.passed]
    lines += ["", f"{len(rows)} runs, {len(failing)} missing a target.", ""]
    if failing:
        lines += ["| scenario | group | case | what |", "|---|---|---|---|"]
        for r in failing:
            lines.append(
                _table_row((r.scenario, r.case.group, r.case.label, "; ".join(r.failures)))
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


def _table_row(cells: Sequence[object]) -> str:
    """One row of a Markdown table, each cell escaped (a ``|u| <= 0.5`` case keeps its row)."""
    return "| " + " | ".join(markdown_cell(c) for c in cells) + " |"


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


def _group_bound(targets: MarginTargets, key: str, group: str, case: MarginCase) -> float | None:
    """The target a run of ``group`` must meet on the plotted ``key`` (``RMSE``: over the
    nominal's), or None where its group has none (:meth:`MarginTargets.failures`)."""
    if key == "RMSE":
        if group in ("nominal", "plant", "monte_carlo"):
            return targets.plant_rmse_ratio
        if group == "noise" and case.noise_std <= targets.moderate_noise:
            return targets.noise_rmse_ratio
        return None
    if group in ("nominal", "plant", "monte_carlo", "delay", "u_limit"):
        return targets.final_error
    return None


def _plot(path: Path, rows: Sequence[MarginRow], targets: MarginTargets, title: str) -> None:
    """Write ``margins.png`` (:func:`_figure`)."""
    save_figure(_figure(rows, targets, title), path, dpi=110)


def _figure(rows: Sequence[MarginRow], targets: MarginTargets, title: str) -> Figure:
    """Per scenario: RMSE over nominal and final error of every run, by group; each group's
    own targets as short lines over it; a run that meets every target of its group a filled
    circle, one that misses any a red cross; plain tick labels."""

    scenarios = list(dict.fromkeys(r.scenario for r in rows))
    fig, axes = subplots(2, len(scenarios), figsize=(6.5 * len(scenarios), 7), squeeze=False)
    colours = case_colours(GROUPS)
    for j, scenario in enumerate(scenarios):
        mine = [r for r in rows if r.scenario == scenario]
        nominal = next((r for r in mine if r.case.group == "nominal"), None)
        base = nominal.metrics["RMSE"] if nominal is not None and not nominal.diverged else math.nan
        for i, (key, label) in enumerate(
            (("RMSE", "RMSE / nominal"), ("final_error", "final error"))
        ):
            ax = axes[i][j]
            drawn = False  # a positive value on the axis: a log scale needs one
            for g, group in enumerate(GROUPS):
                pts = [r for r in mine if r.case.group == group and not r.diverged]
                values = np.array(
                    [float(r.metrics.get(key, math.nan)) for r in pts], dtype=float
                ) / (base if key == "RMSE" else 1.0)
                xs = g + np.linspace(-0.3, 0.3, len(pts)) if len(pts) > 1 else np.full(len(pts), g)
                ok = np.array([r.passed for r in pts], dtype=bool)
                drawn = drawn or bool(np.any(np.isfinite(values) & (values > 0)))
                ax.scatter(xs[ok], values[ok], s=14, color=colours[group], marker="o", zorder=3)
                ax.scatter(xs[~ok], values[~ok], s=30, color="tab:red", marker="x", zorder=4)
                for bound in dict.fromkeys(
                    b for r in pts if (b := _group_bound(targets, key, group, r.case)) is not None
                ):
                    ax.hlines(bound, g - 0.42, g + 0.42, color="k", ls="--", lw=1, zorder=2)
                diverged = sum(r.diverged for r in mine if r.case.group == group)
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
            if drawn:
                ax.set_yscale("log")
                ax.margins(y=0.08)  # a target at the data's edge stays inside the frame
                plain_log_ticks(ax)
            else:  # every run diverged or crashed: nothing to scale
                ax.text(
                    0.5,
                    0.5,
                    "no run with a finite result",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                    color="red",
                    fontsize=9,
                )
            ax.set_xticks(range(len(GROUPS)), GROUPS, rotation=30, fontsize=7)
            ax.set_ylabel(label)
            ax.set_title(f"{scenario}" if i == 0 else "")
            ax.grid(True, alpha=0.3)
    ax = axes[0][0]
    ax.scatter([], [], s=14, color="0.4", marker="o", label="meets its group's targets")
    ax.scatter([], [], s=30, color="tab:red", marker="x", label="misses a target")
    ax.plot([], [], color="k", ls="--", lw=1, label="the group's target")
    fig.legend(loc="upper right", fontsize=7)
    failed = sum(not r.passed for r in rows)
    verdict = "every run meets its targets" if not failed else f"{failed} run(s) miss a target"
    fig.suptitle(f"Margins{': ' + title if title else ''}\n{len(rows)} runs: {verdict}")
    fig.tight_layout()
    return fig
