"""Model Exchange plants in every tool (issue 28): ``cosim``, ``tune``, ``margins
--parameters``, ``sweep`` and ``regress`` take an ME-only plant FMU (FMI 2.0 and 3.0), say
which interface ran, and give what the same model's co-simulation interface gives.

The fixtures are the StopMass plant (a mass on a spring through an actuator lag against a hard
stop; ``tests/fmus/stop_mass``, FMI 2.0, and ``tests/fmus/stop_mass3``, FMI 3.0), each with
both interfaces over one set of equations, or with model exchange alone. Measured (AMD EPYC,
the default tolerance 1e-10):

* FMI 3.0 open loop, 5 N against the stop for 1 s (impacts, then contact): the position of
  ME and CS within 6.1e-8 m (the FMI 2.0 twin's figure in ``tests/test_model_exchange.py``);
* FMI 3.0 closed loop (the native controller, ``x -> y``, a step to 0.05, 1 s of 1 ms steps):
  x within 6.4e-10 m, u within 2.4e-8 (its peak 2.2), with the FMI 2.0 and 3.0 controller;
* ``tune`` on StopMass with ``x_stop = 100`` (the stop out of reach: a linear third-order
  plant): the same findings and design through ME (44 s) as through CS (4.8 s).

The limits below are ten times the measured spreads or more.
"""

from __future__ import annotations

import csv
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mtn_fmu.cli import main

H = 1e-3

pytestmark = pytest.mark.cosim


@pytest.fixture(scope="module")
def plants(tmp_path_factory) -> dict[tuple[int, str], Path]:
    """``{(FMI version, "both" | "me"): path}``: StopMass with both interfaces and ME alone."""
    from fmus.build_stop_mass import build_stop_mass3_fmu, build_stop_mass_fmu

    folder = tmp_path_factory.mktemp("stop_mass_tools")
    return {
        (2, "both"): build_stop_mass_fmu(folder),
        (2, "me"): build_stop_mass_fmu(folder, me_only=True),
        (3, "both"): build_stop_mass3_fmu(folder),
        (3, "me"): build_stop_mass3_fmu(folder, me_only=True),
    }


def _open_loop(path: Path, interface: str | None, u: float, stop_time: float) -> np.ndarray:
    """(x, contact) after each step of ``u`` held, through the project's loader."""
    from mtn_fmu.cosim.loader import extract_fmu, initialize

    fmu = extract_fmu(path, interface)
    log: list[str] = []
    instance = fmu.instantiate("plant", log)
    try:
        loaded = fmu.loaded(instance)
        assert loaded.interface == (interface or "me")
        initialize(loaded, {})
        vr = {name: ref for name, (ref, _) in fmu.refs.items()}
        out = []
        for k in range(round(stop_time / H)):
            instance.setFloat64([vr["u"]], [u])
            instance.doStep(k * H, H)
            out.append(instance.getFloat64([vr["x"], vr["contact"]]))
        instance.terminate()
    finally:
        instance.freeInstance()
        fmu.remove()
    return np.array(out)


def test_the_fmi3_plant_is_valid_and_offers_what_its_builder_says(plants):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for which in ("both", "me"):
        assert validate_fmu(str(plants[(3, which)])) == [], which
    both = read_model_description(str(plants[(3, "both")]))
    me = read_model_description(str(plants[(3, "me")]))
    assert both.fmiVersion == "3.0" and both.coSimulation and both.modelExchange
    assert me.coSimulation is None and me.modelExchange.modelIdentifier == "StopMass3"
    assert (me.numberOfContinuousStates, me.numberOfEventIndicators) == (3, 1)


def test_fmi3_me_and_cs_of_one_model_agree_through_impacts_and_contact(plants):
    me = _open_loop(plants[(3, "me")], None, 5.0, 1.0)  # its only interface
    cs = _open_loop(plants[(3, "both")], "cs", 5.0, 1.0)
    assert me[-1, 1] == 1.0 and cs[-1, 1] == 1.0  # at rest against the stop
    assert me[:, 0].max() <= 0.1 + 1e-9
    assert np.abs(me[:, 0] - cs[:, 0]).max() < 1e-6  # measured 6.1e-8


