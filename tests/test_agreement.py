"""The cross-implementation tolerances: each stands on its measured spread with a margin."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from agreement import SPREAD_LOG_ENV, TOLERANCES, assert_agrees, deviation


@pytest.mark.parametrize("quantity", list(TOLERANCES))
def test_each_tolerance_is_100_times_its_measured_spread(quantity):
    tolerance = TOLERANCES[quantity]
    # a measured worst case, not a guess: a spread of exactly 0 (the same bits under every
    # variant) must say where it was measured
    assert tolerance.measured > 0.0 or "measured 0 under" in tolerance.what, quantity
    assert tolerance.margin >= 100.0, (quantity, tolerance.margin)
    # and far below a real change: one part in a million of control.k moves u by ~1e-6
    assert tolerance.limit <= 1e-6 or quantity == "expm_badly_scaled"


def test_deviation_is_relative_to_the_peak_or_the_scale():
    assert deviation([1.0, 2.0], [1.0, 2.5]) == pytest.approx(0.2, rel=1e-15)
    assert deviation([1.0, 2.0], [1.0, 2.5], scale=0.5) == pytest.approx(1.0, rel=1e-15)
    assert deviation([0.0, 0.0], [0.0, 0.0]) == 0.0
    assert deviation([1e-3], [0.0]) == 1e-3  # a zero peak: absolute
    assert deviation([math.nan], [math.nan]) == 0.0  # the same non-finite values
    assert deviation([math.inf], [1.0]) == math.inf
    with pytest.raises(AssertionError, match="shapes differ"):
        deviation([1.0], [1.0, 2.0])


def test_assert_agrees_fails_above_the_limit_and_says_why():
    limit = TOLERANCES["plant"].limit
    assert assert_agrees("plant", [1.0 + 0.5 * limit], [1.0]) == pytest.approx(0.5 * limit)
    with pytest.raises(AssertionError, match=r"plant x: deviation .* above the tolerance"):
        assert_agrees("plant", np.array([1.0 + 2 * limit]), np.array([1.0]), label="x")


def test_measurements_are_logged_for_the_spread_script(tmp_path, monkeypatch):
    log = tmp_path / "spread.jsonl"
    monkeypatch.setenv(SPREAD_LOG_ENV, str(log))
    assert_agrees("observer", [1.0, 2.0], [1.0, 2.0], label="z")
    (record,) = [json.loads(line) for line in log.read_text().splitlines()]
    assert record["quantity"] == "observer" and record["label"] == "z"
    assert record["deviation"] == 0.0
    assert record["test"].endswith("test_measurements_are_logged_for_the_spread_script")
