"""``mtn-fmu regress``: shipped scenarios pass, a changed controller fails, bad files exit 2.

The shipped CI variants (``scenarios/ci``, 0.5-2.1 s each) run in full; the real 10 s and
20 s scenario files are checked for shape here and run in full by the slow tests
(``python -m pytest -m slow``, about 25 s), as the README of ``scenarios/`` says.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mtn_fmu import StepReference
from mtn_fmu.cli import main
from mtn_fmu.studies.regress import check_golden
from mtn_fmu.studies.scenario import ScenarioError, load_scenario, read_signal_csv, scenario_metrics

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
CI_STEP = SCENARIOS / "ci" / "paper_step_ci.toml"
LOOSE = "[thresholds]\nRMSE = 1.0\nMAE = 1.0\nMAPE = 100.0\nfinal_error = 1.0\n"


def _regress(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["regress", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _junit(report_dir: Path) -> ET.Element:
    return ET.parse(report_dir / "junit.xml").getroot()


def _derived(tmp_path: Path, name: str, body: str, base: Path = CI_STEP) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{base.as_posix()}"\n{body}', "utf-8")
    return path


def test_shipped_ci_scenarios_pass(tmp_path, capsys):
    goldens = {p: p.read_bytes() for p in (SCENARIOS / "golden").glob("*.csv")}
    code, out, err = _regress(capsys, str(SCENARIOS / "ci"), "--report-dir", str(tmp_path))
    assert code == 0, out + err
    assert "4 passed, 0 failed, 0 errors" in out
    suite = _junit(tmp_path).find("testsuite")
    assert suite is not None
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("4", "0", "0")
    names = {case.get("name") for case in suite.iter("testcase")}
    assert names == {"paper_step_ci", "paper_sine_ci", "hydraulic_loop_ci", "hydraulic_margins_ci"}
    summary = (tmp_path / "summary.md").read_text()
    assert "| `paper_step_ci` | passed |" in summary
    assert "y: all" in summary and "points within |d| <= 1e-09" in summary
    # without --update-golden the golden files are left alone
    assert {p: p.read_bytes() for p in goldens} == goldens


def test_shipped_scenario_files_are_consistent():
    full = {p.stem: load_scenario(p) for p in sorted(SCENARIOS.glob("*.toml"))}
    assert set(full) == {"paper_step", "paper_sine", "hydraulic_loop", "hydraulic_margins"}
    step, sine = full["paper_step"], full["paper_sine"]
    assert (step.run.stop_time, step.run.step_size) == (10.0, 1e-4)
    assert (sine.run.stop_time, sine.run.step_size) == (20.0, 1e-4)
    assert step.reference == StepReference(1.0, 0.0)
    assert (sine.reference.offset, sine.reference.amplitude, sine.reference.omega) == (1, 0.1, 1)
    for s in (step, sine):  # plant at rest, default tuning
        assert not s.plant.parameters and not s.controller.parameters
    # the margins study's hardest cases together: B_n x 2, noise, delay, the valve limit
    margins = full["hydraulic_margins"]
    assert margins.reference == step.reference and margins.run == step.run
    assert dict(margins.plant.parameters) == {"chi": 0.02}
    assert (margins.noise.std, margins.measurement.delay) == (1e-5, 3)
    others = [load_scenario(p) for p in sorted((SCENARIOS / "ci").glob("*.toml"))]
    for scenario in [*full.values(), *others]:
        golden = scenario.golden
        assert golden is not None and golden.file.is_file(), scenario.name
        assert golden.file.parent == SCENARIOS / "golden"
        assert golden.file.stat().st_size < 400_000, golden.file
        table = read_signal_csv(golden.file)
        times = scenario.run.times()[golden.indices(scenario.run)]
        np.testing.assert_array_equal(table["time"], times)
        assert set(table) == {"time", *golden.names}
    for path in sorted((SCENARIOS / "sweeps").glob("*.toml")):
        assert load_scenario(path).sweep is not None, path


@pytest.mark.slow  # the 10 s / 20 s scenarios: about 25 s
def test_full_scenarios_pass(tmp_path, capsys):
    code, out, err = _regress(capsys, str(SCENARIOS), "--report-dir", str(tmp_path))
    assert code == 0, out + err


def test_changed_controller_parameter_fails_readably(tmp_path, capsys):
    path = _derived(tmp_path, "k_plus_5_percent", '[controller.parameters]\n"control.k" = 2.1\n')
    report = tmp_path / "report"
    code, _, err = _regress(capsys, str(path), "--report-dir", str(report))
    assert code == 1
    assert "FAILED k_plus_5_percent" in err
    line = next(x for x in err.splitlines() if x.strip().startswith("y:"))
    # scenarios/README.md quotes it
    assert line.strip() == (
        "y: 1394 of 1401 points outside the band |d| <= 1e-09; worst at t = 0.0192 s: "
        "0.944529036 against golden 0.944383503 (d = 0.000146, allowed 1e-09)"
    )
    assert "RMSE = 0.121234 (must be <= 0.125): ok" in err  # only the band catches it
    failure = _junit(report).find("testsuite/testcase/failure")
    assert failure is not None and failure.get("type") == "regression"
    assert "y:" in failure.get("message", "")
    assert (report / "k_plus_5_percent.csv").is_file()
    assert (report / "k_plus_5_percent.png").is_file()
    assert "**FAILED**" in (report / "summary.md").read_text()


def test_threshold_violation_fails(tmp_path, capsys):
    path = _derived(tmp_path, "strict", "[thresholds]\nRMSE = 0.1\n")
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 1
    assert "RMSE = 0.121242 (must be <= 0.1): VIOLATED" in err


def test_crashing_scenario_is_a_failure_with_its_record(tmp_path, capsys):
    path = _derived(tmp_path, "crash", '[controller.parameters]\n"filter.theta" = -1.0\n')
    report = tmp_path / "r"
    code, _, err = _regress(capsys, str(path), "--report-dir", str(report))
    assert code == 1
    assert "co-simulation stopped at t = 0" in err and "filter.theta" in err
    failure = _junit(report).find("testsuite/testcase/failure")
    assert failure is not None and failure.get("type") == "CosimulationError"
    partial = read_signal_csv(report / "crash.partial.csv")
    assert partial["time"][0] == 0.0


def test_update_golden_only_when_asked(tmp_path, capsys):
    body = '[golden]\nfile = "mine.csv"\n[run]\nstop_time = 0.05\n' + LOOSE
    path = _derived(tmp_path, "mine", body)
    golden = tmp_path / "mine.csv"
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 2 and "golden file not found" in err and "--update-golden" in err
    code, _, err = _regress(
        capsys, str(path), "--report-dir", str(tmp_path / "r"), "--update-golden"
    )
    assert code == 0 and golden.is_file(), err
    written = golden.read_bytes()
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 0, err
    assert golden.read_bytes() == written
    scenario = load_scenario(path)
    table = read_signal_csv(golden)
    assert table["time"].size == scenario.golden.indices(scenario.run).size == 501


def test_golden_band_is_pointwise(built_fmus):
    """The band: |actual - golden| <= atol + rtol |golden| at the golden file's points."""
    from mtn_fmu.studies.scenario import run_scenario

    scenario = load_scenario(CI_STEP).with_changes(stop_time=0.01)
    result = run_scenario(scenario, *built_fmus)
    idx = scenario.golden.indices(scenario.run)
    golden = {"time": result["time"][idx]}
    golden.update({s: result[s][idx].copy() for s in scenario.golden.names})
    checks = check_golden(scenario, result.data, golden)
    assert all(c.passed and c.max_deviation == 0.0 for c in checks)
    golden["y"][50] += 9.9e-10  # inside atol = 1e-9
    assert all(c.passed for c in check_golden(scenario, result.data, golden))
    golden["y"][50] += 2e-11
    (y,) = [c for c in check_golden(scenario, result.data, golden) if c.signal == "y"]
    assert (y.outside, y.worst_time) == (1, pytest.approx(result["time"][idx[50]]))
    metrics = scenario_metrics(result.data, "y", "y_ref")
    assert metrics["RMSE"] == result.metrics().rmse
    assert metrics["final_error"] == abs(result["y"][-1] - 1.0)


