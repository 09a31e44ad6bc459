"""The equal-effort tuning of the comparison: the grid, the score, the committed choices."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from examples import tune_paper
from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.paper import (
    APPROXIMATORS,
    CHOSEN_POINTS,
    COMPARISON_SETTINGS,
    PAPER_TABLES,
    PAPER_TUNING,
    TUNING_GRID,
    Tuning,
    TuningGrid,
    comparison_score,
    identifies,
    selection_key,
)
from mtn_fmu.parameters import ControllerStructure, MTNParameters

TABLE = Path(__file__).resolve().parent.parent / "examples" / "reference" / "tuning.csv"


def test_every_method_gets_the_same_search():
    counts = {a: TUNING_GRID.count(a) for a in APPROXIMATORS}
    assert set(counts.values()) == {12}
    shared = len(COMPARISON_SETTINGS), len(COMPARISON_SETTINGS) + len(TUNING_GRID.shared)
    mtn_shared = [c[slice(*shared)] for _, c in TUNING_GRID.points("mtn")]
    for a in APPROXIMATORS:
        points = list(TUNING_GRID.points(a))
        assert len(points) == 12
        assert {s.approximator for s, _ in points} == {a}
        # the same starting point and the same shared settings for every method
        assert all(c[: len(COMPARISON_SETTINGS)] == COMPARISON_SETTINGS for _, c in points)
        assert [c[slice(*shared)] for _, c in points] == mtn_shared


def test_the_search_moves_each_methods_own_hyperparameters():
    own = {a: TUNING_GRID.own_axes(a) for a in APPROXIMATORS}
    assert own == {
        "mtn": ("t",),
        "bpnn": (
            "hidden",
            "approximator.bp_rate",
            "approximator.bp_init",
            "approximator.bp_seed",
        ),
        "rbf": ("centres", "approximator.rbf_width", "approximator.rbf_span"),
    }
    for a, names in own.items():
        defaults = TUNING_GRID.own_values(ControllerStructure(approximator=a), ())
        values = [TUNING_GRID.own_values(s, c) for s, c in TUNING_GRID.points(a)]
        assert values[0] == defaults  # the first point is the method's default
        for name in names:  # and every own hyperparameter is moved
            assert any(v[name] != defaults[name] for v in values), (a, name)
    with pytest.raises(ValueError, match="as many own points"):
        TuningGrid(shared=(), own={"mtn": ((),), "rbf": ((), (("centres", 2),))})


def test_committed_table_covers_the_whole_grid():
    points = tune_paper.read_table(TABLE)
    expected = [(s, c) for a in APPROXIMATORS for s, c in TUNING_GRID.points(a)]
    assert sorted((p.structure.approximator, repr(p.structure), p.changes) for p in points) == (
        sorted((s.approximator, repr(s), c) for s, c in expected)
    )
    assert {p.status for p in points} <= {"ok", "diverged", "invalid"}


def test_committed_choices_are_the_choices_of_the_committed_table():
    chosen = tune_paper.best(tune_paper.read_table(TABLE))
    assert set(chosen) == set(APPROXIMATORS)
    for a, point in chosen.items():
        assert Tuning(point.structure, point.changes) == PAPER_TUNING[a], a


def test_what_the_committed_search_found():
    """The search's findings, as docs/paper.md states them (the table keeps six digits)."""
    points = tune_paper.read_table(TABLE)
    assert {p.status for p in points} == {"ok"}  # all 36 converge
    assert all(p.delay_robust for p in points)  # and survive one sample of delay
    grid = {a: list(TUNING_GRID.points(a)) for a in APPROXIMATORS}

    def index(p: tune_paper.TuningPoint) -> int:
        return grid[p.structure.approximator].index((p.structure, p.changes))

    identifying = sorted(
        (p.structure.approximator, index(p)) for p in points if identifies(p.inv_b_ratio)
    )
    assert identifying == [("bpnn", 11), ("mtn", 0)]
    chosen = tune_paper.best(points)
    assert {a: index(p) for a, p in chosen.items()} == CHOSEN_POINTS
    measured = {"mtn": (0.248697, 0.96619), "bpnn": (0.23728, 1.02734), "rbf": (0.257499, 0.590478)}
    for a, (score, ratio) in measured.items():
        assert chosen[a].score == pytest.approx(score, rel=1e-6)
        assert chosen[a].inv_b_ratio == pytest.approx(ratio, rel=1e-6)
    # the RBF, which identifies nowhere, gets its best score
    rbf = [p for p in points if p.structure.approximator == "rbf"]
    assert chosen["rbf"].score == min(p.score for p in rbf)
    # the identification criterion bites: the MTN's best score (0.217902, grid point 2)
    # ends at 0.918 of 1/B_n and is not chosen
    mtn_best = min((p for p in points if p.structure.approximator == "mtn"), key=lambda p: p.score)
    assert index(mtn_best) == 2 and mtn_best.score == pytest.approx(0.217902, rel=1e-6)
    assert not identifies(mtn_best.inv_b_ratio)


