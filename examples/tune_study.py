"""Commissioning plants nobody tuned by hand: ``mtn-fmu tune`` on eight plant FMUs.

For each plant FMU (the hydraulic servo, the C servo plant of the tests, the DC-motor-driven
link of Dawson et al. 1994, the actuator-lifted arm with n = 2 and an angle-dependent input
gain, the open-loop unstable motor pendulum, and three plants unlike them: a slow electric
oven with a one-sided heater starting at 20 degC, an n = 3 arm lifted against gravity over
most of its range, a conical tank whose input gain falls 2.7 times over the move; their
input gains span more than 11 decades), with only the connections, the input limits and
``--y-step``:

1. :func:`mtn_fmu.commissioning.tune` (what ``mtn-fmu tune`` runs), timed, writes its file;
2. ``mtn-fmu cosim --parameters FILE`` (:func:`mtn_fmu.cosim.cosimulate` with the file's
   values) runs the check's step;
3. ``mtn-fmu build --parameters FILE`` builds the controller FMUs with those values as their
   start values, and a plain FMPy loop (no parameter set, the FMU's default step) runs the
   same step with the native one: it must give the same result.

The hydraulic plant is also run with the package defaults (hand-tuned for it) on the paper's
two scenarios, beside the tuned design. Run ``python -m examples.tune_study`` (a few
minutes); it prints the README's table: per plant what was found against the truth (the
new plants' true linearisations at the points identified,
:func:`plant_models.c_plants.linearisation`), how long the experiments ran in plant time
and the input range they used, the check's step error after settling and sine error after
its transient.
"""

from __future__ import annotations

import argparse
import math
import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mtn_fmu.commissioning import TuneRequest, TuneResult, tune, write_tuned_parameters
from mtn_fmu.cosim import cosimulate
from mtn_fmu.cosim.loader import initialize, load_fmu
from mtn_fmu.paper import SCENARIOS
from mtn_fmu.reference import StepReference

__all__ = [
    "PLANTS",
    "StudyPlant",
    "StudyRow",
    "hydraulic_side_by_side",
    "main",
    "plain_loop",
    "run_study",
    "table",
]


@dataclass(frozen=True)
class StudyPlant:
    """A plant of the study: how to build its FMU, how to connect and limit it, and its
    true input gain (``None``: the study does not know it)."""

    label: str
    output: str
    input: str
    u_limits: tuple[float, float]
    y_step: float
    true_gain: float | None
    true_order: int


def _hydraulic_gain() -> float:
    from plant_models.hydraulic import HydraulicParameters

    return HydraulicParameters().f23


def _example(name: str) -> tuple[float, int]:
    from plant_models.c_plants import EXAMPLE_PLANTS

    p = EXAMPLE_PLANTS[name]
    return p.input_gain, p.order


#: The plants, in the table's order. The pendulum's electrical lag (0.15 ms) is faster than
#: the loop can follow at 0.1 ms: tune finds n = 2 and B_2 = k_t/(J R) = 5.82 (its README).
PLANTS: dict[str, StudyPlant] = {
    "hydraulic": StudyPlant("hydraulic servo (53)", "y", "u", (-5.0, 5.0), 1.0, None, 3),
    "servo_c": StudyPlant(
        "C servo plant (tests/fmus)", "piston_pos", "valve_cmd", (-5.0, 5.0), 1.0, None, 3
    ),
    "motor_link": StudyPlant("motor-driven link", "angle", "voltage", (-20.0, 20.0), 0.5, None, 3),
    "n2_nonlinear": StudyPlant(
        "actuator arm, n = 2", "joint_angle", "force_cmd", (-100.0, 100.0), 0.3, None, 2
    ),
    "pendulum_motor": StudyPlant(
        "motor pendulum (unstable)", "angle", "voltage", (-10.0, 10.0), 0.1, None, 3
    ),
    "thermal_oven": StudyPlant(
        "oven, heater 0..2000 W, from 20 degC", "temperature", "power", (0.0, 2000.0), 60.0,
        None, 2,
    ),
    "gravity_arm": StudyPlant(
        "arm against gravity, n = 3", "angle", "voltage", (-24.0, 24.0), 1.0, None, 3
    ),
    "conical_tank": StudyPlant(
        "conical tank (B_n / 2.2 over the move)", "level", "pump_voltage", (-10.0, 10.0), 0.6,
        None, 2,
    ),
}  # fmt: skip

