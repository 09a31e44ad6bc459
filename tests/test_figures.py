"""The figures an engineer reads at a glance, and the Markdown tables that never break.

Each figure is built on the Agg canvas and read back from its artists (titles, axis
labels with their units, the lines and markers drawn, their colours), not from pixels.
Each generated Markdown table is split into cells and every row counted against its header.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from mtn_fmu.plotting import (
    SETTLING_BAND,
    ZOOM_MARGIN,
    case_colours,
    plain_log_ticks,
    settling_time,
    signals_figure,
    subplots,
    transient_window,
)

ROOT = Path(__file__).resolve().parent.parent


def _signals(kind: str = "step", tau: float = 0.3, stop: float = 10.0, h: float = 1e-3):
    """A first-order response to a unit step (settling into 2 % at ``tau ln 50``), or a
    sine tracked with a small lag; with ``u`` and an estimate."""
    t = h * np.arange(round(stop / h) + 1)
    if kind == "step":
        r = np.ones_like(t)
        y = 1.0 - np.exp(-t / tau)
    else:
        r = 1.0 + 0.1 * np.sin(t)
        y = r - 1e-3 * np.cos(t) - np.exp(-t / tau)
    u = np.exp(-t / tau) / tau
    data = np.zeros(len(t), dtype=[(n, float) for n in ("time", "y_ref", "y", "u", "nu")])
    data["time"], data["y_ref"], data["y"], data["u"], data["nu"] = t, r, y, u, -u
    return data


def _texts(fig) -> list[str]:
    FigureCanvasAgg(fig).draw()
    return [t.get_text() for ax in fig.axes for t in ax.get_yticklabels() + ax.get_xticklabels()]


def _line(ax, label: str):
    (line,) = [ln for ln in ax.lines if ln.get_label() == label]
    return line


# -- the co-simulation figure -------------------------------------------------------------


@pytest.mark.core
def test_the_run_figure_says_what_ran_in_its_units_with_error_and_limits():
    data = _signals()
    fig = signals_figure(
        data,
        title="Ctrl.fmu on Plant.fmu (native loop): step 0 -> 1 at 0 s",
        units={"y": "m", "u": "V"},
        limits={"u": (-0.5, 4.0)},
    )
    FigureCanvasAgg(fig).draw()
    title = fig.get_suptitle()
    assert "Ctrl.fmu on Plant.fmu (native loop)" in title
    rmse = float(np.sqrt(np.mean((data["y"] - data["y_ref"]) ** 2)))
    assert f"RMSE {rmse:.4g} m" in title and "MAE" in title and "settled within 2%" in title
    labels = [ax.get_ylabel() for ax in fig.axes]
    # rows: y against y_ref, the error, u, then nu; whole run and zoom each
    assert labels == [
        "y [m]", "y [m]", "|y - y_ref| [m]", "y - y_ref [m]", "u [V]", "u [V]", "nu", "nu",
    ]  # fmt: skip
    whole_y, _, whole_e, zoom_e, whole_u, *_ = fig.axes
    y, ref = _line(whole_y, "y"), _line(whole_y, "y_ref")
    assert ref.get_linestyle() == "--" and ref.get_zorder() > y.get_zorder()  # on top
    assert whole_e.get_yscale() == "log" and zoom_e.get_yscale() == "linear"
    band = SETTLING_BAND * 1.0  # the excursion is the output's 0 -> 1
    assert _line(whole_e, f"settling band ({SETTLING_BAND:.0%})").get_ydata()[0] == pytest.approx(
        band
    )
    assert [ln.get_ydata()[0] for ln in whole_u.lines if "limit" in ln.get_label()] == [-0.5, 4.0]
    # an infinite bound is not drawn
    fig = signals_figure(data, units={"y": "m"}, limits={"u": (float("-inf"), 1.0)})
    assert [ln.get_label() for ln in fig.axes[4].lines] == ["u", "u upper limit"]


@pytest.mark.core
def test_the_zoom_spans_the_transient_not_a_fixed_share_of_the_run():
    """A slow rise (the motor link's: 2 % of 10 s stopped mid-rise) is zoomed to its
    settling time and beyond; a fast one to a few ms."""
    tau = 0.3
    data = _signals(tau=tau)
    t, e = data["time"], data["y"] - data["y_ref"]
    settled = settling_time(t, e, SETTLING_BAND)
    assert settled == pytest.approx(tau * np.log(1 / SETTLING_BAND), abs=2e-3)  # 1.17 s
    start, end, at = transient_window(t, e, SETTLING_BAND)
    assert start == 0.0 and at == settled
    assert end == pytest.approx(settled * (1 + ZOOM_MARGIN), abs=2e-3)
    fig = signals_figure(data)
    zoom = fig.axes[1]
    drawn = _line(zoom, "y").get_xdata()
    assert drawn[0] == 0.0 and drawn[-1] == pytest.approx(end, abs=1e-3) and end > 0.2
    assert _line(zoom, "y").get_ydata()[-1] > 1 - SETTLING_BAND  # the rise is complete
    fast = _signals(tau=0.005)
    _, end_fast, _ = transient_window(fast["time"], fast["y"] - fast["y_ref"], SETTLING_BAND)
    assert 0.019 < end_fast < 0.04
    # a run that never settles is shown whole
    never = np.full_like(t, 0.5)
    assert settling_time(t, never, SETTLING_BAND) is None
    assert transient_window(t, never, SETTLING_BAND) == (0.0, t[-1], None)


@pytest.mark.core
def test_on_a_sine_the_reference_is_drawn_on_top_of_the_output():
    fig = signals_figure(_signals("sine", stop=20.0), units={"y": "m"})
    for ax in fig.axes[:2]:
        y, ref = _line(ax, "y"), _line(ax, "y_ref")
        assert ref.get_zorder() > y.get_zorder() and ref.get_linestyle() == "--"
    assert fig.axes[0].get_ylabel() == "y [m]"


@pytest.mark.core
def test_the_core_result_figure_passes_title_units_and_limits():
    from mtn_fmu import MTNController, StepReference, simulate_closed_loop
    from plant_models import HydraulicServo

    run = simulate_closed_loop(MTNController(), HydraulicServo(), StepReference(1.0), 0.05)
    fig = run.figure(["y", "u"], title="core loop", units={"y": "m"}, limits={"u": (-5.0, 5.0)})
    assert fig.get_suptitle().startswith("core loop\nRMSE")
    assert fig.axes[0].get_ylabel() == "y [m]"
    assert len([ln for ln in fig.axes[4].lines if "limit" in ln.get_label()]) == 2


@pytest.mark.core
def test_log_axes_read_as_plain_numbers():
    fig, (a, b) = subplots(1, 2, figsize=(6, 3))
    a.semilogy([0, 1, 2], [0.95, 1.3, 1.65])  # within a decade: was "1.6x10^0"
    b.semilogy([0, 1], [1e-8, 1e-3])
    plain_log_ticks(a)
    plain_log_ticks(b)
    texts = [t for t in _texts(fig) if t]
    assert texts and not any("10^" in t or "times" in t or "$" in t for t in texts)
    assert {"1.2", "1.4", "1.6"} <= set(texts) and "0.001" in texts


# -- margins.png --------------------------------------------------------------------------


def _margin_rows():
    from mtn_fmu.studies.margins_records import MarginCase, MarginRow, MarginTargets

    t = MarginTargets()

    def row(i, group, label, rmse, final, noise=0.0, u_peak=0.4):
        case = MarginCase(group, label, noise_std=noise)
        m = {"RMSE": rmse, "final_error": final, "mean_error": 1e-5, "u_ripple": 1e-4}
        m["u_peak"] = u_peak
        return MarginRow(i, "step", case, False, None, m)

    raw = [
        row(0, "nominal", "nominal", 0.02, 1e-6),
        row(1, "plant", "m x2", 0.025, 1e-5),
        row(2, "plant", "m x0.5", 0.04, 1e-5),  # RMSE 2 x nominal: misses 1.5
        row(3, "noise", "noise std 1e-05", 0.021, 1e-6, noise=1e-5),
        row(4, "u_limit", "|u| <= 0.5", 0.033, 1e-5),  # 1.65 x nominal: no RMSE target
    ]
    nominal = raw[0]
    return [dataclasses.replace(r, failures=tuple(t.failures(r, nominal, 0.5))) for r in raw], t


@pytest.mark.core
def test_margins_figure_draws_each_groups_targets_and_marks_pass_and_fail():
    from mtn_fmu.studies.margins_records import GROUPS
    from mtn_fmu.studies.margins_report import _figure

    rows, targets = _margin_rows()
    assert [r.passed for r in rows] == [True, True, False, True, True]
    fig = _figure(rows, targets, "test study")
    assert fig.get_suptitle() == "Margins: test study\n5 runs: 1 run(s) miss a target"
    rmse_ax, final_ax = fig.axes[0], fig.axes[1]
    assert rmse_ax.get_ylabel() == "RMSE / nominal" and final_ax.get_ylabel() == "final error"

    def targets_over(ax):
        """{group: target values} of the short target lines over each group."""
        out = {}
        for c in ax.collections:
            for seg in getattr(c, "get_segments", lambda: [])():
                (x0, y0), (x1, _) = seg
                out.setdefault(GROUPS[round((x0 + x1) / 2)], []).append(round(float(y0), 12))
        return out

    assert targets_over(rmse_ax) == {
        "nominal": [1.5],
        "plant": [1.5],
        "noise": [1.1],
    }  # fmt: skip  u_limit has no RMSE target: its 1.65 is no failure
    assert targets_over(final_ax) == {"nominal": [1e-3], "plant": [1e-3], "u_limit": [1e-3]}

    def points(ax, marker_is_x):
        out = []
        for c in ax.collections:
            if not hasattr(c, "get_offsets") or hasattr(c, "get_segments"):
                continue
            verts = c.get_paths()[0].vertices if c.get_paths() else None
            is_x = verts is not None and len(verts) == 4  # the 'x' marker: two strokes
            if is_x == marker_is_x:
                out += [tuple(p) for p in np.asarray(c.get_offsets())]
        return out

    failed = points(rmse_ax, True)
    assert len(failed) == 1 and failed[0][1] == pytest.approx(2.0)  # the m x0.5 run
    assert len(points(rmse_ax, False)) == 4
    texts = [t for t in _texts(fig) if t]
    assert not any("10^" in t or "times" in t for t in texts)


# -- the sweep's metrics.png --------------------------------------------------------------


@pytest.mark.core
def test_sweep_histograms_span_the_data_in_a_grid_with_thresholds_in_range():
    from mtn_fmu.studies.scenario.records import METRICS, Threshold
    from mtn_fmu.studies.sweep import _metrics_figure

    rng = np.random.default_rng(0)
    ok = [
        {m: float(v) for m, v in zip(METRICS, rng.uniform(1e-4, 2e-4, len(METRICS)), strict=True)}
        for _ in range(40)
    ]
    bounds = {
        "MAE": Threshold("MAE", maximum=0.05),  # far above the data: named, not drawn
        "RMSE": Threshold("RMSE", maximum=1.5e-4),  # inside the data: a line
    }
    scenario = SimpleNamespace(name="demo")
    fig = _metrics_figure(scenario, ok, list(METRICS), bounds)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == len(METRICS)
    shape = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    assert shape == (3, 3)  # seven panels in rows of three, not a strip
    width, height = fig.get_size_inches()
    assert width / height < 2
    for ax, m in zip(visible, METRICS, strict=True):
        values = [r[m] for r in ok]
        low, high = ax.get_xlim()
        assert high - low < 2 * (max(values) - min(values))  # the bins, not the threshold
        assert ax.get_xlabel() == m
    rmse, mae = visible[METRICS.index("RMSE")], visible[METRICS.index("MAE")]
    assert [ln.get_xdata()[0] for ln in rmse.lines] == [1.5e-4]
    assert len(mae.lines) == 0 and any("off the data" in t.get_text() for t in mae.texts)
    assert fig.get_suptitle() == "sweep demo: metric distributions (40 runs)"


# -- the regress figure -------------------------------------------------------------------


@pytest.mark.core
def test_regress_difference_figure_titles_units_and_band(tmp_path):
    from matplotlib.image import imread

    from mtn_fmu.studies import regress

    t = np.linspace(0.0, 1.0, 101)
    golden = {"time": t, "y": np.sin(t)}
    data = np.zeros(len(t), dtype=[("time", float), ("y", float)])
    data["time"], data["y"] = t, np.sin(t) + np.where(t > 0.5, 1e-3, 0.0)
    check = _signal_check(regress, t, data["y"] - golden["y"], 1e-4)
    captured = {}
    original = regress.save_figure

    def keep(fig, path, dpi):
        captured["fig"] = fig
        return original(fig, path, dpi)

    regress.save_figure = keep
    try:
        path = regress._plot_difference(
            "demo", data, golden, [check], tmp_path, "demo: C.fmu on P.fmu", {"y": "m"}
        )
    finally:
        regress.save_figure = original
    assert imread(path).shape[0] > 100
    fig = captured["fig"]
    assert fig.get_suptitle().startswith("demo: C.fmu on P.fmu\ndeviation from the golden")
    (ax,) = fig.axes
    assert ax.get_ylabel() == "d y [m]" and ax.get_xlabel() == "time [s]"
    labels = [a.get_label() for a in (*ax.lines, *ax.collections)]
    assert "allowed band (atol 0.0001, rtol 0)" in labels
    assert "outside (50 of 101)" in labels


def _signal_check(regress, t, d, atol):
    out = np.abs(d) > atol
    worst = int(np.argmax(np.abs(d)))
    return regress.SignalCheck(
        "y", len(t), int(out.sum()), float(np.abs(d).max()), float(t[worst]), 0.0, 0.0,
        atol, atol, 0.0,
    )  # fmt: skip


# -- the Markdown tables ------------------------------------------------------------------


def _cells(line: str) -> list[str]:
    """The cells of a Markdown table row (split at the pipes that are not escaped)."""
    return re.split(r"(?<!\\)\|", line.strip())[1:-1]


def _tables(text: str) -> list[list[str]]:
    """Each table of ``text``, as its lines (a header, a delimiter row, the rows)."""
    tables, current = [], []
    for line in text.splitlines():
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    if current:
        tables.append(current)
    return tables


def _assert_tables_whole(text: str, expected_tables: int | None = None) -> None:
    tables = _tables(text)
    assert tables, "no table"
    if expected_tables is not None:
        assert len(tables) == expected_tables
    for table in tables:
        width = len(_cells(table[0]))
        assert re.fullmatch(r"\|(-+\|)+", table[1].replace(" ", "")), table[1]
        for line in table:
            assert len(_cells(line)) == width, line


@pytest.mark.core
def test_the_variable_docs_tables_keep_their_columns():
    from mtn_fmu.build import variable_docs

    text = variable_docs()
    _assert_tables_whole(text, expected_tables=2)
    assert "Norm of the weights \\|W_hat\\|" in text
    assert (ROOT / "docs" / "fmu-variables.md").read_text("utf-8") == text  # regenerated


@pytest.mark.core
def test_the_margins_tables_keep_their_columns():
    from mtn_fmu.studies.margins_records import MarginSpec
    from mtn_fmu.studies.margins_report import _summary

    rows, targets = _margin_rows()
    text = _summary(rows, MarginSpec.quick(), targets, "a | title")
    _assert_tables_whole(text, expected_tables=2)
    assert "| \\|u\\| <= 0.5 |" in text
    for path in sorted((ROOT / "docs" / "margins").glob("*/margins.md")):
        _assert_tables_whole(path.read_text("utf-8"))


@pytest.mark.core
def test_the_regress_and_sweep_summaries_keep_their_columns(tmp_path):
    from mtn_fmu.studies.regress import RegressionReport, ScenarioOutcome
    from mtn_fmu.studies.sweep import SweepResult, _summary

    outcome = ScenarioOutcome(
        name="a|b", path=tmp_path / "a.toml", status="failed", duration=0.1,
        metrics=(("RMSE", 0.1), ("MAE", 0.01)), message="peak |u| 0.6 > 0.5",
    )  # fmt: skip
    _assert_tables_whole(RegressionReport((outcome,), 0.1).markdown(), expected_tables=1)
    names = ["plant.m", "note|d"]
    rows = tuple(
        {
            "run": i, "status": "ok", "plant.m": 30.0 + i, "note|d": "x|y", "RMSE": 0.01 * i,
            "message": "", "thresholds": "peak |u| 0.6 > 0.5" if i else "",
            **{m: 0.1 for m in ("MAE", "MAPE", "final_error", "mean_error", "u_ripple")},
            "u_peak": 0.6,
        }
        for i in range(3)
    )  # fmt: skip
    result = SweepResult(tmp_path, 3, 3, 0, 2, 3, 1.0, rows, ())
    scenario = SimpleNamespace(name="s", path=tmp_path / "s.toml", sweep=None)
    text = _summary(scenario, result, names, [])
    _assert_tables_whole(text, expected_tables=2)
    assert "peak \\|u\\| 0.6" in text


# -- the tune figure (a real commissioning) ------------------------------------------------


@pytest.fixture(scope="module")
def native2(tmp_path_factory):
    """The native FMI 2.0 controller and plant, for this platform only (a few seconds)."""
    from controller_fmu.native.toolchain import LINUX64
    from mtn_fmu.build import build_native_fmus

    return build_native_fmus(tmp_path_factory.mktemp("native2"), None, (2,), (LINUX64,))


@pytest.fixture(scope="module")
def tuned(native2):
    from mtn_fmu.commissioning import TuneRequest, tune

    return tune(TuneRequest(native2[1], u_min=-5.0, u_max=5.0, y_step=1.0))


@pytest.mark.studies
def test_the_tune_figure_keeps_one_colour_per_run_with_targets_and_verdicts(tuned):
    # one run marked failed (its trace the real one): drawn with a cross, named FAILED
    checks = list(tuned.checks)
    checks[2] = dataclasses.replace(checks[2], passed=False, failures=("overshoot",))
    result = dataclasses.replace(tuned, checks=tuple(checks))
    fig = result.figure()
    FigureCanvasAgg(fig).draw()
    title = fig.get_suptitle()
    assert "HydraulicServo-native-fmi2.fmu" in title and "1 of 6 runs missed" in title
    ident, steps, sine, control = fig.axes
    assert steps.get_ylabel() == "y [m]" and sine.get_ylabel() == "y [m]"
    assert ident.get_ylabel() == "change of y [m]" and control.get_ylabel() == "u"
    colours = case_colours(c.name for c in checks)
    assert len(set(colours.values())) == len(checks)
    for c in checks:
        panel = sine if c.name == "sine" else steps
        verdict = "ok" if c.passed else "FAILED"
        drawn = _line(panel, f"{c.name}: {verdict}")
        assert drawn.get_color() == colours[c.name] == _line(control, c.name).get_color()
        marks = [
            ln for ln in panel.lines
            if ln.get_marker() in ("o", "X") and ln.get_color() == colours[c.name]
        ]  # fmt: skip
        assert [m.get_marker() for m in marks] == ["o" if c.passed else "X"]
    # the target band of every run, the u limits, the noise run underneath
    assert len(steps.collections) == 5 and len(sine.collections) == 1
    limits = [ln.get_ydata()[0] for ln in control.lines if "limit" in ln.get_label()]
    assert limits == [-5.0, 5.0]
    noise = _line(control, checks[4].name)
    assert checks[4].name.startswith("noise") and noise.get_zorder() < 2
    assert noise.get_alpha() < 1
    # the x2 gain's overshoot is named
    assert any(t.get_text().startswith("overshoot") for t in steps.texts)


# -- the co-simulation's units and limits, and what the CLI says ran ----------------------


@pytest.mark.cosim
def test_cosim_reads_units_and_limits_from_the_fmus_and_says_what_ran(native2, tmp_path):
    from mtn_fmu.cli import main
    from mtn_fmu.cosim.labels import control_limits, declared_units, signal_units

    ctrl, plant = native2
    assert declared_units(plant)["y"] == "m" and "y" not in declared_units(ctrl)
    units = signal_units(ctrl, plant, {"y": "y"}, {"u": "u"})
    assert units["y"] == "m" and units["y_ref"] == "m" and "u" not in units
    assert control_limits(ctrl) == (None, None)  # +-inf by default
    assert control_limits(ctrl, {"control.u_max": 2.5}) == (None, 2.5)
    png = tmp_path / "cosim.png"
    args = ["cosim", "--controller", str(ctrl), "--plant", str(plant), "--stop-time", "0.05"]
    args += ["--csv", "", "--plot", str(png), "--set-controller", "control.u_max=5"]
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(args) == 0
    text = out.getvalue()
    assert f"controller: {ctrl}" in text and f"plant: {plant}" in text
    assert re.search(r"^loop: (native|python) \(", text, re.M)
    assert png.stat().st_size > 10_000


@pytest.mark.fmu
def test_build_with_parameters_writes_the_controller_only_unless_asked(tmp_path, capsys):
    from mtn_fmu.cli import main

    toml = tmp_path / "tuned.toml"
    toml.write_text('[parameters]\n"control.k" = 2.0\n')
    for extra, expected in (
        ([], ["MTNController.fmu"]),
        (["--plants"], ["HydraulicServo.fmu", "MTNController.fmu"]),
    ):
        out = tmp_path / ("with" if extra else "without")
        args = ["build", "--no-native", "--output-dir", str(out), "--parameters", str(toml)]
        assert main([*args, *extra]) == 0
        assert sorted(p.name for p in out.glob("*.fmu")) == expected
        printed = capsys.readouterr()
        assert printed.out.split() == [str(out / name) for name in reversed(expected)]
        assert ("the controller FMUs only" in printed.err) == (not extra)
    out = tmp_path / "plain"
    assert main(["build", "--no-native", "--no-plants", "--output-dir", str(out)]) == 0
    assert [p.name for p in out.glob("*.fmu")] == ["MTNController.fmu"]
