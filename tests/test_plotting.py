"""The figures (:mod:`mtn_fmu.plotting`): built without pyplot, so the caller's backend and
pyplot's figures are left alone; the run beside a zoom on its transient."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mtn_fmu import MTNController, StepReference, simulate_closed_loop
from mtn_fmu.plotting import TRANSIENT_FRACTION, signals_figure, transient_end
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
    assert len(axes) == 4  # two signals, each whole and zoomed
    whole, zoom = axes[0], axes[1]
    t = step_run.time
    assert whole.get_xlim()[1] >= 0.99 * t[-1]
    assert zoom.get_xlim()[1] <= 1.1 * transient_end(t)
    # the zoomed panel holds the samples of the first 2 % and no later one
    drawn = zoom.lines[-1].get_xdata()
    assert drawn[-1] == t[t <= transient_end(t)][-1]
    assert np.isclose(transient_end(t), t[0] + TRANSIENT_FRACTION * (t[-1] - t[0]))
    # the output is drawn against its reference in both panels
    assert [line.get_label() for line in whole.lines] == ["y_ref", "y"]


def test_transient_end_keeps_two_samples():
    assert transient_end(np.array([0.0, 1.0, 2.0])) == 2.0  # at least two steps shown
    assert transient_end(np.linspace(0.0, 10.0, 10001)) == pytest.approx(0.2)