#: The plants carrying a transcription of their model: their truth is its linearisation.
NEW_PLANTS = ("thermal_oven", "gravity_arm", "conical_tank")


def build_plants(folder: Path) -> dict[str, Path]:
    """Every plant FMU of the study, built into ``folder``."""
    from controller_fmu.native.build import build_native_fmu
    from controller_fmu.native.toolchain import LINUX64
    from plant_models.c_plants import build_example_plant
    from plant_models.hydraulic_fmu import native_plant_model
    from tests.fmus.build_c_plant import build_c_plant_fmu

    out = {"hydraulic": build_native_fmu(native_plant_model(), folder, 2, platforms=(LINUX64,))}
    out["servo_c"] = build_c_plant_fmu(folder)
    for name in ("motor_link", "n2_nonlinear", "pendulum_motor", *NEW_PLANTS):
        out[name] = build_example_plant(name, folder)
    return out


def plain_loop(
    controller: Path, plant: Path, output: str, input_: str, target: float, stop_time: float
) -> tuple[np.ndarray, np.ndarray]:
    """A bare loop over FMPy's calls (the FMUs loaded by :mod:`mtn_fmu.cosim.loader`): both
    FMUs at their start values, the controller's default step, ``y_ref = target``; returns
    ``(y, u)`` at every point."""
    fmus = {name: load_fmu(path, name, log=[]) for name, path in (("c", controller), ("p", plant))}
    for fmu in fmus.values():
        initialize(fmu)  # the start values the FMUs were built with, none set
    c, p = fmus["c"].instance, fmus["p"].instance
    cv, pv = fmus["c"].value_references, fmus["p"].value_references
    h = float(fmus["c"].description.defaultExperiment.stepSize)
    steps = round(stop_time / h)
    ys, us = np.empty(steps + 1), np.empty(steps + 1)
    for k in range(steps + 1):
        ys[k] = p.getReal([pv[output]])[0]
        c.setReal([cv["y"], cv["y_ref"]], [ys[k], target])
        c.doStep(k * h, h)
        us[k] = c.getReal([cv["u"]])[0]
        if k < steps:
            p.setReal([pv[input_]], [us[k]])
            p.doStep(k * h, h)
    for fmu in fmus.values():
        fmu.instance.terminate()
        fmu.instance.freeInstance()
        shutil.rmtree(fmu.unzipped, ignore_errors=True)
    return ys, us


@dataclass(frozen=True)
class StudyRow:
    """One plant's figures."""

    key: str
    result: TuneResult
    true_gain: float
    cosim_rmse: float
    cosim_final: float
    plain_gap: float  #: largest |y_plain - y_cosim| over the step
    parameters: Path | None = None  #: the tuned file
    controller: Path | None = None  #: the controller FMU built with it
    plant: Path | None = None  #: the plant FMU