def _closed_loop(controller, plant, interface=None, stop_time=1.0, **extra):
    from mtn_fmu import StepReference
    from mtn_fmu.cosim import cosimulate

    return cosimulate(
        controller, plant, StepReference(0.05), stop_time, H,
        plant_to_controller={"x": "y"}, controller_to_plant={"u": "u"},
        controller_parameters={"sample_time": H}, plant_interface=interface, **extra,
    )  # fmt: skip


@pytest.mark.parametrize("controller_version", [2, 3])
def test_an_fmi3_me_only_plant_closes_the_loop_like_its_cs_twin(
    native_fmus, plants, controller_version
):
    controller = native_fmus[("MTNController", controller_version)]
    me = _closed_loop(controller, plants[(3, "me")])
    cs = _closed_loop(controller, plants[(3, "both")])  # both: co-simulation unless asked
    from mtn_fmu.cosim.native_me import unavailable_reason

    # the native loop steps ME plants where SUNDIALS is installed, else the Python loop
    expected_loop = "python" if unavailable_reason() else "native"
    assert (me.plant_interface, me.loop, cs.plant_interface) == ("me", expected_loop, "cs")
    assert np.abs(me.data["x"] - cs.data["x"]).max() < 1e-8  # measured 6.4e-10
    assert np.abs(me.data["u"] - cs.data["u"]).max() < 1e-6  # measured 2.4e-8 (peak 2.2)


def test_the_me_tolerance_reaches_cvode(native_fmus, plants):
    from mtn_fmu.cosim.model_exchange import ModelExchangeSettings

    controller = native_fmus[("MTNController", 3)]
    fine = _closed_loop(controller, plants[(3, "me")], stop_time=0.3)
    cs = _closed_loop(controller, plants[(3, "both")], stop_time=0.3)
    coarse = _closed_loop(
        controller,
        plants[(3, "me")],
        stop_time=0.3,
        plant_me_settings=ModelExchangeSettings(relative_tolerance=1e-4),
    )
    err_fine = np.abs(fine.data["x"] - cs.data["x"]).max()
    err_coarse = np.abs(coarse.data["x"] - cs.data["x"]).max()
    assert err_coarse > 10 * err_fine  # the setting changed the integration


def _cosim(controller: Path, plant: Path, tmp_path: Path, *extra: str) -> list[str]:
    return [
        "cosim", "--controller", str(controller), "--plant", str(plant), "--feedback", "x->y",
        "--drive", "u->u", "--stop-time", "0.1", "--step-size", "1e-3", "--set-controller",
        "sample_time=1e-3", "--step-value", "0.05", "--csv", str(tmp_path / "r.csv"),
        "--plot", "", *extra,
    ]  # fmt: skip


def test_cosim_says_the_plant_ran_through_model_exchange_with_its_tolerance(
    native_fmus, plants, tmp_path, capsys
):
    controller = native_fmus[("MTNController", 3)]
    code = main(_cosim(controller, plants[(3, "me")], tmp_path, "--me-tolerance", "1e-8"))
    out = capsys.readouterr()
    assert code == 0, out.err
    assert (
        f"plant: {plants[(3, 'me')]}, through model exchange (CVODE BDF, relative tolerance "
        "1e-08)" in out.out.splitlines()
    )
    both = plants[(3, "both")]
    code = main(_cosim(controller, both, tmp_path, "--plant-interface", "me"))
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "through model exchange (CVODE BDF, relative tolerance 1e-10)" in out.out


def test_a_tolerance_that_would_change_nothing_is_refused(native_fmus, plants, tmp_path, capsys):
    from mtn_fmu.cosim import FmuLoadError
    from mtn_fmu.cosim.model_exchange import ModelExchangeSettings

    controller = native_fmus[("MTNController", 3)]
    # a plant with both interfaces runs as co-simulation: --me-tolerance would do nothing
    code = main(_cosim(controller, plants[(3, "both")], tmp_path, "--me-tolerance", "1e-8"))
    err = capsys.readouterr().err
    assert code == 2
    assert "--me-tolerance is for a model-exchange plant; StopMass3.fmu runs through" in err
    assert "--plant-interface me" in err
    code = main(_cosim(controller, plants[(3, "me")], tmp_path, "--me-tolerance", "0.5"))
    assert code == 2 and "--me-tolerance must be below 1e-2" in capsys.readouterr().err
    assert not (tmp_path / "r.csv").exists()  # refused before any run
    with pytest.raises(FmuLoadError, match="a model-exchange tolerance does not apply"):
        _closed_loop(
            controller, plants[(2, "both")], "cs", 0.01, plant_me_settings=ModelExchangeSettings()
        )


