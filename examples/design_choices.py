"""Why the defaults are what they are: each design choice undone alone, measured.

The README's "Departures from the printed paper" table: for each choice of the default
design, the run that shows its reason, with the defaults and with that one choice undone
(the native FMUs through :func:`mtn_fmu.cosim.cosimulate`, the hydraulic plant, the unit step
from rest). Run ``python -m examples.design_choices`` (about half a minute); it prints the table.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller_fmu.native.toolchain import LINUX64
from mtn_fmu.build import build_native_fmus
from mtn_fmu.cosim import CosimulationError, cosimulate
from mtn_fmu.parameters import ControllerStructure
from mtn_fmu.reference import StepReference
from mtn_fmu.studies.scenario import u_ripple

__all__ = ["CHOICES", "Choice", "main", "measure"]


@dataclass(frozen=True)
class Choice:
    """A choice of the defaults, the change that undoes it, and the run that shows why."""

    choice: str
    undone: str
    changes: tuple[tuple[str, float | str], ...]
    case: str
    metric: str  #: "rmse", "final_error", "ripple", "u_peak" or "diverged"
    plant: tuple[tuple[str, float], ...] = ()
    noise: float = 0.0
    stop_time: float = 1.0
    structure: ControllerStructure = field(default_factory=ControllerStructure)


CHI = 1e-2  # the paper's valve ratio: B_n is proportional to it

#: The choices, in the README's order.
CHOICES = (
    Choice(
        "linear discrete-time differentiator (bandwidth 2500 rad/s)",
        "Levant's (8), L = 3e9",
        (("differentiator.kind", "levant"),),
        "nominal, u ripple over the last half (chatter)",
        "ripple",
    ),
    Choice(
        "linear discrete-time differentiator",
        "Levant's (8), L = 3e9",
        (("differentiator.kind", "levant"),),
        "noise std 1e-5, u ripple",
        "ripple",
        noise=1e-5,
    ),
    Choice(
        "error poles 150 rad/s, nu-pole 200 rad/s (u_scale = sigma_4/B_n)",
        "error poles 300, nu-pole 632 (version 0.1's gains)",
        (("control.Lambda[1]", 90000.0), ("control.Lambda[2]", 600.0), ("scaling.u_scale", 1.0)),
        "B_n x 2 (chi x 2)",
        "diverged",
        plant=(("chi", 2 * CHI),),
    ),
    Choice(
        "a prior model A_n/B_n (the paper plant's chain form)",
        "no prior A_n/B_n (a_over_b_init = 0)",
        (
            ("estimator.a_over_b_init[1]", 0.0),
            ("estimator.a_over_b_init[2]", 0.0),
            ("estimator.a_over_b_init[3]", 0.0),
        ),
        "nominal, RMSE over 10 s (Table 1: 0.0336)",
        "rmse",
        stop_time=10.0,
    ),
    Choice(
        "least-squares law (43) with the prior's ridge",
        "the paper's gradient law (gain 0.01)",
        (("estimator.law", "gradient"), ("estimator.gain", 0.01)),
        "B_n x 0.5 (chi x 0.5), final error at 1 s",
        "final_error",
        plant=(("chi", 0.5 * CHI),),
    ),
    Choice(
        "observer on the error y - x_d (the known x_d derivatives added back)",
        "on y, as printed (differentiator.input = output)",
        (("differentiator.input", "output"),),
        "nominal, peak abs(u)",
        "u_peak",
    ),
    Choice(
        "observer on the error y - x_d",
        "on y, as printed",
        (("differentiator.input", "output"),),
        "B_n x 0.5 (chi x 0.5), final error at 1 s",
        "final_error",
        plant=(("chi", 0.5 * CHI),),
    ),
    Choice(
        "filters (16)-(18) start at rest at the first samples",
        "from zero (filter.start = zero)",
        (("filter.start", "zero"),),
        "B_n x 2 (chi x 2), RMSE over 1 s",
        "rmse",
        plant=(("chi", 2 * CHI),),
    ),
    Choice(
        "two filter stages in cascade (filter.order = 2)",
        "one, as printed (16)",
        (("filter.order", 1),),
        "noise std 1e-5, final error at 1 s",
        "final_error",
        noise=1e-5,
    ),
    Choice(
        "two filter stages in cascade",
        "one, as printed (16)",
        (("filter.order", 1),),
        "B_n x 2 (chi x 2), RMSE over 1 s (the cost: one stage is better here)",
        "rmse",
        plant=(("chi", 2 * CHI),),
    ),
    Choice(
        "prefilter of order n + 1 (x_d^(n) continuous)",
        "order n (reference.order = 3)",
        (("reference.order", 3),),
        "nominal, peak abs(u) (u jumps at the step)",
        "u_peak",
    ),
    Choice(
        "degree t = 1 (8 weights: the linear plant's exact model)",
        "t = 3 (40 weights)",
        (),
        "B_n x 0.5 (chi x 0.5), final error at 1 s",
        "final_error",
        plant=(("chi", 0.5 * CHI),),
        structure=ControllerStructure(t=3),
    ),
)


def measure(choice: Choice, controllers: dict, plant: Path, undone: bool) -> float:
    """The choice's metric, with the defaults or with the choice undone."""
    structure = choice.structure if undone else ControllerStructure()
    values = dict(choice.changes) if undone else {}
    steps = round(choice.stop_time / 1e-4)
    noise = None
    if choice.noise:
        noise = choice.noise * np.random.default_rng(3).standard_normal(steps + 1)
    try:
        r = cosimulate(
            controllers[structure],
            plant,
            StepReference(1.0),
            choice.stop_time,
            1e-4,
            controller_parameters=values,
            plant_parameters=dict(choice.plant),
            record_controller=("u",),
            measurement_noise=noise,
        )
    except CosimulationError as exc:
        return -float(exc.partial["time"][-1]) if choice.metric == "diverged" else math.nan
    if choice.metric == "diverged":
        return math.inf  # did not diverge
    if choice.metric == "rmse":
        return r.metrics().rmse
    if choice.metric == "final_error":
        return float(abs(r["y"][-1] - 1.0))
    if choice.metric == "u_peak":
        return float(np.max(np.abs(r["u"])))
    half = len(r["u"]) // 2
    return u_ripple(r["u"][half:], r["time"][half:])


def _cell(metric: str, value: float) -> str:
    if metric == "diverged":
        return "tracks" if value == math.inf else f"diverges at {-value * 1e3:.1f} ms"
    return f"{value:.3g}" if math.isfinite(value) else "-"


def main(argv: list[str] | None = None) -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        controllers, plant = {}, None
        for structure in {c.structure for c in CHOICES} | {ControllerStructure()}:
            c, p = build_native_fmus(Path(tmp) / str(structure.t), structure, (2,), (LINUX64,))
            controllers[structure], plant = c, p
        print("| default | undone | run | default's figure | undone |")
        print("|---|---|---|---|---|")
        for choice in CHOICES:
            kept = measure(choice, controllers, plant, undone=False)
            changed = measure(choice, controllers, plant, undone=True)
            print(
                f"| {choice.choice} | {choice.undone} | {choice.case} | "
                f"{_cell(choice.metric, kept)} | {_cell(choice.metric, changed)} |"
            )


if __name__ == "__main__":
    main()
