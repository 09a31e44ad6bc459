"""The figures (:mod:`mtn_fmu.plotting`): built without pyplot, so the caller's backend and
pyplot's figures are left alone; the run beside a zoom on its transient."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from mtn_fmu.plotting import SETTLING_BAND, signals_figure, transient_window
from plant_models import HydraulicServo


@pytest.fixture(scope="module")
def step_run():
    """The paper's step, 1 s: everything happens in the first 50 ms."""
    return simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), 1.0)


def test_a_notebook_keeps_its_backend_and_pyplot_its_figures(tmp_path):
    # a fresh interpreter whose backend is not Agg, with one pyplot figure open
    code = f"""
import matplotlib
matplotlib.use("svg")
import matplotlib.pyplot as plt
plt.figure()
from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from plant_models import HydraulicServo
run = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), 0.05)
before = matplotlib.get_backend()
fig = run.figure()
path = run.plot({str(tmp_path / "run.png")!r})
print(before, matplotlib.get_backend(), len(plt.get_fignums()), path.stat().st_size > 0)
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["svg", "svg", "1", "True"]


def test_the_core_draws_without_importing_pyplot():
    code = (
        "import sys\n"
        "from mtn_fmu import MTNController, StepReference, simulate_closed_loop\n"
        "from plant_models import HydraulicServo\n"
        "run = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), 0.01)\n"
        "run.figure()\n"
        "print('matplotlib.pyplot' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_figure_zooms_on_the_transient(step_run):
    fig = signals_figure(step_run.data, columns=["y", "u"])
    axes = fig.axes
    assert len(axes) == 6  # y, its error, u: each whole and zoomed
    whole, zoom = axes[0], axes[1]
    t = step_run.time
    error = step_run["y"] - step_run["y_ref"]
    start, end, settled = transient_window(t, error, SETTLING_BAND)
    assert whole.get_xlim()[1] >= 0.99 * t[-1]
    assert zoom.get_xlim()[1] <= 1.1 * end
    # the zoomed panel holds the samples of the transient and no later one
    drawn = zoom.lines[0].get_xdata()
    assert drawn[0] == start and drawn[-1] == t[t <= end][-1]
    # the step settles (within 2 % of its unit move) in a few tens of ms, as measured here
    assert settled is not None and 0.01 < settled < 0.05
    assert np.all(np.abs(error[t >= settled]) <= SETTLING_BAND)
    assert np.abs(error[t < settled][-1]) > SETTLING_BAND
    # the output is drawn against its reference in both panels
    assert [line.get_label() for line in whole.lines] == ["y", "y_ref"]


def test_transient_window_keeps_some_samples():
    t = np.linspace(0.0, 1.0, 1001)
    error = np.where(t < 0.001, 1.0, 0.0)  # one sample outside the band
    start, end, settled = transient_window(t, error, 0.02)
    assert (start, settled) == (0.0, 0.001) and end == pytest.approx(0.01)
