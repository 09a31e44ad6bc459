"""``mtn-fmu sweep``: expansion, identical tables serially / in 2 processes / on Dask,
resume after an interruption, failed runs recorded; and the runner's measurement noise.

The study of these tests: 8 Monte Carlo runs of 0.05 s (plant constants within +-20 %,
measurement noise with a seed per run) over the CI unit-step scenario.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import pytest

from mtn_fmu import StepReference
from mtn_fmu.cli import main
from mtn_fmu.cosim import cosimulate
from mtn_fmu.studies import runs as runs_module
from mtn_fmu.studies.scenario import ScenarioError, load_scenario
from mtn_fmu.studies.sweep import SweepError, apply_run, expand_runs, run_sweep

ROOT = Path(__file__).resolve().parents[1]
CI_STEP = ROOT / "scenarios" / "ci" / "paper_step_ci.toml"

STUDY = f"""extends = "{CI_STEP.as_posix()}"
[run]
stop_time = 0.05
[noise]
std = 1e-7
[thresholds]
RMSE = 1.0
MAE = 1.0
MAPE = 100.0
final_error = 1.0
[sweep]
kind = "monte_carlo"
runs = 8
seed = 11
[sweep.parameters]
"plant.m" = {{ relative = 0.2 }}
"plant.k_s" = {{ relative = 0.2 }}
"controller.control.k" = {{ uniform = [1.8, 2.2] }}
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("study") / "study.toml"
    path.write_text(STUDY, "utf-8")
    return path


@pytest.fixture(scope="module")
def serial_table(study, tmp_path_factory) -> bytes:
    """The reference table: the study run in this process."""
    out = tmp_path_factory.mktemp("serial")
    result = run_sweep(load_scenario(study), out, workers=1, progress=False)
    assert result.complete and result.failed == 0 and result.new_runs == 8
    return (out / "results.csv").read_bytes()


def _rows(table: bytes) -> list[dict[str, str]]:
    return list(csv.DictReader(table.decode().splitlines()))


# --------------------------------------------------------------------------------------
# measurement noise in the runner


def test_measurement_noise_keyword(built_fmus):
    controller, plant = built_fmus
    args = (controller, plant, StepReference(), 0.02)
    plain = cosimulate(*args)
    zero = cosimulate(*args, measurement_noise=lambda k, t: 0.0)
    for name in plain.data.dtype.names:  # adding 0.0 changes nothing: bit for bit
        assert np.array_equal(plain[name], zero[name]), name
    calls: list[tuple[int, float]] = []
    noise = np.random.default_rng(5).normal(0.0, 1e-6, 201)

    def measured(k: int, t: float) -> float:
        calls.append((k, t))
        return noise[k]

    noisy = cosimulate(*args, measurement_noise=measured)
    assert [k for k, _ in calls] == list(range(201))
    np.testing.assert_array_equal([t for _, t in calls], plain.time)
    assert noisy["y"][0] == plain["y"][0]  # the recorded output is the true one
    assert not np.array_equal(noisy["u"], plain["u"])  # the controller saw the noise
    again = cosimulate(*args, measurement_noise=lambda k, t: noise[k])
    assert np.array_equal(again["u"], noisy["u"])


# --------------------------------------------------------------------------------------
# expansion


def test_grid_and_monte_carlo_expansion(study, tmp_path):
    scenario = load_scenario(study)
    nominal = {"plant.m": 38.0, "plant.k_s": 1.425e4, "controller.control.k": 2.0}
    runs = expand_runs(scenario, nominal)
    assert runs == expand_runs(scenario, nominal)  # one seed, one draw
    assert [r.index for r in runs] == list(range(8))
    for r in runs:
        v = dict(r.values)
        assert 38.0 * 0.8 <= v["plant.m"] <= 38.0 * 1.2
        assert 1.8 <= v["controller.control.k"] <= 2.2
        assert isinstance(v["noise.seed"], int)  # noise on: a seed per run
    assert len({dict(r.values)["noise.seed"] for r in runs}) == 8
    applied = apply_run(scenario, runs[0])
    assert applied.plant.parameter_dict()["m"] == dict(runs[0].values)["plant.m"]
    assert applied.noise.seed == dict(runs[0].values)["noise.seed"]

    grid = tmp_path / "grid.toml"
    grid.write_text(
        f'extends = "{CI_STEP.as_posix()}"\n[sweep]\nkind = "grid"\n[sweep.parameters]\n'
        '"controller.control.k" = [1.5, 2.5]\n"plant.m" = [30.0, 38.0, 46.0]\n'
        '"noise.std" = [0.0]\n'
    )
    cells = [dict(r.values) for r in expand_runs(load_scenario(grid), {})]
    assert len(cells) == 6
    assert cells[0] == {"controller.control.k": 1.5, "plant.m": 30.0, "noise.std": 0.0}
    assert cells[1]["plant.m"] == 38.0 and cells[3]["controller.control.k"] == 2.5


