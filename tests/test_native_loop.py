"""The native loop (``controller_fmu/native/host/cosim_loop.c``, :mod:`mtn_fmu.cosim.native_loop`)
against the Python loop of :func:`mtn_fmu.cosim.cosimulate`, and FMI 3.0 FMUs in both.

The two loops drive the same FMU binaries in one process with the same calls in the same
order, so every recorded column must agree bit for bit (compared as bytes, NaN included),
for each option of the loop: measurement noise (array and callable), delay,
quantisation, drive scale, several fed-back signals and recorded outputs, FMI 2.0, 3.0
and mixed, a third-party C plant, and runs an FMU stops (the same error, partial result
and log). The FMI 3.0 plant and controller are built from the same C sources with the
same flags as the FMI 2.0 ones, so on one machine they give the FMI 2.0 figures exactly.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from mtn_fmu import SineReference, StepReference
from mtn_fmu.cosim import CosimulationError, cosimulate
from mtn_fmu.cosim.native_loop import LoopUnavailableError, library_path

H = 1e-4
DIVERGING = {"control.k": 1000.0, "estimator.w_norm_max": 1e3}


@pytest.fixture(scope="module")
def fmus(native_fmus):
    """``{(role, FMI version): path}`` of the native controller and plant."""
    return {
        (role, v): native_fmus[(ident, v)]
        for role, ident in (("c", "MTNController"), ("p", "HydraulicServo"))
        for v in (2, 3)
    }


def _same(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype == b.dtype and len(a) == len(b)
    for name in a.dtype.names:
        assert a[name].tobytes() == b[name].tobytes(), name


def _both(controller, plant, *args, **kwargs):
    """Both loops on the same FMUs; asserts the results are identical."""
    py = cosimulate(controller, plant, *args, loop="python", **kwargs)
    nat = cosimulate(controller, plant, *args, loop="native", **kwargs)
    assert (py.loop, nat.loop) == ("python", "native")
    _same(py.data, nat.data)
    assert py.log == nat.log
    return py, nat


def _both_fail(controller, plant, *args, **kwargs):
    """Both loops stop; asserts the same message, partial result and log."""
    errors = []
    for loop in ("python", "native"):
        with pytest.raises(CosimulationError) as exc:
            cosimulate(controller, plant, *args, loop=loop, **kwargs)
        errors.append(exc.value)
    py, nat = errors
    assert str(py) == str(nat)
    assert py.log == nat.log
    assert py.partial is not None and nat.partial is not None
    _same(py.partial, nat.partial)
    return py


@pytest.mark.parametrize("versions", [(2, 2), (3, 3), (2, 3), (3, 2)])
def test_step_with_recorded_outputs_is_bit_equal(fmus, versions):
    c, p = fmus[("c", versions[0])], fmus[("p", versions[1])]
    py, _ = _both(
        c,
        p,
        StepReference(1.0),
        0.5,
        record_controller=("u", "nu", "inv_b_hat", "w_norm", "e", "x_d[2]"),
        record_plant=("x[2]", "x[3]"),
    )
    assert py.data.dtype.names == (
        "time", "y_ref", "y", "x[2]", "x[3]", "u", "nu", "inv_b_hat", "w_norm", "e", "x_d[2]"
    )  # fmt: skip
    assert len(py.data) == 5001
    assert 0.5 < py.data["y"][-1] < 1.5  # it tracks


def test_default_loop_is_native_for_native_fmus_and_python_for_python_fmus(fmus, built_fmus):
    nat = cosimulate(fmus[("c", 2)], fmus[("p", 2)], StepReference(1.0), 0.01)
    py = cosimulate(*built_fmus, StepReference(1.0), 0.01)
    assert (nat.loop, py.loop) == ("native", "python")
    with pytest.raises(LoopUnavailableError, match="PythonFMU"):
        cosimulate(*built_fmus, StepReference(1.0), 0.01, loop="native")
    with pytest.raises(ValueError, match="loop must be one of"):
        cosimulate(fmus[("c", 2)], fmus[("p", 2)], StepReference(1.0), 0.01, loop="C")


def test_noise_array_and_callable(fmus):
    rng = np.random.default_rng(7)
    noise = rng.normal(0.0, 1e-3, 5001)
    py, _ = _both(fmus[("c", 2)], fmus[("p", 2)], SineReference(), 0.5, measurement_noise=noise)
    _both(
        fmus[("c", 3)],
        fmus[("p", 3)],
        SineReference(),
        0.5,
        measurement_noise=lambda k, t: 1e-3 * math.sin(1e3 * t) + 1e-4 * (k % 3),
    )
    clean = cosimulate(fmus[("c", 2)], fmus[("p", 2)], SineReference(), 0.5)
    assert not np.array_equal(py.data["u"], clean.data["u"])  # the noise got in


@pytest.mark.parametrize("delay", [1, 3, 7000])
def test_measurement_delay(fmus, delay):
    py, _ = _both(fmus[("c", 2)], fmus[("p", 3)], StepReference(1.0), 0.5, measurement_delay=delay)
    if delay > 5000:  # longer than the run: the controller sees y(0) = 0 only, open loop
        assert py.data["y"][-1] > 10.0


@pytest.mark.parametrize("step", [2.0**-8, 1e-3, 0.01])
def test_quantisation(fmus, step):
    py, _ = _both(fmus[("c", 2)], fmus[("p", 2)], StepReference(1.0), 0.5, quantization=step)
    assert np.isfinite(py.data["u"]).all()


def test_noise_delay_and_quantisation_on_two_fed_back_signals(fmus):
    # x[2] goes to an input the controller reads but this structure does not use: both
    # fed-back values pass the sensor (noise, delay, rounding to the step)
    noise = np.random.default_rng(3).uniform(-2e-3, 2e-3, 5001)
    _both(
        fmus[("c", 3)],
        fmus[("p", 2)],
        StepReference(1.0),
        0.5,
        plant_to_controller={"y": "y", "x[2]": "y_ref_der[1]"},
        record_plant=("x[1]",),
        measurement_noise=noise,
        measurement_delay=2,
        quantization=1e-3,
    )


@pytest.mark.parametrize("scale", [0.5, 2.0, 0.9])
def test_drive_scale(fmus, scale):
    py, _ = _both(fmus[("c", 2)], fmus[("p", 2)], StepReference(1.0), 0.5, drive_scale=scale)
    nominal = cosimulate(fmus[("c", 2)], fmus[("p", 2)], StepReference(1.0), 0.5)
    assert not np.array_equal(py.data["y"], nominal.data["y"])


def test_third_party_c_plant_with_named_connections(fmus, c_plant_fmu):
    py, _ = _both(
        fmus[("c", 2)],
        c_plant_fmu,
        StepReference(1.0),
        0.05,
        plant_to_controller={"piston_pos": "y"},
        controller_to_plant={"u": "valve_cmd"},
        record_plant=("piston_vel", "force_term"),
    )
    # measured at 50 ms (as tests/test_cli.py): the C plant, RK4 sub-steps
    assert py.data["piston_pos"][-1] == pytest.approx(1.00078973, rel=1e-6)


@pytest.fixture(scope="module")
def c_plant3_fmu(tmp_path_factory):
    """The hand-written FMI 3.0 C plant (ServoPlantC's physics), compiled once."""
    from fmus.build_c_plant3 import build_c_plant3_fmu

    return build_c_plant3_fmu(tmp_path_factory.mktemp("cplant3"))


C_PLANT = {
    "plant_to_controller": {"piston_pos": "y"},
    "controller_to_plant": {"u": "valve_cmd"},
    "record_plant": ("piston_vel", "force_term"),
}


@pytest.mark.parametrize("version", [2, 3])
def test_third_party_fmi3_plant_gives_the_fmi2_plants_numbers(
    fmus, c_plant_fmu, c_plant3_fmu, version
):
    # a Reference-FMUs-style FMI 3.0 plant, not built by the project: both loops agree,
    # and with ServoPlantC's arithmetic it gives ServoPlantC's (FMI 2.0) numbers exactly
    noise = np.random.default_rng(1).normal(0.0, 1e-6, 2001)
    kwargs = {**C_PLANT, "measurement_noise": noise, "measurement_delay": 1}
    _, nat = _both(fmus[("c", version)], c_plant3_fmu, StepReference(1.0), 0.2, **kwargs)
    two = cosimulate(fmus[("c", version)], c_plant_fmu, StepReference(1.0), 0.2, **kwargs)
    _same(two.data, nat.data)


def test_an_fmi3_plant_asking_to_terminate_stops_both_loops(fmus, c_plant3_fmu):
    err = _both_fail(
        fmus[("c", 2)],
        c_plant3_fmu,
        StepReference(1.0),
        0.5,
        plant_parameters={"stop_position": 0.5},
        **C_PLANT,
    )
    assert "plant fmi3DoStep asked to terminate the simulation" in str(err)
    p = err.partial
    # the last row is the point whose plant step went beyond: its state before the step
    assert np.all(np.abs(p["piston_pos"]) <= 0.5) and p["piston_pos"][-1] > 0.49
    assert any("beyond stop_position" in m for m in err.log)


@pytest.mark.parametrize("version", [2, 3])
def test_a_diverging_controller_stops_both_loops_at_the_same_point(fmus, version):
    err = _both_fail(
        fmus[("c", version)],
        fmus[("p", 5 - version)],
        StepReference(1.0),
        2.0,
        controller_parameters=DIVERGING,
    )
    assert f"controller fmi{version}DoStep failed with status 2 (discard)" in str(err)
    assert "diverged" in str(err) and 10 < len(err.partial) < 20_001
    assert math.isnan(err.partial["u"][-1]) and np.isfinite(err.partial["y"][-1])


@pytest.mark.parametrize("version", [2, 3])
def test_a_plant_refusing_its_input_stops_both_loops(fmus, version):
    # u * 1e308 is not finite from the first step on: the plant discards that doStep
    err = _both_fail(
        fmus[("c", 2)], fmus[("p", version)], StepReference(1.0), 0.1, drive_scale=1e308
    )
    assert f"plant fmi{version}DoStep failed with status 2 (discard)" in str(err)
    assert len(err.partial) == 2


def test_a_non_finite_measurement_mid_run(fmus):
    noise = np.zeros(1001)
    noise[500] = math.nan
    err = _both_fail(
        fmus[("c", 3)], fmus[("p", 3)], StepReference(1.0), 0.1, measurement_noise=noise
    )
    assert "t = 0.05 s" in str(err) and "non-finite input" in str(err)
    assert len(err.partial) == 501
    # quantising an infinite value: the same exception as Python's round
    noise[500] = math.inf
    for loop in ("python", "native"):
        with pytest.raises(OverflowError, match="cannot convert float infinity"):
            cosimulate(
                fmus[("c", 2)],
                fmus[("p", 2)],
                StepReference(1.0),
                0.1,
                measurement_noise=noise,
                quantization=0.01,
                loop=loop,
            )


def test_long_run_over_several_chunks(fmus):
    # 3 s = 30 001 points: the library is called in chunks; the Python loop in one go
    _both(fmus[("c", 2)], fmus[("p", 2)], SineReference(), 3.0, measurement_delay=1)


def test_fmi3_gives_the_fmi2_figures(fmus):
    # the FMI 3.0 binaries are the FMI 2.0 ones' C sources with the same flags: on one
    # machine the same numbers
    base = cosimulate(fmus[("c", 2)], fmus[("p", 2)], SineReference(), 2.0)
    for versions in ((2, 3), (3, 3), (3, 2)):
        other = cosimulate(fmus[("c", versions[0])], fmus[("p", versions[1])], SineReference(), 2.0)
        _same(base.data, other.data)
    py3 = cosimulate(fmus[("c", 3)], fmus[("p", 3)], SineReference(), 2.0, loop="python")
    _same(base.data, py3.data)


def test_fmi3_parameters_and_errors(fmus):
    # a Float64 plant parameter, Int32, Boolean and Enumeration (by name) controller
    # parameters (FMI 3.0)
    kwargs = {
        "plant_parameters": {"m": 45.0},
        "controller_parameters": {
            "reference.order": 4,
            "differentiator.taylor": True,
            "estimator.law": "least_squares",
        },
    }
    two = _both(fmus[("c", 2)], fmus[("p", 2)], StepReference(1.0), 0.2, **kwargs)[0]
    three = _both(fmus[("c", 3)], fmus[("p", 3)], StepReference(1.0), 0.2, **kwargs)[0]
    _same(two.data, three.data)
    # an invalid plant parameter: refused at initialisation, as in FMI 2.0
    for version in (2, 3):
        with pytest.raises(FMICallException, match=f"fmi{version}ExitInitializationMode"):
            cosimulate(
                fmus[("c", version)],
                fmus[("p", version)],
                StepReference(1.0),
                0.2,
                plant_parameters={"m": -1.0},
            )


def test_library_compiled_once_into_the_cache(tmp_path, monkeypatch):
    # a fresh cache in a fresh process: compiled on first use, then taken from the cache
    code = (
        "import os, time\n"
        "from mtn_fmu.cosim.native_loop import library_path, load_library\n"
        "p = library_path(); m = os.stat(p).st_mtime_ns; load_library()\n"
        "assert library_path(build=False) == p and os.stat(p).st_mtime_ns == m\n"
        "print(p)\n"
    )
    env = {**os.environ, "MTN_FMU_CACHE": str(tmp_path / "cache")}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    path = Path(out.stdout.strip())
    assert path.parent == tmp_path / "cache" and path.is_file()
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no leftovers
    # a cache that cannot be made (under a file): the process compiles a copy of its own
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    env["MTN_FMU_CACHE"] = str(blocker / "cache")
    own = "from mtn_fmu.cosim.native_loop import load_library\nprint(load_library()._name)\n"
    out = subprocess.run(
        [sys.executable, "-c", own], env=env, capture_output=True, text=True, check=True
    )
    assert Path(out.stdout.strip()).name == path.name
    assert not Path(out.stdout.strip()).exists()  # removed at the process's exit
    monkeypatch.setenv("MTN_FMU_CACHE", str(tmp_path / "empty"))
    with pytest.raises(LoopUnavailableError, match="not compiled yet"):
        library_path(build=False)


# --------------------------------------------------------------------------------------
# the commands that run loops: sweep (local and Dask workers), margins, regress, cosim
# --------------------------------------------------------------------------------------

SWEEP = """
[scenario]
description = "native loop sweep"
[controller]
fmu = "{controller}"
record = ["u", "nu"]
[plant]
fmu = "{plant}"
[reference]
kind = "step"
final = 1.0
time = 0.0
[run]
stop_time = 0.05
step_size = 1e-4
[noise]
std = 1e-7
[measurement]
delay = 1
quantization = 1e-6
[thresholds]
RMSE = 1.0
[sweep]
kind = "monte_carlo"
runs = 6
seed = 5
[sweep.parameters]
"plant.m" = {{ relative = 0.2 }}
"controller.control.k" = {{ uniform = [1.8, 2.2] }}
"""


def _sweep_table(controller: Path, plant: Path, out: Path, **kwargs) -> bytes:
    from mtn_fmu.studies.scenario import load_scenario
    from mtn_fmu.studies.sweep import run_sweep

    study = out.with_suffix(".toml")
    study.write_text(
        SWEEP.format(controller=controller.as_posix(), plant=plant.as_posix()), "utf-8"
    )
    result = run_sweep(load_scenario(study), out, progress=False, **kwargs)
    assert result.complete and result.failed == 0 and result.new_runs == 6
    return (out / "results.csv").read_bytes()


def _loaded_loop_library() -> str:
    """In a Dask worker: the loop library this process loads (compiled into its cache if
    it is not there yet)."""
    import mtn_fmu.cosim.native_loop as native_loop

    return native_loop.load_library()._name


def test_sweep_native_loop_python_loop_fmi3_plant_and_dask_workers(fmus, tmp_path, monkeypatch):
    import mtn_fmu.cosim.runner as runner

    c2, p2, p3 = fmus[("c", 2)], fmus[("p", 2)], fmus[("p", 3)]
    table = _sweep_table(c2, p2, tmp_path / "native", workers=1)
    # the FMI 3.0 plant gives the FMI 2.0 plant's table
    assert _sweep_table(c2, p3, tmp_path / "fmi3", workers=1) == table
    # Dask workers, each with an empty cache of its own: they compile and load the loop
    distributed = pytest.importorskip("distributed")
    cache = tmp_path / "worker-cache"
    monkeypatch.setenv("MTN_FMU_CACHE", str(cache))
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        # the workers' own environment (a process pool of an earlier test may have been
        # started before the variable was set)
        env={"MTN_FMU_CACHE": str(cache)},
    )
    try:
        dask_table = _sweep_table(c2, p3, tmp_path / "dask", scheduler=cluster.scheduler_address)
        # each worker process loads the loop library itself, from its own cache
        with distributed.Client(cluster) as client:
            loaded = client.run(_loaded_loop_library)
    finally:
        cluster.close()
    assert dask_table == table
    assert len(loaded) == 2
    for worker, path in loaded.items():
        assert Path(path).parent == cache, (worker, path)
    # the Python loop (the native one made unavailable in this process): the same table
    monkeypatch.setattr(runner, "unavailable_reason", lambda: "switched off")
    assert cosimulate(c2, p2, StepReference(1.0), 0.001).loop == "python"
    assert _sweep_table(c2, p2, tmp_path / "python", workers=1) == table


