"""What commissioning produced (:class:`TuneResult`): its report for the terminal, its
figure (:mod:`mtn_fmu.plotting`, no global backend), and the parameters file
(:func:`write_tuned_parameters`, :mod:`mtn_fmu.parameter_file`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mtn_fmu.commissioning.check import (
    SATURATION_JUDGED,
    SATURATION_TARGET,
    SINE_TARGET,
    STEP_TARGET,
    CheckRun,
)
from mtn_fmu.commissioning.design import (
    SINE_PHASE,
    Design,
)
from mtn_fmu.commissioning.identification import (
    Findings,
)
from mtn_fmu.commissioning.request import (
    TuneRequest,
)
from mtn_fmu.cosim.labels import declared_units
from mtn_fmu.cosim.loader import FmuLoadError, describe_interface, interface_of
from mtn_fmu.parameter_file import toml_value, write_parameter_file
from mtn_fmu.plotting import axis_label, case_colours, save, subplots

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: A step run overshooting its final reference by more than this share of its move is
#: marked in the figure with its overshoot.
OVERSHOOT_MARKED = 0.1

__all__ = [
    "TuneResult",
    "write_tuned_parameters",
]


@dataclass(frozen=True)
class TuneResult:
    """The findings, the design that passed (or the last one tried), its check, the
    attempts, and the time it took."""

    request: TuneRequest
    findings: Findings
    design: Design
    checks: tuple[CheckRun, ...]
    attempts: tuple[tuple[float, tuple[str, ...]], ...]  #: (bandwidth, failed runs) each
    wall_time: float
    #: why the retries ended before a design passed ("" if one passed)
    note: str = ""

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def plot(self, path: str | Path) -> Path:
        """Save :meth:`figure` as an image at ``path`` (its suffix picks the format)."""
        return save(self.figure(), path, dpi=100)

    def figure(self) -> Figure:
        """The doublet experiment with the identified model's response, the check's outputs
        against their references, and its inputs (no global backend: :mod:`mtn_fmu.plotting`).

        One colour per run of the check in every panel; each run's target drawn as a band
        about its reference over the part judged, and its verdict marked at its end (a
        filled circle: met, a cross: missed; the legend says which); the units the plant
        FMU declares; the noise run's ``u`` underneath the others."""
        f, req = self.findings, self.request
        units = declared_units(req.plant_fmu)
        y_unit, u_unit = units.get(req.output, ""), units.get(req.input, "")
        fig, axes = subplots(4, 1, figsize=(10, 12.5))
        t = f.sample_time * np.arange(len(f.response))
        ax = axes[0]
        ax.plot(t, f.response, lw=1, color="0.2", label="measured")
        ax.plot(t, f.model_response, "--", lw=1, color="tab:red", label=f"model, n = {f.order}")
        ax.set_title(f"identification: response to a doublet of {f.doublet[0]:.3g}", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(axis_label(f"change of {req.output}", unit=y_unit))
        ax.legend(loc="best", fontsize=8)
        colours = case_colours(c.name for c in self.checks)
        for c in self.checks:
            if c.trace is None or not len(c.trace):
                continue
            _draw_check_run(axes, c, colours[c.name], req, self.design.y_step)
        axes[1].set_title(
            f"check at {self.design.bandwidth:.4g} rad/s: the step runs (target: error <= "
            f"{STEP_TARGET:.0%} of the step over the last 10 %)",
            fontsize=9,
        )
        axes[2].set_title(
            f"the sine (target: error <= {SINE_TARGET:.0%} of its amplitude over its last period)",
            fontsize=9,
        )
        for ax in axes[1:3]:
            ax.set_ylabel(axis_label(req.output, unit=y_unit))
            ax.set_xlabel("time [s]")
        for bound, label in ((req.u_min, "u limits"), (req.u_max, "_u upper limit")):
            axes[3].axhline(bound, color="tab:red", ls=":", lw=1, zorder=4, label=label)
        axes[3].set_title("the control of every run", fontsize=9)
        axes[3].set_ylabel(axis_label(req.input, unit=u_unit))
        axes[3].set_xlabel("time [s]")
        for ax in axes[1:]:
            ax.legend(loc="best", fontsize=7)
        for ax in axes:
            ax.grid(True, alpha=0.3)
        verdict = "passed" if self.passed else "NO DESIGN PASSED"
        failed = sum(not c.passed for c in self.checks)
        fig.suptitle(
            f"mtn-fmu tune: {req.plant_fmu.name}, {req.output} <- {req.input} in "
            f"[{req.u_min:g}, {req.u_max:g}], steps of {self.design.y_step:.4g}\n"
            f"relative degree {f.order}, B_n {f.input_gain:.4g}, sample time "
            f"{f.sample_time:g} s; {verdict}"
            + (f" ({failed} of {len(self.checks)} runs missed)" if failed else ""),
            fontsize=10,
        )
        fig.tight_layout()
        return fig

    def report(self) -> str:
        """A short report for the terminal."""
        f, d = self.findings, self.design
        poles = ", ".join(_complex(p) for p in f.poles)
        restore = "FMU state get/set" if f.restore == "state" else "a fresh instance"
        ran = describe_interface(_interface(self.request), self.request.me_settings)
        lines = [
            f"plant: {self.request.plant_fmu.name} through {ran} ({f.runs} experiments, "
            f"each from the initial state by {restore})",
            f"  relative degree n = {f.order} (fit error by order: "
            + ", ".join(f"{k}: {v:.2g}" for k, v in f.fit_error.items())
            + ")",
            f"  input gain B_n = {f.input_gain:.5g}, poles [1/s]: {poles}",
            f"  output {f.y0:.4g} at rest, noise std {f.noise_std:.3g}; doublets of "
            f"{f.doublet[0]:.3g} for {f.doublet[1]:.3g} s",
            f"  time scale {f.time_scale:.4g} s (step test: "
            + (
                f"settled in {f.step_test.settle_time:.4g} s, static gain "
                f"{f.step_test.static_gain:.4g}"
                if f.step_test is not None and f.step_test.settled
                else "no rest: integrating or unstable"
            )
            + f"); experiments {f.experiment_time:.4g} s of plant time, u applied in "
            f"[{f.input_span[0]:.4g}, {f.input_span[1]:.4g}]",
        ]
        for p in f.points:
            lines.append(
                f"  at {self.request.output} = {p.output:.4g} (u = {p.input:.4g}): B_n = "
                f"{p.input_gain:.5g}, poles " + ", ".join(_complex(z) for z in p.poles)
            )
        if len(f.points) > 1:
            lines.append(
                f"  B_n spread over the move: x{f.gain_spread:.3g} (the design: their "
                "geometric mean; the projection covers both)"
            )
        if f.move_derived:
            lines.append(f"  the move, derived from the plant: {f.move:.4g}")
        req = self.request
        if req.y_min is not None or req.y_max is not None:
            lo = "-inf" if req.y_min is None else f"{req.y_min:g}"
            hi = "inf" if req.y_max is None else f"{req.y_max:g}"
            lines.append(
                f"  safe output range [{lo}, {hi}]: every experiment stopped before its guard"
            )
        lines += [
            f"design: loop bandwidth {d.bandwidth:.4g} rad/s (bounded by "
            + ", ".join(f"{k} {v:.4g}" for k, v in d.limits.items())
            + f"), prefilter {d.reference_bandwidth:.4g} rad/s, sample time "
            f"{f.sample_time:g} s, steps of {d.y_step:.4g}; shaping: rate <= "
            f"{d.max_rate:.4g}, acceleration <= {d.max_accel:.4g}",
        ]
        for i, (omega, failed) in enumerate(self.attempts, start=1):
            verdict = f"failed: {', '.join(failed)}" if failed else "passed"
            lines.append(f"  attempt {i} at {omega:.4g} rad/s {verdict}")
        if self.note:
            lines.append(f"  {self.note}")
        lines.append(
            f"check (targets: step error after settling <= {STEP_TARGET:.0%} of the step, "
            f"sine error after its transient <= {SINE_TARGET:.0%} of its amplitude, u at its "
            f"limit on <= {SATURATION_TARGET:.0%} of the step's move and the sine's period):"
        )
        for c in self.checks:
            m = c.metrics
            if not m:
                figures = ""
            elif c.name == "sine":
                slowed = m["omega"] < m.get("omega_target", m["omega"]) * (1.0 - 1e-9)
                figures = (
                    f"at {m['omega']:.4g} rad/s"
                    + (
                        f" ({m['omega'] / m['omega_target']:.2f} of the plant's time scale "
                        f"{m['omega_target']:.4g} rad/s: the input range cannot drive it "
                        "faster)"
                        if slowed
                        else ""
                    )
                    + f": error {m['tracking_error']:.3g} = {m['tracking_ratio']:.2%} of "
                    "the amplitude"
                )
            else:
                figures = f"error after settling {m['settled_ratio']:.2%} of the step"
            if m:
                figures += (
                    f", u in [{m['u_min']:.4g}, {m['u_max']:.4g}], at its limit "
                    f"{m['saturated_ratio']:.1%}"
                    + (f" (<= {SATURATION_TARGET:.0%})" if c.name in SATURATION_JUDGED else "")
                    + f", 1/B_n {m['inv_b_ratio']:.3f} of the prior"
                )
            verdict = "ok" if c.passed else "FAILED: " + "; ".join(c.failures)
            lines.append(f"  {c.name:24s} {verdict}  {figures}")
        lines.append(f"{'passed' if self.passed else 'no design passed'} in {self.wall_time:.1f} s")
        return "\n".join(lines)


def _draw_check_run(
    axes: Sequence[Axes], c: CheckRun, colour: str, req: TuneRequest, y_step: float
) -> None:
    """One run of the check in its colour: its output against its reference with the
    target band and the verdict mark (the step runs' panel or the sine's), its ``u``."""
    data = c.trace
    assert data is not None
    time, y, r, u = data["time"], data[req.output], data["y_ref"], data["u"]
    verdict = "ok" if c.passed else "FAILED"
    sine = c.name == "sine"
    ax = axes[2] if sine else axes[1]
    ax.plot(time, y, lw=1.2, color=colour, label=f"{c.name}: {verdict}", zorder=2)
    ax.plot(time, r, "--", lw=0.8, color="k", zorder=3)
    if sine and c.metrics.get("tracking_ratio", 0) > 0:
        amplitude = c.metrics["tracking_error"] / c.metrics["tracking_ratio"]
        band = SINE_TARGET * amplitude
        period = max(1, round(2.0 * np.pi / c.metrics["omega"] / (time[1] - time[0])))
        judged = slice(max(0, len(time) - period), None)
    else:
        band = STEP_TARGET * y_step
        judged = slice(len(time) - max(1, len(time) // 10), None)
    if c.metrics:
        ax.fill_between(
            time[judged], r[judged] - band, r[judged] + band, color=colour, alpha=0.2, lw=0
        )
    marker = {"marker": "o"} if c.passed else {"marker": "X", "markersize": 9}
    ax.plot(time[-1:], y[-1:], ls="", color=colour, zorder=5, mec="k", mew=0.5, **marker)
    if not sine:
        move = float(r[-1] - y[0])
        peak = int(np.nanargmax((y - r[-1]) * np.sign(move))) if move else 0
        overshoot = float((y[peak] - r[-1]) * np.sign(move) / abs(move)) if move else 0.0
        if overshoot > OVERSHOOT_MARKED:
            ax.annotate(
                f"overshoot {overshoot:.0%}",
                (time[peak], y[peak]),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize=7,
                color=colour,
            )
            ax.plot(time[peak], y[peak], "v", color=colour, ms=6, zorder=5)
    noise = c.name.startswith("noise")
    axes[3].plot(
        time,
        u,
        lw=0.8,
        color=colour,
        label=c.name,
        alpha=0.45 if noise else 1.0,
        zorder=1 if noise else 2,
    )


def _complex(p: complex) -> str:
    if abs(p.imag) < 1e-9 * max(1.0, abs(p)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g}{p.imag:+.4g}j"


def _interface(request: TuneRequest) -> str:
    """The interface the plant ran through (``"cs"``, ``"me"``), as the tuner chose it; what
    was asked for (or ``"unknown"``) if the FMU is no longer readable."""
    try:
        return interface_of(request.plant_fmu, request.plant_interface)
    except FmuLoadError:
        return request.plant_interface or "unknown"


def write_tuned_parameters(result: TuneResult, path: str | Path) -> Path:
    """Write the design as a parameters file (:mod:`mtn_fmu.parameter_file`): a
    ``[structure]`` table, ``[parameters]`` (every controller parameter by FMU variable
    name) and ``[tune]`` with the findings, the design's bandwidth and the check."""
    f, d, req = result.findings, result.design, result.request
    comments = [
        "Controller parameters from `mtn-fmu tune` (mtn_fmu.commissioning): by FMU variable",
        "name, the names --set-controller takes. Use: mtn-fmu cosim --parameters FILE, a",
        'scenario\'s [controller] parameters_file = "FILE", mtn-fmu build --parameters FILE.',
        "The check passed." if result.passed else "NO DESIGN PASSED THE CHECK.",
    ]
    record = [
        "[tune]",
        f"plant = {toml_value(req.plant_fmu.name)}",
        f"plant_interface = {toml_value(_interface(req))}",
        f"connections = {toml_value([f'{req.output} -> y', f'u -> {req.input}'])}",
        f"u_limits = {toml_value([req.u_min, req.u_max])}",
        *(
            [f"y_limits = {toml_value([req.y_min, req.y_max])}"]
            if req.y_min is not None and req.y_max is not None
            else [f"y_min = {toml_value(req.y_min)}"]
            if req.y_min is not None
            else [f"y_max = {toml_value(req.y_max)}"]
            if req.y_max is not None
            else []
        ),
        f"max_time = {toml_value(req.max_time)}",
        f"attempts_bandwidth = {toml_value([a[0] for a in result.attempts])}",
        f"attempts_failed = {toml_value([len(a[1]) for a in result.attempts])}",
        f"passed = {toml_value(result.passed)}",
        f"relative_degree = {f.order}",
        f"input_gain = {toml_value(f.input_gain)}",
        f"chain = {toml_value(list(f.chain))}",
        f"poles_real = {toml_value([p.real for p in f.poles])}",
        f"poles_imag = {toml_value([p.imag for p in f.poles])}",
        f"noise_std = {toml_value(f.noise_std)}",
        f"output_at_rest = {toml_value(f.y0)}",
        f"input_at_rest = {toml_value(f.u_rest)}",
        f"sample_time = {toml_value(f.sample_time)}",
        f"bandwidth = {toml_value(d.bandwidth)}",
        f"reference_bandwidth = {toml_value(d.reference_bandwidth)}",
        f"y_step = {toml_value(d.y_step)}",
        f"y_step_derived = {toml_value(f.move_derived)}",
        *_check_lengths(result),
        f"max_rate = {toml_value(d.max_rate)}",
        f"max_accel = {toml_value(d.max_accel)}",
        f"time_scale = {toml_value(f.time_scale)}",
        f"experiment_time = {toml_value(f.experiment_time)}",
        f"input_applied = {toml_value(list(f.input_span))}",
        f"points_output = {toml_value([p.output for p in f.points])}",
        f"points_input = {toml_value([p.input for p in f.points])}",
        f"points_input_gain = {toml_value([p.input_gain for p in f.points])}",
        f"state_restore = {toml_value(f.restore)}",
        f"wall_time = {toml_value(round(result.wall_time, 2))}",
    ]
    for c in result.checks:
        record += ["", "[[tune.check]]", f"name = {toml_value(c.name)}"]
        record.append(f"passed = {toml_value(c.passed)}")
        record += [f"{k} = {toml_value(v)}" for k, v in c.metrics.items()]
        if c.failures:
            record.append(f"failures = {toml_value(list(c.failures))}")
    return write_parameter_file(path, d.structure, d.values(), comments=comments, record=record)


def _check_lengths(result: TuneResult) -> list[str]:
    """``step_time``, ``sine_time``, ``sine_omega``, ``sine_phase`` of the check, as TOML
    lines (what ``mtn-fmu margins --parameters`` runs again)."""
    lines = []
    for c in result.checks:
        if c.trace is None or not len(c.trace):
            continue
        if c.name == "step":
            lines.append(f"step_time = {toml_value(float(c.trace['time'][-1]))}")
        elif c.name == "sine" and c.metrics:
            lines.append(f"sine_time = {toml_value(float(c.trace['time'][-1]))}")
            lines.append(f"sine_omega = {toml_value(float(c.metrics['omega']))}")
            lines.append(f"sine_phase = {toml_value(SINE_PHASE)}")
    return lines
