"""The margins study (``mtn_fmu.studies.margins``, ``mtn-fmu margins``) and the measurement
rests on (``cosimulate``'s delay, noise, quantisation, drive scale; the scenario files'
``[measurement]``).

The short study (``MarginSpec.quick()``: every group, a few cases each, 1 s and 2 s) runs
here on the native FMUs; the full one (482 runs, docs/margins.md's table) is
``python benchmarks/margins_study.py``.
"""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest
from agreement import assert_agrees

from controller_fmu.native.toolchain import LINUX64
from controller_fmu.variables import parameter_values
from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from mtn_fmu.build import build_native_fmus
from mtn_fmu.cli import main
from mtn_fmu.cosim import cosimulate
from mtn_fmu.presets import PRESETS, preset
from mtn_fmu.studies.margins import (
    GROUPS,
    MarginCase,
    MarginRow,
    MarginSpec,
    MarginTargets,
    margin_cases,
    plant_constants,
    run_margins,
)
from mtn_fmu.studies.scenario import RIPPLE_WINDOW, MeasurementSpec, parse_scenario, u_ripple
from plant_models import HydraulicServo

H = 1e-4


@pytest.fixture(scope="module")
def fmus(native_fmus):
    return native_fmus[("MTNController", 2)], native_fmus[("HydraulicServo", 2)]


@pytest.fixture(scope="module")
def quick(fmus):
    return run_margins(*fmus, spec=MarginSpec.quick(), workers=2)


def test_the_cases_of_the_study(fmus):
    constants = plant_constants(fmus[1])
    assert list(constants) == ["m", "k_s", "c", "V_t", "beta_e", "omega", "C_t", "chi"]
    spec = MarginSpec()
    cases = margin_cases(spec, constants)
    by = {g: [c for c in cases if c.group == g] for g in GROUPS}
    assert len(by["plant"]) == 8 * 4 and len(by["monte_carlo"]) == 200
    assert [c.noise_std for c in by["noise"]] == [1e-6, 1e-5, 1e-4]
    assert by["quantisation"][0].quantization == 2.0 / 2**16
    assert [c.delay for c in by["delay"]] == [1, 2, 3]
    assert dict(by["u_limit"][0].controller_parameters) == {
        "control.u_min": -0.5,
        "control.u_max": 0.5,
    }
    # every Monte Carlo variant within +-30 %, seeded: the same draws every time
    for c in by["monte_carlo"]:
        for name, value in c.plant_parameters:
            assert 0.7 <= value / constants[name] <= 1.3
    again = margin_cases(spec, constants)
    assert [c.plant_parameters for c in again] == [c.plant_parameters for c in cases]
    with pytest.raises(ValueError, match="spread"):
        MarginSpec(spread=1.5)


@pytest.mark.slow
def test_the_short_study_meets_every_target(quick):
    assert quick.passed, quick.summary
    assert len(quick.rows) == 2 * (1 + 16 + 4 + 2 + 1 + 1 + 1)
    nominal = {r.scenario: r for r in quick.rows if r.case.group == "nominal"}
    # measured (the smooth default design: to rounding)
    assert nominal["step"].metrics["RMSE"] == pytest.approx(0.0857352, rel=1e-5)
    assert nominal["step"].metrics["u_ripple"] < 1e-9
    noisy = next(r for r in quick.rows if r.scenario == "step" and r.case.noise_std == 1e-5)
    assert noisy.metrics["u_ripple"] == pytest.approx(7.4e-3, rel=0.05)
    assert "| step | nominal | 1 | 0 |" in quick.summary


@pytest.mark.slow
def test_version_0_1s_defaults_miss_the_targets(fmus, tmp_path):
    """The defaults of version 0.1 (Levant's observer, the gradient law, t = 3) on the same
    short study: the mass halved diverges, and so do noise std 1e-4 and 3 samples of delay."""

    legacy = preset("levant-v0.1")
    controller, plant = build_native_fmus(tmp_path, legacy.structure, (2,), (LINUX64,))
    values = parameter_values(legacy.parameters(), legacy.structure, changed=True)
    result = run_margins(controller, plant, spec=MarginSpec.quick(), controller_parameters=values)
    failed = {(r.scenario, r.case.label) for r in result.rows if r.diverged}
    assert ("step", "m x0.5") in failed and ("step", "noise std 0.0001") in failed
    assert ("step", "3 sample(s) of delay") in failed
    nominal = next(r for r in result.rows if r.case.group == "nominal")
    assert nominal.failures == (f"u ripple {nominal.metrics['u_ripple']:.3g} > 0.001",)


def test_targets():
    t = MarginTargets()
    nominal = MarginRow(0, "step", MarginCase("nominal", "n"), False, None, {"RMSE": 0.1})

    def row(group, noise=0.0, **metrics):
        full = dict.fromkeys(("RMSE", "final_error", "mean_error", "u_ripple", "u_peak"), 0.0)
        return MarginRow(
            1, "step", MarginCase(group, "x", noise_std=noise), False, None, {**full, **metrics}
        )

    assert t.failures(row("plant", RMSE=0.16), nominal, 0.5) == ["RMSE 0.16 > 0.15"]
    assert t.failures(row("noise", 1e-5, u_ripple=0.02), nominal, 0.5) == ["u ripple 0.02 > 0.01"]
    assert t.failures(row("noise", 1e-4, u_ripple=0.5), nominal, 0.5) == []
    assert t.failures(row("noise", 1e-4, mean_error=0.002), nominal, 0.5) == [
        "mean error 0.002 > 0.001"
    ]
    assert t.failures(row("u_limit", u_peak=0.6), nominal, 0.5) == ["peak |u| 0.6 > 0.5"]
    assert t.failures(row("delay", final_error=math.nan), nominal, 0.5) == [
        "final error nan > 0.001"
    ]
    diverged = MarginRow(2, "step", MarginCase("delay", "d"), True, 0.0164, {})
    assert t.failures(diverged, nominal, 0.5) == ["diverged at 0.0164 s"]