def test_margins_with_the_fmi3_plant_gives_the_fmi2_figures(fmus):
    from mtn_fmu.studies.margins import MarginSpec, plant_constants, run_margins

    assert plant_constants(fmus[("p", 3)]) == plant_constants(fmus[("p", 2)])
    two = run_margins(fmus[("c", 2)], fmus[("p", 2)], spec=MarginSpec.quick(), workers=1)
    three = run_margins(fmus[("c", 3)], fmus[("p", 3)], spec=MarginSpec.quick(), workers=1)
    assert len(two.rows) == len(three.rows) == 52
    for a, b in zip(two.rows, three.rows, strict=True):
        assert (a.scenario, a.case, a.diverged, a.failures) == (
            b.scenario,
            b.case,
            b.diverged,
            b.failures,
        )
        assert a.metrics.keys() == b.metrics.keys()
        for name, value in a.metrics.items():
            other = b.metrics[name]
            assert value == other or (math.isnan(value) and math.isnan(other)), name
    assert two.summary == three.summary.replace("fmi3", "fmi2")


def test_regress_scenario_on_the_fmi3_plant(fmus, tmp_path):
    from mtn_fmu.studies.scenario import load_scenario, run_scenario

    path = tmp_path / "s.toml"
    text = SWEEP.split("[sweep]")[0].replace("{{", "{").replace("}}", "}")
    path.write_text(
        text.format(controller=fmus[("c", 2)].as_posix(), plant=fmus[("p", 3)].as_posix())
    )
    scenario = load_scenario(path)
    result = run_scenario(scenario, fmus[("c", 2)], fmus[("p", 3)])
    assert result.loop == "native"
    again = run_scenario(scenario, fmus[("c", 2)], fmus[("p", 2)])
    _same(result.data, again.data)