def run_study(
    output_dir: str | Path = "out/tune_study", keys: Sequence[str] = tuple(PLANTS)
) -> list[StudyRow]:
    """Tune, cosimulate with the file, build with the file and run it plainly: the plants
    ``keys`` of :data:`PLANTS` (every one by default)."""
    from controller_fmu.native.toolchain import LINUX64
    from controller_fmu.variables import parameters_from_file_values
    from mtn_fmu.build import build_native_fmus
    from mtn_fmu.parameter_file import read_parameter_file

    out = Path(output_dir)
    plants = {k: v for k, v in build_plants(out / "plants").items() if k in keys}
    rows = []
    for key in keys:
        spec = PLANTS[key]
        request = TuneRequest(
            plants[key],
            output=spec.output,
            input=spec.input,
            u_min=spec.u_limits[0],
            u_max=spec.u_limits[1],
            y_step=spec.y_step,
        )
        result = tune(request, work_dir=out)
        path = write_tuned_parameters(result, out / f"{key}.toml")
        result.plot(out / f"{key}.png")
        tuned = read_parameter_file(path)
        if tuned.structure is None:
            raise ValueError(f"{path}: the tuned file has no [structure] table")
        params = parameters_from_file_values(tuned.values, tuned.structure)
        fmus = build_native_fmus(
            out / f"fmus_{key}", tuned.structure, (2,), (LINUX64,), params=params
        )
        controller = fmus[0]
        step = next(c for c in result.checks if c.name == "step")
        stop = float(step.trace["time"][-1])
        target = result.findings.y0 + result.design.y_step
        run = cosimulate(
            controller,
            plants[key],
            StepReference(target),
            stop,
            float(tuned.values["sample_time"]),
            plant_to_controller={spec.output: "y"},
            controller_to_plant={"u": spec.input},
            controller_parameters=tuned.values,
        )
        y_plain, _ = plain_loop(controller, plants[key], spec.output, spec.input, target, stop)
        y = run[spec.output]
        true_gain = _true_gain(key, result)
        rows.append(
            StudyRow(
                key,
                result,
                true_gain,
                run.metrics().rmse,
                float(abs(y[-1] - target)),
                float(np.max(np.abs(y_plain - y))),
                path,
                controller,
                plants[key],
            )
        )
    return rows


def margins_quick(row: StudyRow, output_dir: str | Path, workers: int | None = None) -> str:
    """``mtn-fmu margins --parameters FILE --quick`` on a row's plant: the study's headline
    and the groups' verdicts, one line (:func:`mtn_fmu.studies.margins.tuned_study`)."""
    from mtn_fmu.studies.margins import plant_constants, run_margins, tuned_study

    if row.parameters is None or row.controller is None or row.plant is None:
        raise ValueError(f"{row.key}: the row carries no file and FMUs")
    study = tuned_study(row.parameters, quick=True)
    result = run_margins(
        row.controller,
        row.plant,
        spec=study.spec,
        targets=study.targets,
        controller_parameters=study.controller_parameters,
        connections=study.connections,
        constants=plant_constants(row.plant),
        workers=workers,
        output_dir=Path(output_dir) / f"margins_{row.key}",
        title=f"{row.key} (tuned)",
    )
    groups: dict[str, list[bool]] = {}
    for r in result.rows:
        groups.setdefault(r.case.group, []).append(not r.failures)
    cells = ", ".join(f"{g} {sum(v)}/{len(v)}" for g, v in groups.items())
    return f"{PLANTS[row.key].label}: {result.headline()} ({cells})"


def true_point_gains(key: str, result: TuneResult) -> tuple[float, ...]:
    """The true ``B_n`` at the outputs where ``tune`` identified the example plants at two
    points: the new plants' linearisations, the actuator arm's ``B_2(y)`` at rest (its
    friction aside); empty for the others."""
    from plant_models.c_plants import EXAMPLE_PLANTS, linearisation

    points = result.findings.points
    if key in NEW_PLANTS:
        return tuple(linearisation(key, p.output).input_gain for p in points)
    if key == "n2_nonlinear" and len(points) > 1:
        plant = EXAMPLE_PLANTS[key]
        return tuple(plant.gain(plant.parameters, p.output) for p in points)
    return ()