def test_findings_print_the_readmes_statements():
    lines = "\n".join(tune_paper.findings(tune_paper.read_table(TABLE)))
    for text in (
        "best score MTN: 0.21790; step RMSE 0.0356",
        "best score BPNN controller: 0.22769 (+4.5 % against the MTN's)",
        "best score RBF controller: 0.25750 (+18.2 % against the MTN's)",
        "MTN t = 1: 0.918 to 0.966 over the 4 shared settings",
        "bp_init = 1, bp_seed = 1: 0.687 to 1.064",
        "rbf_span = 1.5: 1.094 to 1.308 over the 4 shared settings; closest to 1: 1.094",
    ):
        assert text in lines, text


def test_selection_key_orders_robustness_then_identification_then_score():
    keys = [
        selection_key(True, 1.0, 0.20),  # robust, identifies
        selection_key(True, 0.5, 0.10),  # robust
        selection_key(False, 1.0, 0.01),  # identifies, not robust
        selection_key(False, 0.5, 0.001),
    ]
    assert keys == sorted(keys)
    assert selection_key(True, 1.0, 0.1) < selection_key(True, 1.0, 0.2)


def test_score_is_one_at_the_papers_mtn_figures():
    paper = {s: TrackingMetrics(*PAPER_TABLES[s]["mtn"]) for s in ("step", "tracking")}
    assert comparison_score(paper) == pytest.approx(1.0, rel=1e-15)
    halved = {s: TrackingMetrics(m.rmse / 2, m.mae / 2, m.mape / 2) for s, m in paper.items()}
    assert comparison_score(halved) == pytest.approx(0.5, rel=1e-15)
    # a geometric mean: one metric 64 times worse doubles the score
    one_bad = dict(
        paper, step=TrackingMetrics(paper["step"].rmse * 64, *PAPER_TABLES["step"]["mtn"][1:])
    )
    assert comparison_score(one_bad) == pytest.approx(2.0, rel=1e-14)


def test_identification_is_the_five_percent_band():
    assert identifies(1.0) and identifies(0.9501) and identifies(1.0499)
    assert not identifies(0.9499) and not identifies(1.0501)
    assert not identifies(math.nan) and not identifies(-1.0)


def test_tuning_is_validated_on_construction():
    with pytest.raises(ValueError, match=r"estimator\.gain"):
        Tuning(ControllerStructure(), (("estimator.gain", -1.0),))
    with pytest.raises(ValueError, match=r"unknown parameter 'estimator\.speed'"):
        Tuning(ControllerStructure(), (("estimator.speed", 1.0),))
    tuning = PAPER_TUNING["mtn"]
    params = tuning.parameters()
    assert params.estimator.a_over_b_init == (0.0, 0.0, 0.0)
    assert params == MTNParameters().replace(tuning.values)


@pytest.mark.slow
def test_search_runs_and_round_trips_through_the_table(tmp_path):
    """The whole MTN grid, shortened to 20 ms per scenario, in this process."""
    points = tune_paper.search(["mtn"], workers=1, stop_times={"step": 0.02, "tracking": 0.02})
    assert len(points) == 12
    assert {p.status for p in points} == {"ok"}
    assert {p.delay_robust for p in points} == {True}
    for p in points:
        assert set(p.metrics) == {"step", "tracking"}
        assert all(math.isfinite(v) and v > 0 for m in p.metrics.values() for v in m)
        assert math.isfinite(p.score)
    path = tune_paper.write_table(tmp_path / "t.csv", points)
    back = tune_paper.read_table(path)
    assert [(p.structure, p.changes, p.status, p.delay_robust) for p in back] == [
        (p.structure, p.changes, p.status, p.delay_robust) for p in points
    ]
    for a, b in zip(back, points, strict=True):
        assert a.score == pytest.approx(b.score, rel=1e-5)
    # the table names each point by its own and shared values: a row off the grid is refused
    row = points[0].row() | {"t": "9"}
    with pytest.raises(ValueError, match="no point of the grid"):
        tune_paper.point_from_row(row)