def test_cli_cosim_loop_option_and_fmi3_plant(fmus, built_fmus, tmp_path, capsys):
    from mtn_fmu.cli import main

    lines = {}
    for loop, plant in (("native", fmus[("p", 3)]), ("python", fmus[("p", 2)])):
        args = ["cosim", "--controller", str(fmus[("c", 2)]), "--plant", str(plant)]
        args += ["--stop-time", "0.2", "--csv", str(tmp_path / f"{loop}.csv"), "--plot", ""]
        assert main([*args, "--loop", loop]) == 0
        lines[loop] = capsys.readouterr().out.splitlines()[0]
    assert lines["native"] == lines["python"] and lines["native"].startswith("RMSE ")
    assert (tmp_path / "native.csv").read_bytes() == (tmp_path / "python.csv").read_bytes()
    args = ["cosim", "--controller", str(built_fmus[0]), "--plant", str(built_fmus[1])]
    assert main([*args, "--stop-time", "0.01", "--csv", "", "--plot", "", "--loop", "native"]) == 2
    assert "PythonFMU" in capsys.readouterr().err


def test_cli_margins_with_fmi3_fmus(fmus, tmp_path, capsys):
    from mtn_fmu.cli import main

    args = ["margins", "--quick", "--controller", str(fmus[("c", 3)])]
    args += ["--plant", str(fmus[("p", 3)]), "--output-dir", str(tmp_path), "--no-progress"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "52 runs" in out and "every run meets its targets" in out
    assert (tmp_path / "margins.csv").is_file()