def _true_gain(key: str, result: TuneResult) -> float:
    """The plant's own B_n for the order tune found (the pendulum's B_2 if n = 2); for the
    new plants at the middle of the move."""
    if key in NEW_PLANTS:
        from plant_models.c_plants import linearisation

        middle = result.findings.y0 + 0.5 * result.design.y_step
        return linearisation(key, middle).input_gain
    if key in ("hydraulic", "servo_c"):
        return _hydraulic_gain()
    if key == "pendulum_motor" and result.findings.order == 2:
        from plant_models.c_plants import EXAMPLE_PLANTS

        p = EXAMPLE_PLANTS["pendulum_motor"].parameters
        from plant_models.c_plants import pendulum_inertia

        return p["k_t"] / (pendulum_inertia(p) * p["R_m"])
    gain, _ = _example(key)
    if key == "n2_nonlinear":  # at the initial state (hanging down), where tune identifies
        from plant_models.c_plants import EXAMPLE_PLANTS

        plant = EXAMPLE_PLANTS[key]
        return plant.gain(plant.parameters, 0.0)
    return gain


def hydraulic_side_by_side(output_dir: str | Path) -> str:
    """The paper's two scenarios on the hydraulic plant (native FMUs): the package defaults
    (hand-tuned for it), the design ``tune`` made (its FMU built with the tuned start
    values, run with none set) and that FMU with its shaping switched off, as a Markdown
    table; with the RMSE of the tuned design's shaped reference itself (as if ``y`` followed
    it exactly: the shaping's own lag) and the share of samples with ``u`` at its limit."""
    from controller_fmu.native.toolchain import LINUX64
    from mtn_fmu.build import build_native_fmus
    from mtn_fmu.parameter_file import read_parameter_file
    from mtn_fmu.shaping import TrajectoryShaper

    out = Path(output_dir)
    default_controller, plant = build_native_fmus(out / "fmus_defaults", None, (2,), (LINUX64,))
    tuned_controller = out / "fmus_hydraulic" / default_controller.name
    tuned = read_parameter_file(out / "hydraulic.toml").values
    off = {"reference.max_rate": 0.0, "reference.max_accel": 0.0, "reference.lead": 0}
    lines = [
        "| controller | step RMSE (Table 1: 0.0336) | step final error | sine RMSE (Table 2: "
        "0.01997) | sine final error | u at its limit (step, sine) |",
        "|---|---|---|---|---|---|",
    ]
    for label, controller, values in (
        ("package defaults", default_controller, {}),
        ("tuned", tuned_controller, {}),
        ("tuned, its shaping off", tuned_controller, off),
    ):
        cells, clipped = [], []
        for name in ("step", "tracking"):
            s = SCENARIOS[name]
            r = cosimulate(
                controller, plant, s.reference, s.stop_time, s.step_size,
                controller_parameters=values,
            )  # fmt: skip
            u = r["u"]
            lo, hi = float(tuned["control.u_min"]), float(tuned["control.u_max"])
            clipped.append(f"{np.mean((u <= lo) | (u >= hi)):.2%}")
            cells += [f"{r.metrics().rmse:.5f}", f"{abs(r['y'][-1] - r['y_ref'][-1]):.1e}"]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {', '.join(clipped)} |")
    shaper = TrajectoryShaper(
        float(tuned["reference.max_rate"]),
        float(tuned["reference.max_accel"]),
        float(tuned["sample_time"]),
    )
    cells = []
    for name in ("step", "tracking"):
        s = SCENARIOS[name]
        t = s.step_size * np.arange(round(s.stop_time / s.step_size) + 1)
        r = s.reference.sample(t)
        x, _ = shaper.run(r, start=0.0)
        cells += [f"{math.sqrt(float(np.mean((x - r) ** 2))):.5f}", ""]
    lines.append("| the tuned shaped reference itself (y = x_s) | " + " | ".join(cells) + " | |")
    return "\n".join(lines)


#: The columns of the README's table.
COLUMNS = (
    "plant",
    "n found",
    "B_n found / true",
    "experiments [plant s]",
    "u applied",
    "bandwidth [rad/s]",
    "checks passed",
    "step: error after settling / step",
    "sine: rad/s (plant's time scale), error / amplitude",
    "u at its limit: step, sine",
    "x0.5, x2, noise, delay: worst / step",
    "tune [s]",
    "cosim --parameters: RMSE",
    "built FMU, plain loop: max abs(y - cosim)",
)


