"""The paper's comparison through the FMUs, against the committed reference runs.

Runs ``examples/reproduce_paper.run`` once (six co-simulations of the full 10 s and 20 s,
in two processes), then checks its artefacts, compares every run with
``examples/reference/*.csv`` and pins what the comparison found.

Tolerance band: the runs are deterministic (the linear observer has no ``sign`` term), and
the Python core and the native C controller, two different implementations of the same
arithmetic, agree to 2.5e-14 in ``y``; what a different NumPy or BLAS build changes is of
that order. The band, 1e-9 in ``y`` and 1e-7 of ``inv_b_hat``, is far above that and far
below what a real change moves: ``control.k`` from 2 to 2.1 moves the decimated step ``y``
by 9.7e-3 in its first 0.1 s (``test_a_retuned_controller_leaves_the_band``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from examples import reproduce_paper, tune_paper
from mtn_fmu.paper import APPROXIMATORS, PAPER_TABLES, PAPER_TUNING, SCENARIOS, Tuning
from plant_models import HydraulicParameters

REFERENCE = Path(__file__).resolve().parent.parent / "examples" / "reference"
Y_BAND = 1e-9
INV_B_BAND = 1e-7


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    return reproduce_paper.run(tmp_path_factory.mktemp("paper"), workers=2)


def _reference(scenario: str, approximator: str) -> np.ndarray:
    return np.genfromtxt(REFERENCE / f"{scenario}_{approximator}.csv", delimiter=",", names=True)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("approximator", list(APPROXIMATORS))
def test_runs_match_the_reference(reproduction, scenario, approximator):
    fresh = reproduction.runs[scenario, approximator].data[:: reproduce_paper.DECIMATION]
    ref = _reference(scenario, approximator)
    assert len(fresh) == len(ref)
    np.testing.assert_allclose(fresh["time"], ref["time"], atol=1e-12)
    assert np.abs(fresh["y"] - ref["y"]).max() <= Y_BAND
    true = 1.0 / HydraulicParameters().f23
    np.testing.assert_allclose(fresh["inv_b_hat"], ref["inv_b_hat"], rtol=0, atol=INV_B_BAND * true)


def test_a_retuned_controller_leaves_the_band(tmp_path):
    """The band is tight enough to see a retune: the MTN's step with control.k = 2.1, for
    the first 0.1 s, leaves it at once (measured: 9.7e-3 in y)."""
    mtn = PAPER_TUNING["mtn"]
    retuned = Tuning(mtn.structure, (*mtn.changes, ("control.k", 2.1)))
    result = reproduce_paper.run(
        tmp_path,
        ("mtn",),
        stop_times={"step": 0.1, "tracking": 0.0001},
        setups={"mtn": retuned},
        workers=1,
    )
    fresh = result.runs["step", "mtn"].data[:: reproduce_paper.DECIMATION]
    ref = _reference("step", "mtn")[: len(fresh)]
    gap = np.abs(fresh["y"] - ref["y"]).max()
    assert gap > 1000 * Y_BAND
    assert gap == pytest.approx(9.7188e-3, rel=1e-4)


@pytest.mark.slow
def test_tables_and_figures_are_written(reproduction):
    files = reproduction.files
    for name in ("table1.csv", "table1.md", "table2.csv", "table2.md"):
        assert files[name].stat().st_size > 0
    for name in ("figure3", "figure4", "inv_b_hat"):
        assert files[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = files["table1.md"].read_text()
    assert "| MTN | 0.038511 | 0.002382 | 0.23825 | 0.03360 |" in table


@pytest.mark.slow
def test_fmu_runs_reproduce_the_tuning_search(reproduction):
    """The search ran the pure-Python loop; the FMUs give the same metrics, which pins the
    tables' figures (the search's table keeps six significant digits)."""
    chosen = tune_paper.best(tune_paper.read_table(REFERENCE / "tuning.csv"))
    for a, point in chosen.items():
        for scenario, expected in point.metrics.items():
            m = reproduction.metrics[scenario][a]
            np.testing.assert_allclose((m.rmse, m.mae, m.mape), expected, rtol=1e-5)


@pytest.mark.slow
def test_ranking_by_the_rule(reproduction):
    """What docs/paper.md reports: with the rule's picks, the BPNN has the lowest RMSE in both
    scenarios, then the RBF, then the MTN (whose identifying point has the slower prefilter)."""
    for scenario in SCENARIOS:
        rmse = {a: m.rmse for a, m in reproduction.metrics[scenario].items()}
        assert sorted(rmse, key=rmse.get) == ["bpnn", "rbf", "mtn"], (scenario, rmse)


@pytest.mark.slow
def test_against_the_papers_tables(reproduction):
    """The paper's printed figures, a separate check from the measured ones: from the
    comparison's starting point every method's MAE and MAPE are far below the paper's, the
    BPNN's and the RBF's step RMSE below theirs, and the MTN's RMSE above its own (0.0385
    against 0.0336 on the step, 0.0273 against 0.01997 on tracking)."""
    for scenario, methods in PAPER_TABLES.items():
        for a, (_rmse, mae, mape) in methods.items():
            m = reproduction.metrics[scenario][a]
            assert m.mae < mae / 10 and m.mape < mape / 2, (scenario, a)
    step = reproduction.metrics["step"]
    assert step["bpnn"].rmse < PAPER_TABLES["step"]["bpnn"][0]
    assert step["rbf"].rmse < PAPER_TABLES["step"]["rbf"][0]
    for scenario in SCENARIOS:
        assert reproduction.metrics[scenario]["mtn"].rmse > PAPER_TABLES[scenario]["mtn"][0]


@pytest.mark.slow
def test_which_methods_identify_the_inverse_gain(reproduction):
    true = 1.0 / HydraulicParameters().f23
    final = {a: reproduction.runs["tracking", a]["inv_b_hat"][-1] / true for a in APPROXIMATORS}
    measured = {"mtn": 0.96619, "bpnn": 1.02734, "rbf": 0.590478}
    for a, ratio in measured.items():
        assert final[a] == pytest.approx(ratio, rel=1e-5), a
