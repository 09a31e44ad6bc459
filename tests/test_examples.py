"""Examples are importable and do what they say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller_fmu.native.toolchain import LINUX64
from examples import hydraulic_step
from mtn_fmu.build import build_native_fmus


def test_hydraulic_step_example(tmp_path, capsys):
    result = hydraulic_step.run(stop_time=1.0)
    assert result.metrics().rmse < 0.1
    path = hydraulic_step.write_csv(result, tmp_path / "step.csv")
    back = np.genfromtxt(path, delimiter=",", names=True)
    assert np.array_equal(back["y"], result["y"])
    hydraulic_step.main(["--stop-time", "0.5", "--output", str(tmp_path / "main.csv")])
    assert "RMSE" in capsys.readouterr().out


@pytest.mark.slow
def test_tune_study_on_the_motor_driven_link(tmp_path):
    """One plant of ``examples/tune_study.py`` (docs/commissioning.md's table): tune it,
    cosimulate with the file, build with the file and run it in a bare FMPy loop."""
    from examples import tune_study

    (row,) = tune_study.run_study(tmp_path, keys=("motor_link",))
    f, d = row.result.findings, row.result.design
    assert row.result.passed and all(c.passed for c in row.result.checks)
    # measured: n = 3, B_3 622.83 (true 623.05) from two points, bandwidth 15 rad/s
    assert f.order == 3 and d.bandwidth == pytest.approx(15.0, rel=1e-9)
    assert f.input_gain == pytest.approx(622.83, rel=1e-4)
    assert row.true_gain == pytest.approx(623.05, rel=1e-4)
    assert row.cosim_rmse == pytest.approx(0.06906, rel=1e-2)
    assert row.plain_gap == 0.0  # the built FMU's start values are the file's
    assert "| motor-driven link | 3 | 622.83 / 623.05 |" in tune_study.table([row])
    for name in ("motor_link.toml", "motor_link.png"):
        assert (tmp_path / name).is_file()


#: ``python -m examples.tune_study``, measured (x86-64, gcc 12): per plant the relative
#: degree, the loop bandwidth [rad/s], the sine's frequency [rad/s] (the plant's time
#: scale: a third of the loop bandwidth or the slowest pole; lower for the actuator arm and
#: the oven, whose input range cannot drive it) and its error after the transient over its
#: amplitude.
STUDY = {
    "hydraulic": (3, 150.0, 50.0, 1.588e-3),
    "servo_c": (3, 150.0, 50.0, 1.588e-3),
    "motor_link": (3, 15.0, 5.0, 7.904e-3),
    "n2_nonlinear": (2, 15.0, 3.398, 0.01537),
    "pendulum_motor": (2, 150.0, 8.615, 3.329e-6),
    "thermal_oven": (2, 0.03, 9.062e-4, 1.226e-3),
    "gravity_arm": (3, 15.0, 5.0, 4.922e-3),
    "conical_tank": (2, 1.5, 0.08936, 7.166e-3),
}


@pytest.mark.slow
def test_tune_study_commissions_all_eight_plants(tmp_path):
    """The whole study (a few minutes): every plant commissioned with its connections, limits
    and --y-step only, every check passed (the step within 1 % after settling, the sine
    within 10 % of its amplitude after the transient, u at its limit on at most 1 % of the
    samples where the reference moves, the robustness cases), every experiment's input
    inside the range, the built FMU running the file."""
    from examples import tune_study

    rows = tune_study.run_study(tmp_path)
    assert [r.key for r in rows] == list(tune_study.PLANTS)
    for row in rows:
        res, spec = row.result, tune_study.PLANTS[row.key]
        f, d = res.findings, res.design
        order, bandwidth, omega, sine = STUDY[row.key]
        assert res.passed, res.report()
        lo, hi = spec.u_limits
        assert lo <= f.input_span[0] and f.input_span[1] <= hi, row.key
        assert f.order == order and d.bandwidth == pytest.approx(bandwidth, rel=1e-6)
        by = {c.name: c for c in res.checks}
        assert by["sine"].metrics["omega"] == pytest.approx(omega, rel=1e-2), row.key
        assert by["sine"].metrics["tracking_ratio"] == pytest.approx(sine, rel=0.15), row.key
        for name in ("step", "sine"):  # measured: 0, the oven's step 0.57 % (its start)
            assert by[name].metrics["saturated_ratio"] <= 0.01, (row.key, name)
        assert row.plain_gap == 0.0
    text = tune_study.table(rows)
    assert text.count("| 6 of 6 |") == len(tune_study.PLANTS)
    # margins --parameters --quick on the new plants (docs/margins.md's summary): measured
    by_key = {r.key: r for r in rows}
    for key, (runs, missed) in {
        # emissivity x2 > 1: the FMU refuses it; T_amb x2 and the heater's range narrowed
        # to [250, 1750] W: the oven cannot come down to the sine's lowest point, 26 degC
        "thermal_oven": (52, 4),
        # the sine's u ripple with noise of 1e-5 of the step; k_t x0.5 and R x2 on the sine
        "gravity_arm": (56, 3),
        "conical_tank": (40, 2),  # c_out x2: the pump cannot hold the end of the move
    }.items():
        line = tune_study.margins_quick(by_key[key], tmp_path, workers=2)
        assert f"{runs} runs in" in line and f"{missed} run(s) miss a target" in line, line


@pytest.mark.slow
def test_the_tuned_hydraulic_design_against_tables_1_and_2(tmp_path):
    """docs/commissioning.md's second table (``tune_study.hydraulic_side_by_side``): the
    paper's two scenarios with the package defaults, the tuned design, the tuned design
    with its shaping off, and the tuned shaped reference itself, measured; then the paper's
    numbers as their own checks: Table 1 met, Table 2 missed by the shaping's own lag."""
    from examples import tune_study

    tune_study.run_study(tmp_path, keys=("hydraulic",))
    text = tune_study.hydraulic_side_by_side(tmp_path)
    rows = {
        line.split(" | ")[0].lstrip("| "): line.split(" | ")[1:] for line in text.splitlines()[2:]
    }
    figures = {label: (float(cells[0]), float(cells[2])) for label, cells in rows.items()}
    measured = {
        "package defaults": (0.02711, 0.01920),
        "tuned": (0.03063, 0.02168),
        "tuned, its shaping off": (0.02912, 0.02061),
        "the tuned shaped reference itself (y = x_s)": (0.03037, 0.02149),
    }
    for label, (step, sine) in measured.items():
        assert figures[label][0] == pytest.approx(step, rel=2e-3), label
        assert figures[label][1] == pytest.approx(sine, rel=2e-3), label
    tuned, shaped = figures["tuned"], figures["the tuned shaped reference itself (y = x_s)"]
    assert tuned[0] <= 0.0336  # Table 1 (MTN): met
    assert tuned[1] > 0.01997 and shaped[1] > 0.01997  # Table 2: missed, by the shaping
    assert tuned[1] - shaped[1] < 5e-4  # the loop adds little to the shaping's lag


@pytest.mark.slow
def test_design_choices_each_undone(native_fmus, tmp_path):
    """``examples/design_choices.py`` (docs/algorithm.md's departures table), the 1 s runs: each
    choice of the defaults against the change that undoes it, measured."""
    from examples import design_choices as dc
    from mtn_fmu.parameters import ControllerStructure

    controller, plant = native_fmus[("MTNController", 2)], native_fmus[("HydraulicServo", 2)]
    controllers = {ControllerStructure(): controller}
    figures = {}
    for choice in dc.CHOICES:
        if choice.stop_time > 1.0:
            continue
        if choice.structure not in controllers:
            controllers[choice.structure] = build_native_fmus(
                tmp_path, choice.structure, (2,), (LINUX64,)
            )[0]
        kept = dc.measure(choice, controllers, plant, undone=False)
        undone = dc.measure(choice, controllers, plant, undone=True)
        figures[choice.undone, choice.case] = (kept, undone)
    # measured: python -m examples.design_choices (docs/algorithm.md's table)
    expected = {
        "Levant's (8), L = 3e9": [(6.26e-11, 0.0157), (0.00746, 0.0379)],
        "the paper's gradient law (gain 0.01)": [(2.1e-5, 0.023)],
        "on y, as printed (differentiator.input = output)": [(3.67, 4.51)],
        "on y, as printed": [(2.1e-5, 1.45e-4)],
        "from zero (filter.start = zero)": [(0.113, 0.213)],
        "one, as printed (16)": [(3.23e-6, 7.14e-5), (0.113, 0.0789)],
        "order n (reference.order = 3)": [(3.67, 20.3)],
        "t = 3 (40 weights)": [(2.1e-5, 4.41e-4)],
    }
    measured: dict[str, list] = {}
    for (undone, _), pair in figures.items():
        if undone.startswith("error poles 300"):
            continue
        measured.setdefault(undone, []).append(pair)
    assert measured.keys() == expected.keys()
    for undone, pairs in expected.items():
        for (kept, changed), (k, u) in zip(measured[undone], pairs, strict=True):
            assert kept == pytest.approx(k, rel=0.01, abs=1e-12), undone
            assert changed == pytest.approx(u, rel=0.01), undone
    # version 0.1's gains diverge at 9.6 ms with chi x 2; the defaults track
    kept, changed = next(v for (u, _), v in figures.items() if u.startswith("error poles 300"))
    assert kept == math.inf and -changed == pytest.approx(9.6e-3, abs=1e-4)