def _settled(result: TuneResult, name: str) -> float:
    """A step run's error after settling over the step (inf if it diverged)."""
    run = next(c for c in result.checks if c.name == name)
    return run.metrics["settled_ratio"] if run.metrics else math.inf


def _sine(result: TuneResult) -> tuple[float, float, float]:
    """The sine's frequency, the plant's time scale (the frequency it was to run at) and its
    error after the transient over its amplitude."""
    run = next(c for c in result.checks if c.name == "sine")
    if not run.metrics:
        return math.nan, math.nan, math.inf
    m = run.metrics
    return m["omega"], m["omega_target"], m["tracking_ratio"]


def _saturated(result: TuneResult, name: str) -> float:
    """The share of a run's judged samples with ``u`` at its limit (1 if it diverged)."""
    run = next(c for c in result.checks if c.name == name)
    return run.metrics["saturated_ratio"] if run.metrics else 1.0


def _gains(key: str, result: TuneResult, true_gain: float) -> str:
    """``B_n`` found / true: at each operating point for the new plants, else the design's."""
    points = true_point_gains(key, result)
    if points:
        found = [p.input_gain for p in result.findings.points]
        return ", ".join(f"{a:.4g} / {b:.4g}" for a, b in zip(found, points, strict=True))
    return f"{result.findings.input_gain:.5g} / {true_gain:.5g}"


def table(rows: list[StudyRow]) -> str:
    """The README's table, in Markdown."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        res = r.result
        f, d = res.findings, res.design
        names = ("input gain x0.5", "input gain x2", "noise 1e-4 of the step", "1 sample of delay")
        robust = max(_settled(res, name) for name in names)
        passed = sum(c.passed for c in res.checks)
        omega, target, sine = _sine(res)
        cells = (
            PLANTS[r.key].label,
            str(f.order),
            _gains(r.key, res, r.true_gain),
            f"{f.experiment_time:.4g}",
            f"{f.input_span[0]:.4g} .. {f.input_span[1]:.4g}",
            f"{d.bandwidth:.4g}",
            f"{passed} of {len(res.checks)}",
            f"{_settled(res, 'step'):.1e}",
            f"{omega:.3g} ({target:.3g}), {sine:.1e}",
            f"{_saturated(res, 'step'):.1%}, {_saturated(res, 'sine'):.1%}",
            f"{robust:.1e}",
            f"{res.wall_time:.1f}",
            f"{r.cosim_rmse:.4g}",
            f"{r.plain_gap:.1e}",
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", type=Path, default=Path("out/tune_study"))
    parser.add_argument(
        "--plants", nargs="+", choices=tuple(PLANTS), default=tuple(PLANTS), help="a subset"
    )
    parser.add_argument(
        "--margins",
        nargs="*",
        choices=tuple(PLANTS),
        default=None,
        help="also the quick margins study of these tuned plants (none given: the new three)",
    )
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    rows = run_study(args.output_dir, args.plants)
    print(table(rows))
    print(
        "\ntargets: step error after settling <= 1 % of the step; sine error after the "
        "transient <= 10 % of its amplitude; u at its limit on <= 1 % of the step's move "
        "and of the sine's judged period"
    )
    if "hydraulic" in args.plants:
        print()
        print(hydraulic_side_by_side(args.output_dir))
    if args.margins is not None:
        chosen = args.margins or [k for k in NEW_PLANTS if k in args.plants]
        print("\nmargins --parameters --quick:")
        for row in rows:
            if row.key in chosen:
                print(f"- {margins_quick(row, args.output_dir)}")
    gains = [r.result.findings.input_gain for r in rows]
    print(
        f"\ninput gains span {math.log10(max(gains) / min(gains)):.1f} decades; "
        f"the study took {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