def _cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.mark.slow
def test_cli(fmus, tmp_path):
    code, out, _ = _cli(
        "margins", "--controller", str(fmus[0]), "--plant", str(fmus[1]), "--quick",
        "--no-progress", "--runs", "2", "--output-dir", str(tmp_path),
    )  # fmt: skip
    assert code == 0, out
    assert "every run meets its targets" in out
    for name in ("margins.csv", "margins.md", "margins.png"):
        assert (tmp_path / name).is_file()
    code, _, err = _cli("margins", "--preset", "nope", "--quick")
    assert code == 2 and "unknown preset 'nope'" in err
    code, _, err = _cli("margins", "--controller", str(tmp_path / "x.fmu"), "--plant", str(fmus[1]))
    assert code == 2 and "FMU not found" in err
    assert set(PRESETS) == {"default", "levant-v0.1"}


# --------------------------------------------------------------------------------------
# the measurement options


def test_delay_is_the_pure_loops_measurement_delay(fmus):
    for d in (1, 3):
        fmu = cosimulate(*fmus, StepReference(1.0), 0.02, H, measurement_delay=d)
        loop = simulate_closed_loop(
            MTNController(), HydraulicServo(), StepReference(1.0), 0.02, measurement_delay=d
        )
        assert_agrees("closed_loop_y", fmu["y"], loop["y"], scale=1.0, label=f"delay {d}")


def test_noise_quantisation_and_drive_scale(fmus):
    steps = round(0.02 / H)
    noise = 1e-5 * np.random.default_rng(0).standard_normal(steps + 1)
    a = cosimulate(*fmus, StepReference(1.0), 0.02, H, measurement_noise=noise)
    b = cosimulate(*fmus, StepReference(1.0), 0.02, H, measurement_noise=lambda k, t: noise[k])
    np.testing.assert_array_equal(a["y"], b["y"])
    # quantisation: the controller's e = y_measured - x_d, and x_d (the prefiltered
    # reference) is the same in every run, so the plain run gives it: y_measured is on the
    # grid and within half a step of the plant's own y
    q = 2.0 / 2**16
    plain = cosimulate(*fmus, StepReference(1.0), 0.02, H, record_controller=("e",))
    c = cosimulate(*fmus, StepReference(1.0), 0.02, H, quantization=q, record_controller=("e",))
    measured = c["e"] + (plain["y"] - plain["e"])
    np.testing.assert_allclose(measured / q, np.round(measured / q), rtol=0, atol=1e-6)
    assert np.max(np.abs(measured - c["y"])) <= q / 2 * (1 + 1e-9)
    assert np.max(np.abs(c["y"] - plain["y"])) > 0  # and the loop did see it
    doubled = cosimulate(*fmus, StepReference(1.0), 0.02, H, drive_scale=2.0)
    chi2 = cosimulate(*fmus, StepReference(1.0), 0.02, H, plant_parameters={"chi": 0.02})
    np.testing.assert_array_equal(doubled["y"], chi2["y"])  # the plant's gain is linear in chi
    with pytest.raises(ValueError, match="one value per point"):
        cosimulate(*fmus, StepReference(1.0), 0.02, H, measurement_noise=np.zeros(3))
    with pytest.raises(ValueError, match="measurement_delay"):
        cosimulate(*fmus, StepReference(1.0), 0.02, H, measurement_delay=-1)
    with pytest.raises(ValueError, match="quantization"):
        cosimulate(*fmus, StepReference(1.0), 0.02, H, quantization=math.inf)


def test_scenario_measurement_table_and_ripple():
    data = {
        "controller": {"build": {}},
        "plant": {"build": {"model": "hydraulic"}},
        "reference": {"kind": "step", "final": 1.0},
        "run": {"stop_time": 0.1},
        "measurement": {"delay": 2, "quantization": 1e-5},
    }
    s = parse_scenario(data, "m")
    assert s.measurement == MeasurementSpec(delay=2, quantization=1e-5)
    with pytest.raises(ValueError, match=r"measurement\.delay"):
        parse_scenario({**data, "measurement": {"delay": -1}}, "m")
    # the ripple is about the moving average: a slow sine has next to none (the even
    # 100-sample window sits half a sample off centre: |u'| h / 2 = 5e-5), a 1 kHz ripple
    # on it all of its rms, white noise all of it
    t = H * np.arange(20001)
    assert u_ripple(np.sin(t), t) < 1e-4
    rippled = np.sin(t) + 0.01 * np.sin(2 * np.pi * 1000 * t + 0.3)
    assert u_ripple(rippled, t) == pytest.approx(0.01 / math.sqrt(2), rel=0.02)
    noise = np.random.default_rng(1).standard_normal(t.size)
    assert u_ripple(noise, t) == pytest.approx(1.0, rel=0.02)
    assert RIPPLE_WINDOW == 0.01