BAD_FILES = {
    "not_toml": ("[run\nstop_time = 1", "not valid TOML"),
    "unknown_section": ("[runn]\nstop_time = 1\n", "runn: unknown key (did you mean 'run'?)"),
    "negative_stop": ("[run]\nstop_time = -1.0\n", "run.stop_time: must be a finite number"),
    "step_not_dividing": ("[run]\nstop_time = 0.00015\n", "run.stop_time: stop_time - start"),
    "bad_type": ('[golden.signals]\ny = { atol = "small" }\n', "golden.signals.y.atol"),
    "unrecorded_signal": ("[golden.signals]\nzz = { atol = 1 }\n", "golden.signals.zz: is not"),
    "unknown_metric": ("[thresholds]\nRMS = 1.0\n", "thresholds.RMS: unknown key"),
    "bad_approximator": (
        '[controller.build]\napproximator = "nope"\n',
        "controller.build.approximator",
    ),
    "fmu_and_build": ('[controller]\nfmu = "x.fmu"\n', "controller: needs exactly one of"),
    "reference_kind": ('[reference]\nkind = "ramp"\n', "reference.kind: must be one of"),
    "reference_key": ("[reference]\nfinall = 2.0\n", "reference.finall: unknown key"),
    "parameter_value": ("[plant.parameters]\nm = [1, 2]\n", "plant.parameters.m: must be a"),
    "quoted_key": ('[controller.parameters]\n"control.k" = {}\n', 'parameters."control.k"'),
    "bad_sweep": (
        '[sweep]\nkind = "grid"\n[sweep.parameters]\n"plant.m" = { relative = 0.2 }\n',
        'sweep.parameters."plant.m": a grid axis must be a list',
    ),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_malformed_scenario_exits_2_naming_the_key(tmp_path, capsys, name):
    body, expected = BAD_FILES[name]
    path = _derived(tmp_path, name, body) if name != "not_toml" else tmp_path / "not_toml.toml"
    if name == "not_toml":
        path.write_text(body)
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 2
    assert expected in err, err
    assert str(path) in err
    error = _junit(tmp_path / "r").find("testsuite/testcase/error")
    assert error is not None and expected in error.get("message", "")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.path == path


def test_missing_file_and_unknown_variable_exit_2(tmp_path, capsys):
    code, _, err = _regress(capsys, str(tmp_path / "absent.toml"), "--report-dir", str(tmp_path))
    assert code == 2 and "scenario file not found" in err
    path = _derived(tmp_path, "mass", "[plant.parameters]\nmass = 3.0\n")
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path))
    assert code == 2 and "no variable 'mass'" in err
    cycle = tmp_path / "cycle.toml"
    cycle.write_text('extends = "cycle.toml"\n')
    with pytest.raises(ScenarioError, match="extends itself"):
        load_scenario(cycle)