# --------------------------------------------------------------------------------------
# execution: identical everywhere


def test_two_local_workers_give_the_serial_table(study, serial_table, tmp_path):
    result = run_sweep(load_scenario(study), tmp_path, workers=2, progress=False)
    assert result.complete and result.new_runs == 8
    assert (tmp_path / "results.csv").read_bytes() == serial_table
    workers = {
        line.split('"worker": "')[1].split('"')[0]
        for line in (tmp_path / "runs.jsonl").read_text().splitlines()
    }
    assert len(workers) == 2  # two processes did the work
    for name in ("summary.md", "metrics.png", "worst.png", "parameters.png"):
        assert (tmp_path / name).is_file(), name


def test_dask_local_cluster_gives_the_serial_table(study, serial_table, tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        result = run_sweep(
            load_scenario(study), tmp_path, scheduler=cluster.scheduler_address, progress=False
        )
    finally:
        cluster.close()
    assert result.complete and result.new_runs == 8
    assert (tmp_path / "results.csv").read_bytes() == serial_table


def test_interrupted_sweep_resumes_to_the_same_table(study, serial_table, tmp_path, capsys):
    args = ["sweep", str(study), "--output-dir", str(tmp_path), "--no-progress"]
    assert main([*args, "--workers", "2", "--max-runs", "3"]) == 3  # incomplete: not 0
    out = capsys.readouterr()
    assert "3 of 8 runs done, incomplete" in out.out
    assert "incomplete, 5 run(s) to go (exit 3); run the same command again" in out.err
    assert len(_rows((tmp_path / "results.csv").read_bytes())) == 3
    # a run cut short while its line was being written is redone, not misread
    with (tmp_path / "runs.jsonl").open("a") as f:
        f.write('{"index": 5, "status": "ok", "metr')
    assert main([*args, "--workers", "1"]) == 0
    out = capsys.readouterr()
    assert "8 of 8 runs done, complete" in out.out and "5 run(s) now" in out.out
    assert (tmp_path / "results.csv").read_bytes() == serial_table
    assert main([*args, "--workers", "1"]) == 0  # nothing left: nothing redone
    assert "0 run(s) now" in capsys.readouterr().out


_REAL_EXECUTE = runs_module.execute_run


def _crash_on_run_2(task):
    """A worker that dies on run 2, as a crash in an FMU's binary would make it."""
    if task.run.index == 2:
        os._exit(3)
    return _REAL_EXECUTE(task)


def test_dead_worker_fails_only_its_run(tmp_path, monkeypatch):
    path = tmp_path / "grid.toml"
    path.write_text(
        f'extends = "{CI_STEP.as_posix()}"\n[run]\nstop_time = 0.01\n'
        '[sweep]\nkind = "grid"\n[sweep.parameters]\n"plant.m" = [36.0, 37.0, 38.0, 39.0, 40.0]\n'
    )
    monkeypatch.setattr(runs_module, "execute_run", _crash_on_run_2)
    result = run_sweep(load_scenario(path), tmp_path / "o", workers=2, progress=False)
    assert [r["status"] for r in result.rows] == ["ok", "ok", "crashed", "ok", "ok"]
    assert result.rows[2]["message"].startswith(
        "the worker process died during this run (it exited with status 3)"
    )


def test_unreachable_scheduler_is_unusable_input(study, tmp_path):
    dask = pytest.importorskip("dask")
    with (
        dask.config.set({"distributed.comm.timeouts.connect": "1s"}),
        pytest.raises(SweepError, match="cannot reach the Dask scheduler"),
    ):
        run_sweep(load_scenario(study), tmp_path, scheduler="tcp://127.0.0.1:9", progress=False)


def test_output_of_another_sweep_is_refused(study, tmp_path, capsys):
    scenario = load_scenario(study)
    run_sweep(scenario, tmp_path, workers=1, max_runs=1, progress=False)
    other = scenario.with_changes(stop_time=0.03)
    with pytest.raises(SweepError, match="another sweep"):
        run_sweep(other, tmp_path, workers=1, max_runs=1, progress=False)
    result = run_sweep(other, tmp_path, workers=1, max_runs=1, progress=False, overwrite=True)
    assert result.done == 1


def test_failing_run_is_recorded_not_fatal(tmp_path, capsys):
    path = tmp_path / "grid.toml"
    path.write_text(
        f'extends = "{CI_STEP.as_posix()}"\n[run]\nstop_time = 0.02\n'
        '[sweep]\nkind = "grid"\n[sweep.parameters]\n'
        '"controller.filter.theta" = [0.005, -1.0, 0.006]\n'
    )
    code = main(["sweep", str(path), "--output-dir", str(tmp_path / "o"), "--workers", "2"])
    assert code == 1
    rows = _rows((tmp_path / "o" / "results.csv").read_bytes())
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "filter.theta" in rows[1]["message"] and rows[1]["stopped_at"] == "0.0"
    assert rows[1]["RMSE"] == "nan"
    assert "3 of 3 runs done, complete: 1 failed" in capsys.readouterr().out


def test_unusable_sweeps_exit_2(tmp_path, capsys):
    code = main(["sweep", str(CI_STEP), "--output-dir", str(tmp_path)])
    assert code == 2 and "no [sweep] table" in capsys.readouterr().err
    path = tmp_path / "bad.toml"
    path.write_text(
        f'extends = "{CI_STEP.as_posix()}"\n[sweep]\nkind = "grid"\n'
        '[sweep.parameters]\n"plant.mass" = [1.0]\n'
    )
    code = main(["sweep", str(path), "--output-dir", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and 'sweep.parameters."plant.mass"' in err and "no parameter 'mass'" in err
    path.write_text(
        f'extends = "{CI_STEP.as_posix()}"\n[sweep]\nkind = "monte_carlo"\nruns = 0\n'
        '[sweep.parameters]\n"plant.m" = { relative = 0.2 }\n'
    )
    with pytest.raises(ScenarioError, match=r"sweep\.runs: must be an integer >= 1"):
        load_scenario(path)


def test_robustness_example_runs_and_refuses_unknown_approximators(tmp_path, capsys):
    from examples import robustness_study

    short = ["--runs", "2", "--stop-time", "0.02", "--workers", "1", "--output-dir", str(tmp_path)]
    # an unknown name is refused before anything runs, on the command line and in the API
    with pytest.raises(SystemExit) as exc:
        robustness_study.main(["--approximators", "mtn", "no-such-approximator", *short])
    assert exc.value.code == 2
    assert "invalid choice: 'no-such-approximator'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="approximator"):
        robustness_study.run(["mtn", "no-such-approximator"], output_dir=tmp_path, runs=2)
    assert not (tmp_path / "mtn").exists()
    results = robustness_study.main(["--approximators", "mtn", *short])
    assert set(results) == {"mtn"} and results["mtn"].done == 2
    assert (tmp_path / "mtn" / "results.csv").is_file()


@pytest.mark.parametrize(
    "name, figures",
    [
        # 40 of 40 runs within the thresholds; the smallest and the largest RMSE
        ("plant_robustness", {0: 0.0260050777405969, 18: 0.0304601038843655}),
        # 12 of 12; the smallest and the largest RMSE, and the nominal loop (k = 2, m = 38)
        ("gain_grid", {0: 0.05948055340483308, 2: 0.06185723288749716, 4: 0.060625463948487925}),
    ],
)
def test_shipped_sweeps_figures(name, figures, built_fmus, native_fmus):
    """``scenarios/README.md``'s sweep figures (``mtn-fmu sweep scenarios/sweeps/NAME.toml``,
    its ``summary.md``): the runs of the extreme RMSEs again, on the native FMUs (10 times
    faster; 3e-14 in y from the Python FMUs the sweep runs), relative 1e-6."""
    from mtn_fmu.studies.scenario import run_scenario
    from mtn_fmu.studies.sweep import nominal_values

    scenario = load_scenario(ROOT / "scenarios" / "sweeps" / f"{name}.toml")
    runs = expand_runs(scenario, nominal_values(scenario, *built_fmus))
    controller, plant = native_fmus[("MTNController", 2)], native_fmus[("HydraulicServo", 2)]
    for index, rmse in figures.items():
        result = run_scenario(apply_run(scenario, runs[index]), controller, plant)
        assert result.metrics().rmse == pytest.approx(rmse, rel=1e-6), (name, index)