def test_tune_and_margins_refuse_the_tolerance_and_interface_alike(native_fmus, plants, capsys):
    from mtn_fmu.commissioning import TuneInputError, TuneRequest

    both = plants[(2, "both")]
    code = main([
        "tune", "--plant", str(both), "--feedback", "x->y", "--u-min", "-1", "--u-max", "1",
        "--me-tolerance", "1e-8", "--output", "unused.toml",
    ])  # fmt: skip
    assert code == 2
    assert "--me-tolerance is for a model-exchange plant" in capsys.readouterr().err
    code = main([
        "margins", "--controller", str(native_fmus[("MTNController", 2)]), "--plant",
        str(plants[(2, "me")]), "--plant-interface", "cs", "--quick", "--no-progress",
    ])  # fmt: skip
    assert code == 2
    assert "StopMassME.fmu has no co-simulation interface" in capsys.readouterr().err
    with pytest.raises(TuneInputError, match=r"plant_interface must be one of cs, me \(did you"):
        TuneRequest(both, plant_interface="mee")
    with pytest.raises(TuneInputError, match="me_tolerance must be below 1e-2"):
        TuneRequest(both, me_tolerance=0.1)


def test_an_ssp_of_an_me_only_plant_is_refused_before_the_run(
    native_fmus, plants, tmp_path, capsys
):
    from mtn_fmu.cosim.ssp import write_ssp
    from mtn_fmu.errors import InputError

    controller = native_fmus[("MTNController", 2)]
    ssp = tmp_path / "loop.ssp"
    code = main(_cosim(controller, plants[(2, "me")], tmp_path, "--ssp", str(ssp)))
    err = capsys.readouterr().err
    assert code == 2
    assert "no SSP of StopMassME.fmu: it has model exchange only" in err
    assert "step co-simulation FMUs only" in err
    assert not ssp.exists() and not (tmp_path / "r.csv").exists()
    with pytest.raises(InputError, match="model exchange only"):
        write_ssp(ssp, controller, plants[(3, "me")])
    # both interfaces: written, and said that its masters run the co-simulation one
    code = main(
        _cosim(controller, plants[(2, "both")], tmp_path, "--plant-interface", "me", "--ssp",
               str(ssp))
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0 and ssp.is_file()
    assert f"ssp: {ssp} (its masters run the plant through co-simulation)" in out


# -- scenario files: sweep and regress ------------------------------------------------------


def _scenario(
    path: Path,
    controller: Path,
    plant: Path,
    run: str = "",
    extra: str = "",
    stop_time: float = 0.3,
) -> Path:
    path.write_text(
        textwrap.dedent(
            f"""\
            [controller]
            fmu = "{controller}"
            record = ["u"]

            [controller.parameters]
            sample_time = {H}

            [plant]
            fmu = "{plant}"

            [connections]
            plant_to_controller = {{ x = "y" }}
            controller_to_plant = {{ u = "u" }}

            [reference]
            kind = "step"
            final = 0.05

            [run]
            stop_time = {stop_time}
            step_size = {H}
            """
        )
        + run
        + "\n"
        + extra,
        "utf-8",
    )
    return path


def test_scenario_files_validate_the_plant_interface_keys(native_fmus, plants, tmp_path):
    from mtn_fmu.studies.scenario import ScenarioError, load_scenario

    controller, plant = native_fmus[("MTNController", 2)], plants[(2, "me")]
    cases = [
        ('plant_interface = "mee"', "run.plant_interface: must be one of 'cs', 'me' (did you "
         "mean 'me'?)"),
        ("plant_interfaces = 'me'", "run.plant_interfaces: unknown key (did you mean "
         "'plant_interface'?)"),
        ('plant_interface = "cs"\nme_tolerance = 1e-8', "run.me_tolerance: applies to a "
         "model-exchange plant, and plant_interface is 'cs'"),
        ("me_tolerance = 0.5", "run.me_tolerance: must be below 1e-2"),
        ("me_tolerance = -1e-8", "run.me_tolerance"),
    ]  # fmt: skip
    for i, (run, message) in enumerate(cases):
        path = _scenario(tmp_path / f"bad{i}.toml", controller, plant, run)
        with pytest.raises(ScenarioError, match=re.escape(message)):
            load_scenario(path)
    good = load_scenario(
        _scenario(tmp_path / "good.toml", controller, plant, 'plant_interface = "me"\n'
                  "me_tolerance = 1e-9")
    )  # fmt: skip
    assert good.run.plant_interface == "me"
    assert good.run.me_settings.relative_tolerance == 1e-9
    # a tolerance for a plant that runs through co-simulation: refused with the key's name
    both = _scenario(tmp_path / "both.toml", controller, plants[(2, "both")], "me_tolerance = 1e-9")
    code = main(["regress", str(both), "--report-dir", str(tmp_path / "rep")])
    assert code == 2


def _read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_a_sweep_of_an_fmi3_me_only_plant_matches_its_cs_twin(
    native_fmus, plants, tmp_path, capsys
):
    controller = native_fmus[("MTNController", 3)]
    sweep = '[sweep]\nkind = "grid"\n\n[sweep.parameters]\n"plant.k" = [8.0, 12.0]\n'
    rows = {}
    for which, run in (("me", 'plant_interface = "me"'), ("both", 'plant_interface = "cs"')):
        path = _scenario(
            tmp_path / f"sweep_{which}.toml", controller, plants[(3, which)], run, sweep
        )
        out_dir = tmp_path / f"out_{which}"
        code = main(
            ["sweep", str(path), "--output-dir", str(out_dir), "--workers", "1", "--no-progress"]
        )
        out = capsys.readouterr()
        assert code == 0, out.err
        ran = "model exchange (CVODE BDF" if which == "me" else "co-simulation"
        assert f"plant: through {ran}" in out.out
        assert f"the plant through {ran}" in (out_dir / "summary.md").read_text("utf-8")
        rows[which] = _read_rows(out_dir / "results.csv")
    assert [r["status"] for r in rows["me"]] == ["ok", "ok"]
    for me, cs in zip(rows["me"], rows["both"], strict=True):
        assert float(me["RMSE"]) == pytest.approx(float(cs["RMSE"]), rel=1e-6, abs=1e-9)
    assert float(rows["me"][0]["RMSE"]) != float(rows["me"][1]["RMSE"])  # k changed the run


def test_regress_runs_me_only_plants_of_both_fmi_versions(native_fmus, plants, tmp_path, capsys):
    # measured over 0.3 s: RMSE 0.047910, final error 0.043096 (the package defaults, designed
    # for the hydraulic servo, on StopMass: still rising); the thresholds hold them with 1 %
    thresholds = "[thresholds]\nRMSE = 0.0484\nfinal_error = 0.0436\n"
    folder = tmp_path / "scenarios"
    folder.mkdir()
    for version in (2, 3):
        _scenario(
            folder / f"me{version}.toml",
            native_fmus[("MTNController", version)],
            plants[(version, "me")],
            extra=thresholds,
        )
    _scenario(folder / "cs3.toml", native_fmus[("MTNController", 3)], plants[(3, "both")],
              extra=thresholds)  # fmt: skip
    report = tmp_path / "report"
    code = main(["regress", str(folder), "--report-dir", str(report)])
    out = capsys.readouterr()
    assert code == 0, out.err + out.out
    lines = out.out.splitlines()
    for version in (2, 3):
        assert any(
            re.fullmatch(rf"PASSED me{version} \(\d+\.\d s; plant through model exchange\)", line)
            for line in lines
        ), lines
    assert any(re.fullmatch(r"PASSED cs3 \(\d+\.\d s\)", line) for line in lines), lines
    summary = (report / "summary.md").read_text("utf-8")
    assert "me3.toml`; plant through model exchange (CVODE BDF, relative tolerance 1e-10)" in (
        summary
    )
    assert "cs3.toml`; plant through co-simulation" in summary
    table = {
        cells[1].strip("` "): cells[4].strip()
        for line in summary.splitlines()
        if line.startswith("| `")
        for cells in [line.split("|")]
    }
    assert table["me3"] == table["cs3"] == table["me2"]  # the RMSE to 5 digits


# -- tune and margins --parameters (long: CVODE restarts at every step of every run) ---------


@pytest.fixture(scope="module")
def tuned(plants, tmp_path_factory):
    """``tune`` of FMI 2.0 StopMass with the stop out of reach, through CS and ME (ME-only)."""
    from mtn_fmu.commissioning import TuneRequest, tune

    def request(which):
        return TuneRequest(
            plants[(2, which)], output="x", input="u", u_min=-20.0, u_max=20.0, y_step=0.1,
            plant_parameters=(("x_stop", 100.0),),
        )  # fmt: skip

    return tune(request("both")), tune(request("me"))


@pytest.mark.slow  # the CS and the ME tune: about 60 s
def test_tune_commissions_an_me_only_plant_as_its_cs_twin(tuned):
    cs, me = tuned
    assert cs.passed and me.passed
    assert me.findings.order == cs.findings.order == 3
    assert me.findings.input_gain == pytest.approx(cs.findings.input_gain, rel=1e-6)
    assert me.design.bandwidth == pytest.approx(cs.design.bandwidth, rel=1e-9)
    for a, b in zip(me.checks, cs.checks, strict=True):
        assert a.name == b.name and a.passed == b.passed
        assert a.metrics["rmse"] == pytest.approx(b.metrics["rmse"], rel=1e-4)
    assert "plant: StopMassME.fmu through model exchange (CVODE BDF" in me.report()
    assert "plant: StopMass.fmu through co-simulation" in cs.report()


@pytest.mark.slow  # tune through ME of the FMI 3.0 plant: about 30 s
def test_tune_cli_takes_the_me_interface_of_an_fmi3_plant(plants, tmp_path, capsys):
    from mtn_fmu.parameter_file import read_parameter_file

    output = tmp_path / "tuned.toml"
    code = main([
        "tune", "--plant", str(plants[(3, "both")]), "--feedback", "x->y", "--drive", "u->u",
        "--u-min", "-20", "--u-max", "20", "--y-step", "0.1", "--set-plant", "x_stop=100",
        "--plant-interface", "me", "--me-tolerance", "1e-9", "--output", str(output),
    ])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    assert (
        "plant: StopMass3.fmu through model exchange (CVODE BDF, relative tolerance 1e-09)"
        in out.out
    )
    assert read_parameter_file(output).record["plant_interface"] == "me"


@pytest.mark.slow  # two quick margins studies: about 130 s on 2 shared cores
def test_margins_of_a_tuned_me_only_plant_match_its_cs_twin(tuned, plants, tmp_path, capsys):
    from mtn_fmu.commissioning import write_tuned_parameters

    cs, _ = tuned
    values = write_tuned_parameters(cs, tmp_path / "tuned.toml")
    results = {}
    for which in ("both", "me"):
        out_dir = tmp_path / which
        code = main([
            "margins", "--parameters", str(values), "--plant", str(plants[(2, which)]),
            "--set-plant", "x_stop=100", "--quick", "--vary", "k", "--runs", "1",
            "--workers", "2", "--output-dir", str(out_dir), "--no-progress",
        ])  # fmt: skip
        out = capsys.readouterr()
        assert code in (0, 1), out.err
        results[which] = (code, _read_rows(out_dir / "margins.csv"), out.out)
    (code_cs, rows_cs, _), (code_me, rows_me, text_me) = results["both"], results["me"]
    assert "(the plant through model exchange (CVODE BDF" in text_me
    assert code_me == code_cs
    assert len(rows_me) == len(rows_cs) > 10
    for a, b in zip(rows_me, rows_cs, strict=True):
        assert (a["case"], a["scenario"], a["passed"]) == (b["case"], b["scenario"], b["passed"])
        assert float(a["RMSE"]) == pytest.approx(float(b["RMSE"]), rel=1e-4, abs=1e-9)