def test_one_bad_file_among_good_ones(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\nstop_time = 1\n")
    good = _derived(tmp_path, "good", '[run]\nstop_time = 0.02\n[golden]\nfile = "g.csv"\n' + LOOSE)
    code, _, _ = _regress(capsys, str(good), "--report-dir", str(tmp_path), "--update-golden")
    assert code == 0
    code, out, err = _regress(capsys, str(good), str(bad), "--report-dir", str(tmp_path))
    assert code == 2  # every input is checked first: nothing runs when one is unusable
    assert "ERROR  bad" in err and "controller: is required" in err
    assert "SKIPPED good" in err and "not run: 1 of the 2 scenario files are unusable" in err
    assert "PASSED" not in out and "1 not run" in out
    assert _junit(tmp_path).find("testsuite").get("skipped") == "1"


#: ``scenarios/README.md``, "What the shipped scenarios measure", the CI variants
#: (``python -m examples.scenario_figures --ci``): each metric as shipped.
CI_METRICS = {
    "hydraulic_loop_ci": dict(
        RMSE=0.02295212, MAE=0.00537245, final_error=3.510866e-05, mean_error=0.005952896,
        u_ripple=0.006051346, u_peak=0.5,
    ),
    "hydraulic_margins_ci": dict(
        RMSE=0.1064318, MAE=0.01933454, MAPE=1.933454, final_error=1.023439e-05,
        mean_error=1.516108e-05, u_ripple=0.005303866, u_peak=0.5,
    ),
    "paper_sine_ci": dict(
        RMSE=0.1213283, MAE=0.02107188, MAPE=2.103767, final_error=0.00085704,
        mean_error=0.0009124453, u_ripple=2.32258e-07, u_peak=3.669719,
    ),
    "paper_step_ci": dict(
        RMSE=0.1212418, MAE=0.0202615, MAPE=2.02615, final_error=1.780073e-06,
        mean_error=2.694799e-06, u_ripple=1.288493e-09, u_peak=3.669423,
    ),
}  # fmt: skip
#: ... and the band table: the smallest deviation from the golden a change makes.
CI_SMALLEST = {
    "control.k x 1.05": dict(
        y=0.000145533, w_norm=8.923491e-05, inv_b_hat=2.530496e-10, u=0.002691609,
        x2=0.08006024,
    ),
    "control.k x (1 + 1e-6)": dict(
        y=3.026663e-09, w_norm=1.726753e-09, inv_b_hat=5.141203e-15, u=5.312603e-08,
        x2=1.653986e-06,
    ),
    "1 % changes": dict(
        y=5.127055e-06, w_norm=4.017671e-06, inv_b_hat=5.383351e-12, u=3.87935e-05,
        x2=0.0007707618,
    ),
}  # fmt: skip


def _scenario_figures(paths, built_fmus, native_fmus):
    from examples.scenario_figures import CHANGES, ROUND_OFF, measure

    python = dict(zip(("controller", "plant"), built_fmus, strict=True))
    native = {
        "controller": native_fmus[("MTNController", 2)],
        "plant": native_fmus[("HydraulicServo", 2)],
    }
    return measure(paths, (*ROUND_OFF, *CHANGES), native, python=python)


def _check_bands(found, smallest: dict[str, dict[str, float]]) -> None:
    """As shipped and round-off: at most 1e-3 of a band (measured: as shipped 0 on the
    machine that wrote the golden files, 3.7e-5 of a band on another CPU; round-off 3.5e-4)
    and every scenario passes; each change fails every scenario through every signal, by
    the pinned smallest deviations (relative 1e-6; the 1-ppm change 1e-4: the round-off,
    3e-14 in y, is 1e-5 of its 3e-9)."""
    from examples.scenario_figures import ROUND_OFF

    round_off = {c.label for c in ROUND_OFF}
    for m in found:
        if m.change == "as shipped" or m.change in round_off:
            # the golden files were written on one machine: another CPU, BLAS kernel or
            # compiler moves the last bits (the spread of benchmarks/spread.py), not a band
            assert all(d <= 1e-3 * m.bands[s] for s, d in m.deviations.items()), m
        else:
            assert m.outside == tuple(m.deviations), m  # every signal fails
    for label, figures in smallest.items():
        runs = [
            m for m in found if (m.change.endswith("x 1.01") if "%" in label else m.change == label)
        ]
        tolerance = 1e-4 if "1e-6" in label else 1e-6
        for signal, expected in figures.items():
            name = "x[2]" if signal == "x2" else signal
            got = min(m.deviations[name] for m in runs if name in m.deviations)
            assert got == pytest.approx(expected, rel=tolerance), (label, signal)


def _readme_lines(text: str) -> None:
    readme = (SCENARIOS / "README.md").read_text("utf-8")
    for line in text.splitlines():
        assert line in readme, line


@pytest.mark.slow
def test_scenario_readme_figures_ci(built_fmus, native_fmus):
    """``scenarios/README.md``'s figures of the CI variants: the metrics as shipped
    (relative 1e-6; the round-off moves them by 2.6e-8 at most), the golden bands against
    round-off and changes, and the README's tables as the script prints them."""
    from examples.scenario_figures import metrics_table, scenario_files, verdict_table

    found = _scenario_figures(scenario_files(ci=True), built_fmus, native_fmus)
    for m in found:
        if m.change == "as shipped":
            expected = CI_METRICS[m.scenario]
            assert {k for k, v in m.metrics.items() if v == v} == set(expected)
            for metric, value in expected.items():
                assert m.metrics[metric] == pytest.approx(value, rel=1e-6), (m.scenario, metric)
    _check_bands(found, CI_SMALLEST)
    _readme_lines(metrics_table(found))
    _readme_lines(verdict_table(found))


#: The same for the full scenarios (``python -m examples.scenario_figures``).
FULL_METRICS = {
    "hydraulic_loop": dict(
        RMSE=0.01492883, MAE=0.002659779, final_error=1.343566e-07, mean_error=0.0008061153,
        u_ripple=7.779393e-05, u_peak=0.5,
    ),
    "hydraulic_margins": dict(
        RMSE=0.03365822, MAE=0.001938549, MAPE=0.1938549, final_error=1.065386e-05,
        mean_error=4.247936e-06, u_ripple=0.005330116, u_peak=0.5,
    ),
    "paper_sine": dict(
        RMSE=0.01919821, MAE=0.001147989, MAPE=0.1147755, final_error=0.0004135942,
        mean_error=0.000146749, u_ripple=1.230848e-07, u_peak=3.669719,
    ),
    "paper_step": dict(
        RMSE=0.02711307, MAE=0.001013501, MAPE=0.1013501, final_error=7.117623e-08,
        mean_error=1.009435e-07, u_ripple=1.490993e-13, u_peak=3.669423,
    ),
}  # fmt: skip
FULL_SMALLEST = {
    "control.k x 1.05": dict(
        y=0.000145533, w_norm=8.92347e-05, inv_b_hat=1.898715e-10, u=0.0008990893,
        x2=0.07310628,
    ),
    "control.k x (1 + 1e-6)": dict(
        y=3.026663e-09, w_norm=1.726742e-09, inv_b_hat=3.833232e-15, u=1.881907e-08,
        x2=1.504079e-06,
    ),
    "1 % changes": dict(
        y=4.881394e-06, w_norm=4.019458e-06, inv_b_hat=5.383351e-12, u=8.006712e-06,
        x2=0.00058385,
    ),
}  # fmt: skip


@pytest.mark.slow  # the full scenarios' figures: about 2 min
def test_scenario_readme_figures_full(built_fmus, native_fmus):
    """The same for the full scenarios. ``paper_step``'s u ripple (1.5e-13, the steady
    state of a smooth loop) is round-off: the round-off runs move it by 2e-3 of itself,
    so it is bounded (1e-12), not pinned."""
    from examples.scenario_figures import metrics_table, scenario_files, verdict_table

    found = _scenario_figures(scenario_files(ci=False), built_fmus, native_fmus)
    for m in found:
        if m.change == "as shipped":
            expected = dict(FULL_METRICS[m.scenario])
            if m.scenario == "paper_step":
                assert m.metrics["u_ripple"] <= 1e-12
                expected.pop("u_ripple")
            for metric, value in expected.items():
                assert m.metrics[metric] == pytest.approx(value, rel=1e-6), (m.scenario, metric)
    _check_bands(found, FULL_SMALLEST)
    _readme_lines(metrics_table(found))
    _readme_lines(verdict_table(found))


def test_a_scenario_names_an_enumerations_item(tmp_path, capsys):
    """``"differentiator.kind" = "levant"`` in a scenario: the FMU's enumeration set by
    the item's name (a real run, off the default's golden); an unknown name is refused
    naming the items."""
    body = '[controller.parameters]\n"differentiator.kind" = "levant"\n' + LOOSE
    path = _derived(tmp_path, "levant", body)
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 1 and "FAILED levant" in err, err
    assert "y:" in err and "outside the band" in err  # it ran, with another observer
    path = _derived(tmp_path, "typo", '[controller.parameters]\n"differentiator.kind" = "Levant"\n')
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "t"))
    assert code != 0
    assert "'Levant' is not one of its items 'linear' (1), 'levant' (2)" in err, err
