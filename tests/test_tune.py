"""Commissioning (``mtn_fmu.commissioning``, ``mtn-fmu tune``): experiments, identification, design,
check, the parameters file, and where it is accepted (cosim, scenario files, build).

The figures pinned are the measured ones (``python -m examples.tune_study`` prints them for
every plant): the identification is deterministic (noise-free plants, the same experiments),
so they hold to rounding; the checks' figures are those of the smooth default design.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io

import numpy as np
import pytest

from mtn_fmu.cli import main
from mtn_fmu.commissioning import (
    PlantRunner,
    TuneError,
    TuneInputError,
    TuneRequest,
    identify,
    tune,
    write_tuned_parameters,
)
from mtn_fmu.parameter_file import read_parameter_file
from plant_models.hydraulic import HydraulicParameters

#: Measured on the hydraulic plant (x86-64, gcc 12): 1/B_n at the end of the x0.5 and x2
#: runs over the prior, the sine's error after its transient over its amplitude (at a
#: third of the loop bandwidth), and the largest u of the check's step.
INV_B_HALF = 1.960
INV_B_DOUBLE = 0.498
SINE_HYDRAULIC = 1.588e-3
STEP_U_MAX = 2.468


@pytest.fixture(scope="module")
def hydraulic(native_fmus):
    return native_fmus[("HydraulicServo", 2)]


@pytest.fixture(scope="module")
def tuned(hydraulic):
    """The hydraulic plant commissioned: input range +-5, unit steps."""
    return tune(TuneRequest(hydraulic, u_min=-5.0, u_max=5.0, y_step=1.0))


def test_identification_finds_the_hydraulic_chain_form(tuned):
    """Against the plant's own chain form (53): the relative degree, the input gain and the
    resonance, from doublets of 30 % of the input range lasting 6.4 ms."""
    f = tuned.findings
    hp = HydraulicParameters()
    a, b = hp.chain_coefficients()
    assert f.order == 3
    assert f.input_gain == pytest.approx(b, rel=1.5e-3)  # measured: -9.6e-4
    assert f.input_gain == pytest.approx(3154882.0, rel=1e-5)
    resonance = max(f.poles, key=lambda p: p.imag)
    exact = max(np.roots([1.0, -a[2], -a[1], -a[0]]), key=lambda p: p.imag)
    assert resonance.imag == pytest.approx(exact.imag, rel=2e-3)
    assert resonance.real == pytest.approx(exact.real, rel=2e-2)
    # the static term a_1 is not determined by 20 ms of experiment: fitted as zero
    assert f.chain[0] == 0.0 and f.unstable_rate == 0.0
    assert f.noise_std == 0.0 and f.restore == "state"
    # the step test finds no rest (an integrator): one point, at rest, and the inputs
    # applied stay within the range
    assert f.step_test is not None and not f.step_test.settled
    assert len(f.points) == 1 and f.points[0].output == 0.0
    assert -5.0 <= f.input_span[0] and f.input_span[1] <= 5.0


def test_the_design_passes_its_check(tuned):
    assert tuned.passed
    d = tuned.design
    assert d.structure.n == 3 and d.structure.t == 1
    assert d.bandwidth == pytest.approx(150.0)  # the sample time's bound, 0.015 / h
    assert d.limits == {"sample time": pytest.approx(150.0)}
    by = {c.name: c for c in tuned.checks}
    assert set(by) == {
        "step",
        "sine",
        "input gain x0.5",
        "input gain x2",
        "noise 1e-4 of the step",
        "1 sample of delay",
    }
    # the adaptation finds the changed input gain: 1/B_n ends near twice and half the prior
    assert by["input gain x0.5"].metrics["inv_b_ratio"] == pytest.approx(INV_B_HALF, rel=1e-2)
    assert by["input gain x2"].metrics["inv_b_ratio"] == pytest.approx(INV_B_DOUBLE, rel=1e-2)
    assert by["step"].metrics["settled_ratio"] < 1e-5
    # the sine: 0.4 of the step at a third of the loop bandwidth (the plant's poles, the
    # integrator's aside, are faster: |p| = 298), not slowed; its error after the transient
    # measured 0.16 % of the amplitude (26 % with the prefilter at 0.25/h, where the
    # sampling bias of x_d^(n) ruled: tune.prefilter_errors)
    assert by["sine"].metrics["omega"] == pytest.approx(50.0)
    assert by["sine"].metrics["omega_target"] == pytest.approx(50.0)
    assert by["sine"].metrics["tracking_ratio"] == pytest.approx(SINE_HYDRAULIC, rel=0.05)
    assert tuned.design.reference_bandwidth == pytest.approx(632.5, rel=1e-3)
    for c in tuned.checks:
        assert -5.0 <= c.metrics["u_min"] and c.metrics["u_max"] <= 5.0
        assert c.metrics["saturated_ratio"] == 0.0  # u never at its limit
    # the shaping keeps the step's u inside half the range (measured 2.47 of 5)
    assert by["step"].metrics["u_max"] == pytest.approx(STEP_U_MAX, rel=0.02)


def test_the_saturation_criterion_fails_a_design_that_saturates(tuned, native_fmus):
    """The controller clips its command exactly to ``[u_min, u_max]``, so a sample of ``u``
    at a limit is one at which it saturated (the FMU's ``saturated``). The tuned design
    keeps ``u`` off its limits (above); the same design with its shaping switched off (the
    prefilter alone, as the package defaults run) saturates on the step's move, measured
    30 samples of the 667 it covers (4.5 %), and the check fails it although its error
    after settling passes."""
    from mtn_fmu.commissioning.check import SATURATION_TARGET, check

    d = tuned.design
    off = {"reference.max_rate": 0.0, "reference.max_accel": 0.0, "reference.lead": 0}
    bare = dataclasses.replace(d, params=d.params.replace(off), max_rate=0.0, max_accel=0.0)
    controller = native_fmus[("MTNController", 2)]
    runs = {r.name: r for r in check(bare, tuned.findings, tuned.request, controller)}
    step = runs["step"]
    assert step.metrics["settled_ratio"] <= 0.01  # the step error alone would pass
    assert step.metrics["saturated_ratio"] == pytest.approx(0.045, rel=0.1)
    assert step.metrics["saturated_ratio"] > SATURATION_TARGET
    assert not step.passed
    assert any("at its limit on 4.5% of the samples" in f for f in step.failures)


def test_parameters_file_round_trip(tuned, tmp_path):
    path = write_tuned_parameters(tuned, tmp_path / "hydraulic.toml")
    file = read_parameter_file(path)
    assert file.structure == tuned.design.structure
    assert file.values == tuned.design.values()
    text = path.read_text()
    assert "[tune]" in text and "relative_degree = 3" in text and "[[tune.check]]" in text


def test_an_unstable_plant_with_a_fast_lag(native_fmus, tmp_path):
    """The motor pendulum (upright, unstable): its electrical lag (0.15 ms) is faster than
    the loop can follow at 0.1 ms, so n = 2 and B_2 = k_t / (J R); the unstable pole +8.9."""
    from plant_models.c_plants import EXAMPLE_PLANTS, build_example_plant, pendulum_inertia

    plant = build_example_plant("pendulum_motor", tmp_path)
    result = tune(
        TuneRequest(plant, output="angle", input="voltage", u_min=-10, u_max=10, y_step=0.1)
    )
    p = EXAMPLE_PLANTS["pendulum_motor"].parameters
    f = result.findings
    assert f.order == 2
    assert f.input_gain == pytest.approx(p["k_t"] / (pendulum_inertia(p) * p["R_m"]), rel=2e-3)
    assert f.unstable_rate == pytest.approx(8.902, rel=1e-3)
    assert result.passed and result.design.bandwidth > 3 * f.unstable_rate


def test_request_and_plant_errors(hydraulic, tmp_path):
    with pytest.raises(TuneInputError, match="u_min must be below u_max"):
        TuneRequest(hydraulic, u_min=1.0, u_max=-1.0)
    with pytest.raises(TuneInputError, match="order must be"):
        TuneRequest(hydraulic, order=9)
    with pytest.raises(TuneInputError, match="FMU not found"):
        PlantRunner(TuneRequest(tmp_path / "none.fmu"), 1e-4).dispose()
    with pytest.raises(TuneInputError, match="has no Real output 'position'; its outputs are"):
        PlantRunner(TuneRequest(hydraulic, output="position"), 1e-4).dispose()
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(TuneInputError, match="is not a valid FMU"):
        PlantRunner(TuneRequest(bad), 1e-4).dispose()
    # the plant's own refusal at initialisation
    request = TuneRequest(hydraulic, plant_parameters=(("m", -1.0),))
    with PlantRunner(request, 1e-4) as runner, pytest.raises(TuneInputError, match="refuses"):
        identify(runner, request)


def _cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def test_cli_exit_codes(hydraulic, tmp_path):
    output = tmp_path / "tuned.toml"
    code, out, _ = _cli(
        "tune", "--plant", str(hydraulic), "--u-min", "-5", "--u-max", "5", "--y-step", "1",
        "--output", str(output), "--plot", str(tmp_path / "tune.png"),
    )  # fmt: skip
    assert code == 0 and output.is_file() and (tmp_path / "tune.png").is_file()
    assert "relative degree n = 3" in out and "passed in" in out
    # unusable input: exit 2 with the reason
    code, _, err = _cli(
        "tune", "--plant", str(tmp_path / "none.fmu"), "--u-min", "-1", "--u-max", "1",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    assert code == 2 and "FMU not found" in err
    code, _, err = _cli(
        "tune", "--plant", str(hydraulic), "--u-min", "1", "--u-max", "-1",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    assert code == 2 and "--u-min must be below --u-max" in err
    assert not (tmp_path / "x.toml").exists()


def test_limits_that_cannot_hold_the_output(tuned):
    """The design refuses a step the input range cannot hold (the identified spring needs
    u = -a_1 y / B_n), and an unstable plant that the sample time cannot hold: exit 1 (the
    plant and the limits, not an unusable input), saying what to change."""
    import dataclasses

    from mtn_fmu.commissioning.design import design

    f = dataclasses.replace(tuned.findings, chain=(-169.0, *tuned.findings.chain[1:]))
    request = TuneRequest(tuned.request.plant_fmu, u_min=-1e-5, u_max=1e-5, y_step=1.0)
    with pytest.raises(TuneError, match=r"cannot hold the output 1 away from 0.*y_step"):
        design(f, request)
    unstable = dataclasses.replace(tuned.findings, poles=(complex(1e3, 0),))
    with pytest.raises(TuneError, match=r"unstable pole at \+1e\+03.*sample_time"):
        design(unstable, tuned.request)


def test_the_file_everywhere_parameters_are_set(tuned, hydraulic, tmp_path):
    """``cosim --parameters``, ``build --parameters`` (the FMU then runs tuned with no
    parameter set), a scenario's ``parameters_file``: the same run."""
    from mtn_fmu.studies.scenario import load_scenario, run_scenario

    path = write_tuned_parameters(tuned, tmp_path / "tuned.toml")
    code, _, err = _cli(
        "build", "--parameters", str(path), "--output-dir", str(tmp_path / "d"),
        "--platforms", "linux64", "--fmi-version", "2",
    )  # fmt: skip
    assert code == 0, err
    native = tmp_path / "d" / "MTNController-native-fmi2.fmu"
    python = tmp_path / "d" / "MTNController.fmu"
    common = ["--plant", str(hydraulic), "--stop-time", "0.2", "--plot", ""]
    code, _, err = _cli(
        "cosim", "--controller", str(native), "--parameters", str(path),
        "--csv", str(tmp_path / "a.csv"), *common,
    )  # fmt: skip
    assert code == 0, err
    code, _, err = _cli(
        "cosim", "--controller", str(python), "--csv", str(tmp_path / "b.csv"), *common,
    )  # fmt: skip
    assert code == 0, err
    a = np.genfromtxt(tmp_path / "a.csv", delimiter=",", names=True)
    b = np.genfromtxt(tmp_path / "b.csv", delimiter=",", names=True)
    np.testing.assert_allclose(a["y"], b["y"], rtol=0, atol=1e-12)
    scenario = tmp_path / "tuned_scenario.toml"
    scenario.write_text(
        f'[controller]\nfmu = "{native}"\nparameters_file = "tuned.toml"\n'
        f'[plant]\nfmu = "{hydraulic}"\n[reference]\nkind = "step"\nfinal = 1.0\n'
        "[run]\nstop_time = 0.2\n"
    )
    s = load_scenario(scenario)
    assert dict(s.controller.parameters) == read_parameter_file(path).values
    result = run_scenario(s, native, hydraulic)
    np.testing.assert_allclose(result["y"], a["y"], rtol=0, atol=1e-12)
    # the wrong structure is refused
    code, _, err = _cli("build", "--parameters", str(path), "-n", "2", "--output-dir", "x")
    assert code == 2 and "is for" in err


def test_parameters_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters\n")
    with pytest.raises(ValueError, match="is not a TOML file"):
        read_parameter_file(bad)
    bad.write_text("[other]\nx = 1\n")
    with pytest.raises(ValueError, match="unknown tables"):
        read_parameter_file(bad)
    bad.write_text('[parameters]\n"control.k" = [1, 2]\n')
    with pytest.raises(ValueError, match="must be a number, bool or string"):
        read_parameter_file(bad)
    bad.write_text('[structure]\nn = 9\n[parameters]\n"control.k" = 2.0\n')
    with pytest.raises(ValueError, match=r"\[structure\]"):
        read_parameter_file(bad)
    with pytest.raises(ValueError, match=r"missing\.toml does not exist"):
        read_parameter_file(tmp_path / "missing.toml")


#: The new plants of ``plant_models/c`` as ``examples/tune_study.py`` commissions them
#: (connections, limits, ``--y-step``) and what ``tune`` measured there: the relative
#: degree, ``B_n`` at its two operating points, the sine's frequency [rad/s] and its error
#: after the transient over its amplitude.
NEW_PLANTS = {
    "thermal_oven": (60.0, 2, (3.093e-6, 3.998e-6), 9.062e-4, 1.226e-3),
    "gravity_arm": (1.0, 3, (142.9, 161.6), 5.0, 4.922e-3),
    "conical_tank": (0.6, 2, (0.02262, 0.01687), 0.08936, 7.166e-3),
}


@pytest.mark.parametrize("name", list(NEW_PLANTS))
def test_commissioning_a_new_plant(name, tmp_path):
    """The oven (one-sided heater, starting at 20 degC, time constants of 35 and 450 s), the
    arm against gravity (n = 3, over most of its range), the conical tank (B_n falls 2.2
    times over the move): identified at two points of the move against their true
    linearisations, every experiment inside the input range, the check passed."""
    from plant_models.c_plants import EXAMPLE_PLANTS, build_example_plant, linearisation

    y_step, order, gains, omega, sine = NEW_PLANTS[name]
    spec = EXAMPLE_PLANTS[name]
    lo, hi = spec.u_limits
    request = TuneRequest(
        build_example_plant(name, tmp_path), output=spec.output, input=spec.input,
        u_min=lo, u_max=hi, y_step=y_step,
    )  # fmt: skip
    result = tune(request, work_dir=tmp_path)
    f = result.findings
    assert result.passed, result.report()
    assert f.order == order and f.restore == "instance"  # none has FMU state
    assert f.step_test is not None and f.step_test.settled
    assert lo <= f.input_span[0] and f.input_span[1] <= hi
    assert len(f.points) == 2
    for point, pinned in zip(f.points, gains, strict=True):
        assert point.input_gain == pytest.approx(pinned, rel=2e-3)
        truth = linearisation(name, point.output).input_gain
        assert point.input_gain == pytest.approx(truth, rel=0.25)  # measured: within 23 %
    assert f.points[0].output < f.y0 + 0.5 * y_step < f.points[1].output
    by = {c.name: c for c in result.checks}
    assert by["sine"].metrics["omega"] == pytest.approx(omega, rel=1e-3)
    assert by["sine"].metrics["tracking_ratio"] == pytest.approx(sine, rel=0.1)
    assert by["sine"].metrics["tracking_ratio"] <= 0.1  # the target, printed
    for c in result.checks:
        assert lo <= c.metrics["u_min"] and c.metrics["u_max"] <= hi
        if c.name != "sine":
            assert c.metrics["settled_ratio"] <= 0.01
    text = result.report()
    assert "experiments" in text and "s of plant time" in text and "spread" in text
    # the oven's sine is slowed by its input range, and the report says by how much
    slowed = "0.43 of the plant's time scale 0.002132 rad/s: the input range cannot drive it"
    assert (slowed in text) == (name == "thermal_oven")
    assert by["sine"].metrics["omega_target"] == pytest.approx(
        {"thermal_oven": 2.132e-3}.get(name, omega), rel=1e-3
    )


def test_the_move_derived_from_a_one_sided_plant(tmp_path):
    """The oven with no --y-step: its heater rests at u_min = 0 and its output at 20 degC;
    the move is derived from a step of 80 % of the heater's range (half the change it
    holds), printed, and the check passes; no input leaves [0, 2000]."""
    from plant_models.c_plants import build_example_plant

    plant = build_example_plant("thermal_oven", tmp_path)
    output = tmp_path / "oven.toml"
    code, out, err = _cli(
        "tune", "--plant", str(plant), "--feedback", "temperature->y", "--drive", "u->power",
        "--u-min", "0", "--u-max", "2000", "--output", str(output),
    )  # fmt: skip
    assert code == 0, err
    assert "the move, derived from the plant: 50.46" in out  # measured
    assert "u applied in [0, 1600]" in out and output.is_file()
    text = output.read_text()
    assert "y_step_derived = true" in text and "input_applied = [0.0, 1600.0" in text


@pytest.mark.slow  # a margins study, about 10 s
def test_margins_of_a_commissioned_plant(tmp_path):
    """``mtn-fmu margins --parameters``: the study of the plant the file was tuned for, with
    a controller of its n (2 here, built), two of its own constants varied, the cases scaled
    to its step and input range."""
    from plant_models.c_plants import build_example_plant

    plant = build_example_plant("pendulum_motor", tmp_path)
    result = tune(
        TuneRequest(plant, output="angle", input="voltage", u_min=-10, u_max=10, y_step=0.1)
    )
    assert result.passed and result.design.structure.n == 2
    path = write_tuned_parameters(result, tmp_path / "pendulum.toml")
    code, out, err = _cli(
        "margins", "--parameters", str(path), "--plant", str(plant), "--quick",
        "--vary", "k_t", "--vary", "R_m", "--runs", "1", "--workers", "1", "--no-progress",
        "--output-dir", str(tmp_path / "m"),
    )  # fmt: skip
    assert code in (0, 1), err  # 1: some run misses a target (the summary says which)
    assert "# Margins: pendulum.toml" in out
    runs = (tmp_path / "m" / "margins.csv").read_text()
    assert "k_t x0.5" in runs and "R_m x2" in runs and "theta0" not in runs
    assert "u in [-7.5, 7.5]" in runs  # the u limit case: the range narrowed by 12.5 %
    assert "noise std 1e-06" in runs  # 1e-5 of the step of 0.1
    # an unknown name, a file that is not tune's
    code, _, err = _cli(
        "margins", "--parameters", str(path), "--plant", str(plant), "--vary", "nope",
    )  # fmt: skip
    assert code == 2 and "not a real parameter" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[parameters]\n"control.k" = 2.0\n')
    code, _, err = _cli("margins", "--parameters", str(bad), "--plant", str(plant))
    assert code == 2 and "not a file of mtn-fmu tune" in err


def test_an_internal_failure_exits_1(hydraulic, tmp_path, monkeypatch):
    """An invalid value that the design rules made (not the user's input) exits 1 saying
    the design rules made it, not 2 with a parameter message as if the user had."""
    import mtn_fmu.commissioning.design as design_module

    # a rule that makes an observer bandwidth of 0: MTNParameters refuses it as it would the
    # user's value
    monkeypatch.setattr(design_module, "_observer_bandwidth", lambda findings, omega: 0.0)
    code, _, err = _cli(
        "tune", "--plant", str(hydraulic), "--u-min", "-5", "--u-max", "5", "--y-step", "1",
        "--output", str(tmp_path / "x.toml"),
    )  # fmt: skip
    assert code == 1 and "the design rules gave an invalid controller" in err
    assert "differentiator.bandwidth must be a finite number > 0, got 0.0" in err
    assert not (tmp_path / "x.toml").exists()


def test_the_cli_names_its_options_where_the_library_names_fields():
    """The library's messages name the request's fields; the CLI its options."""
    from mtn_fmu.cli.commands import _tune_flags

    assert _tune_flags("u_min must be below u_max, got 1, -1") == (
        "--u-min must be below --u-max, got 1, -1"
    )
    assert _tune_flags("ask for a smaller y_step or a shorter sample_time") == (
        "ask for a smaller --y-step or a shorter --sample-time"
    )
    assert _tune_flags("order must be an integer in 1..5") == "--order must be an integer in 1..5"
    assert _tune_flags("the relative order was found") == "the relative order was found"


# --------------------------------------------------------------------------------------
# FMI 3.0 plants (issue 20, item 4): the same experiments, findings, design and check


def _differences(a: object, b: object, rel: float, where: str = "") -> list[str]:
    """Where ``a`` and ``b`` differ: numbers (and arrays of them) by more than ``rel`` of
    their size, anything else at all; dataclasses, mappings and sequences item by item."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        a, b = dataclasses.asdict(a), dataclasses.asdict(b)  # type: ignore[arg-type]
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{where}: keys {sorted(map(str, a))} != {sorted(map(str, b))}"]
        return [d for k in a for d in _differences(a[k], b[k], rel, f"{where}.{k}")]
    if isinstance(a, np.ndarray) and a.dtype.names:
        if a.dtype.names != b.dtype.names:
            return [f"{where}: columns {a.dtype.names} != {b.dtype.names}"]
        return [d for n in a.dtype.names for d in _differences(a[n], b[n], rel, f"{where}[{n}]")]
    if isinstance(a, (np.ndarray, list, tuple)) and not isinstance(a, str):
        try:
            x, y = np.asarray(a), np.asarray(b)
        except ValueError:  # ragged: item by item
            x = y = np.asarray(None)
        if x.dtype.kind in "fciu" and y.dtype.kind in "fciu":
            if x.shape != y.shape:
                return [f"{where}: shapes {x.shape} != {y.shape}"]
            bad = np.flatnonzero(~np.isclose(x, y, rtol=rel, atol=0.0, equal_nan=True))
            if not len(bad):
                return []
            i = int(bad[0])
            return [
                f"{where}: {len(bad)} of {x.size} differ by more than rel {rel}, the first "
                f"[{i}]: {x.flat[i]!r} != {y.flat[i]!r}"
            ]
        if len(a) != len(b):
            return [f"{where}: lengths {len(a)} != {len(b)}"]
        return [
            d
            for i, (p, q) in enumerate(zip(a, b, strict=True))
            for d in _differences(p, q, rel, f"{where}[{i}]")
        ]
    if isinstance(a, (float, complex)) and not isinstance(a, bool):
        return (
            [] if a == pytest.approx(b, rel=rel, abs=0.0, nan_ok=True) else [f"{where}: {a} != {b}"]
        )
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


#: The agreement of the FMI 3.0 plant's figures with the FMI 2.0 plant's: the same C code on
#: the same machine (measured equal; not asserted bit for bit, the two FMI versions' calls
#: run through different loaders).
SAME = 1e-12


@pytest.fixture(scope="module")
def tuned3(native_fmus):
    """The FMI 3.0 hydraulic plant commissioned as :func:`tuned` commissions the FMI 2.0."""
    return tune(TuneRequest(native_fmus[("HydraulicServo", 3)], u_min=-5.0, u_max=5.0, y_step=1.0))


def test_an_fmi3_plant_gives_the_fmi2_plants_findings_and_design(tuned, tuned3):
    """The project's native hydraulic plant as FMI 3.0 (FMU state get/set: one instance):
    the same experiments, findings, design and check as the FMI 2.0 plant."""
    f2, f3 = tuned.findings, tuned3.findings
    assert f3.restore == "state" and f3.runs == f2.runs and f3.order == 3
    assert tuned3.passed and tuned3.attempts == tuned.attempts
    # every finding, the experiment's input and responses included
    assert _differences(f3, f2, SAME) == []
    assert f3.input_gain == pytest.approx(3154882.0, rel=1e-5)  # the FMI 2.0 plant's pin
    assert tuned3.design.structure == tuned.design.structure
    assert _differences(tuned3.design, tuned.design, SAME) == []
    assert _differences(tuned3.design.values(), tuned.design.values(), SAME) == []
    # the check: an FMI 2.0 controller with the FMI 3.0 plant, every run's figures and trace
    assert [c.name for c in tuned3.checks] == [c.name for c in tuned.checks]
    for c3, c2 in zip(tuned3.checks, tuned.checks, strict=True):
        assert (c3.passed, c3.failures, c3.stopped_at) == (c2.passed, c2.failures, c2.stopped_at)
        assert _differences(c3.metrics, c2.metrics, SAME) == [], c3.name
        assert _differences(c3.trace, c2.trace, SAME) == [], c3.name


@pytest.fixture(scope="module")
def c_plant3_fmu(tmp_path_factory):
    """The hand-written FMI 3.0 C plant (Reference-FMUs style, ServoPlantC's arithmetic, no
    FMU state), compiled once."""
    from fmus.build_c_plant3 import build_c_plant3_fmu

    return build_c_plant3_fmu(tmp_path_factory.mktemp("cplant3"))


def _read_toml(path) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    return tomllib.loads(path.read_text("utf-8"))


def test_an_fmi3_plant_without_fmu_state(c_plant_fmu, c_plant3_fmu, tmp_path):
    """A third-party-style FMI 3.0 plant that cannot get and set its state (a fresh instance
    each run), commissioned with ``mtn-fmu tune``: the file it writes holds the findings,
    design and check figures that ``tune`` gives for ServoPlantC, its FMI 2.0 twin."""
    request = TuneRequest(
        c_plant_fmu, output="piston_pos", input="valve_cmd", u_min=-5.0, u_max=5.0, y_step=1.0
    )
    two = tune(request)
    assert two.passed and two.findings.restore == "instance"
    output = tmp_path / "three.toml"
    code, out, err = _cli(
        "tune", "--plant", str(c_plant3_fmu), "--feedback", "piston_pos->y",
        "--drive", "u->valve_cmd", "--u-min", "-5", "--u-max", "5", "--y-step", "1",
        "--output", str(output),
    )  # fmt: skip
    assert code == 0, err
    assert "relative degree n = 3" in out and "passed in" in out
    three = _read_toml(output)
    expected = _read_toml(write_tuned_parameters(two, tmp_path / "two.toml"))
    assert three["tune"].pop("plant") == "ServoPlantC3.fmu"
    assert expected["tune"].pop("plant") == "ServoPlantC.fmu"
    for table in (three, expected):
        assert table["tune"].pop("wall_time") > 0
    assert three["tune"]["state_restore"] == "instance" and three["tune"]["passed"]
    assert _differences(three, expected, SAME) == []


def test_an_fmi3_plant_asking_to_terminate_ends_the_run(c_plant_fmu, c_plant3_fmu):
    """ServoPlantC3 asks to terminate once its output passes ``stop_position``: the run keeps
    what it recorded before (ServoPlantC's values), then NaN, and the next run starts
    afresh."""
    u = np.full(3000, 5.0)
    kwargs = {"output": "piston_pos", "input": "valve_cmd", "u_min": -5.0, "u_max": 5.0}
    with PlantRunner(TuneRequest(c_plant_fmu, **kwargs), 1e-4) as runner:
        full = runner.run(u)
    assert np.all(np.isfinite(full)) and full[-1] > 0.5
    stopping = TuneRequest(c_plant3_fmu, plant_parameters=(("stop_position", 0.5),), **kwargs)
    with PlantRunner(stopping, 1e-4) as runner:
        first, second = runner.run(u), runner.run(u)
        assert runner.restore == "instance" and runner.instances == 2
    kept = int(np.count_nonzero(np.isfinite(first)))
    assert np.all(np.isnan(first[kept:])) and kept < len(first)
    assert full[kept - 1] <= 0.5 < full[kept]  # the step that went beyond is not recorded
    assert _differences(first[:kept], full[:kept], SAME) == []
    assert _differences(second, first, 0.0) == []


#: Unusable input to ``PlantRunner`` (and ``tune``): the request, what the message says.
PLANT_ERRORS = {
    "unknown output": (
        {"output": "position"},
        "has no Real output 'position'; its outputs are: y, x[1], x[2], x[3]",
    ),
    "unknown input": ({"input": "y"}, "has no Real input 'y'; its inputs are: u"),
    "unknown parameter": ({"plant_parameters": (("mass", 1.0),)}, "has no parameter 'mass'"),
    "refused parameter": (
        {"plant_parameters": (("m", -1.0),)},
        "the plant FMU refuses to start: fmi2ExitInitializationMode failed with status 3 "
        "(error). ([ERROR] plant0: invalid parameters: m must be finite and > 0, got -1.0)",
    ),
    "wrong type": (
        {"plant_parameters": (("m", "heavy"),)},
        "m is of type Real, 'heavy' is not a Real value",
    ),
}


@pytest.mark.parametrize("case", list(PLANT_ERRORS))
def test_an_fmi3_plants_errors_are_the_fmi2_plants(native_fmus, case):
    """The FMI 3.0 plant's errors say what the FMI 2.0 plant's say, with FMI 3.0's names
    (the file, ``fmi3...``, ``Float64``): each error before any experiment, the FMU's own
    reason quoted."""
    kwargs, text = PLANT_ERRORS[case]
    messages = {}
    for version in (2, 3):
        request = TuneRequest(native_fmus[("HydraulicServo", version)], **kwargs)
        runner = None
        with pytest.raises(TuneInputError) as caught:
            with PlantRunner(request, 1e-4) as runner:
                identify(runner, request)
        assert runner is None or runner.samples == 0  # refused before any experiment ran
        messages[version] = str(caught.value)
    assert text in messages[2]
    fmi3 = (
        messages[2]
        .replace("native-fmi2", "native-fmi3")
        .replace("fmi2Exit", "fmi3Exit")
        .replace("type Real", "type Float64")
        .replace("a Real value", "a Float64 value")
    )
    assert messages[3] == fmi3


@pytest.mark.parametrize(("n", "w", "h"), [(3, 2000.0, 1e-4), (2, 250.0, 1e-3)])
def test_the_prefilters_sampling_bias(n, w, h):
    """What ``tune.prefilter_errors`` models, against the controller's own prefilter fed a
    sine (``w^m/(s + w)^m``, ``m = n + 1``, its input held over the sample): at the sample
    times its top state ``x_d^(n)`` is off its mean over the sample (``x_d^(n-1)``'s change
    over it, over ``h``, less the smooth ``h/2 x_d^(n+1)``) by ``-w^m h^2 x_d'/12``, measured
    within 2.6 % (n = 3, ``w h`` = 0.2) and 4.0 % (n = 2, ``w h`` = 0.25) of its amplitude;
    and ``prefilter_bandwidth`` is where the two modelled errors balance, m : 3 (the least
    of their sum ``C w^-3 + D w^m``)."""
    import math

    from mtn_fmu.commissioning.design import prefilter_bandwidth, prefilter_errors
    from mtn_fmu.controller import MTNController
    from mtn_fmu.parameters import ControllerStructure, MTNParameters

    omega, amplitude = 12.5 if n == 3 else 3.0, 0.4
    lam = (150.0**2, 300.0) if n == 3 else (150.0,)
    params = MTNParameters().replace(
        {"sample_time": h, "reference.bandwidth": w, "reference.order": n + 1,
         "control.Lambda": lam}
    )  # fmt: skip
    controller = MTNController(ControllerStructure(n=n, t=1), params)
    samples = round(3 * 2 * math.pi / omega / h)
    x_d = np.empty((samples, n + 1))
    for k in range(samples):
        controller.step(0.0, amplitude * math.sin(omega * k * h))
        x_d[k] = controller.outputs.x_d
    k0 = samples // 2
    t = h * np.arange(k0, samples - 1)
    mean_top = (x_d[k0 + 1 :, n - 1] - x_d[k0:-1, n - 1]) / h
    top_rate = amplitude * omega ** (n + 1) * np.real(1j ** (n + 1) * np.exp(1j * omega * t))
    smooth = 0.5 * h * top_rate
    bias = x_d[k0:-1, n] - mean_top + smooth
    model = -(w ** (n + 1)) * h * h / 12.0 * x_d[k0:-1, 1]
    assert np.max(np.abs(bias - model)) <= 0.06 * np.max(np.abs(model))
    # the design's bandwidth balances the lag and the bias at m : 3
    best = prefilter_bandwidth(n, 1e-4, 150.0, 50.0)
    lag, sampled = prefilter_errors(n, 1e-4, 150.0, 50.0, best)
    assert lag / sampled == pytest.approx((n + 1) / 3.0, rel=1e-9)
