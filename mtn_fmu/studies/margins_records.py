"""The margins study's records: what to vary (:class:`MarginSpec`), what a run must meet
(:class:`MarginTargets`), each case, each row of the result."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from mtn_fmu.errors import InputError
from mtn_fmu.paper import SCENARIOS
from mtn_fmu.paper import Scenario as StudyScenario
from mtn_fmu.validation import require, require_integer, require_number

__all__ = [
    "GROUPS",
    "MarginCase",
    "MarginRow",
    "MarginSpec",
    "MarginTargets",
    "MarginsResult",
]


#: The case groups, in the order of the tables.
GROUPS = ("nominal", "plant", "monte_carlo", "noise", "quantisation", "delay", "u_limit")


@dataclass(frozen=True)
class MarginSpec:
    """What the study varies. The defaults are the full study of the README.

    Attributes
    ----------
    factors : tuple of float
        Multipliers of each plant constant, one at a time.
    monte_carlo_runs, spread, seed : int, float, int
        Variants with every constant uniform within ``nominal (1 +- spread)``, drawn from
        NumPy's PCG64 generator with ``seed`` (which also seeds the noise).
    noise_levels : tuple of float
        Standard deviations of the measurement noise.
    quantization_bits, travel : int, float
        The measured output rounded to ``travel / 2**bits``.
    delays : tuple of int
        Extra samples of loop delay.
    u_limit : float
        ``control.u_min = -u_limit``, ``control.u_max = u_limit``.
    scenarios : tuple of mtn_fmu.paper.Scenario
        Reference, horizon and communication step of each scenario.
    """

    factors: tuple[float, ...] = (0.5, 0.67, 1.5, 2.0)
    monte_carlo_runs: int = 200
    spread: float = 0.3
    seed: int = 0
    noise_levels: tuple[float, ...] = (1e-6, 1e-5, 1e-4)
    quantization_bits: int = 16
    travel: float = 2.0
    delays: tuple[int, ...] = (1, 2, 3)
    u_limit: float = 0.5
    scenarios: tuple[StudyScenario, ...] = field(
        default_factory=lambda: (SCENARIOS["step"], SCENARIOS["tracking"])
    )
    #: the ``u`` limit case as a range ``(u_min, u_max)`` instead of ``+-u_limit`` (a
    #: tuned plant's: its own input range narrowed)
    u_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        # the project's checks (mtn_fmu.validation), the names prefixed "margins: "
        for f in self.factors:
            require_number("margins: factors", f, minimum=0, strict=True)
        require_integer("margins: monte_carlo_runs", self.monte_carlo_runs, minimum=0)
        require_number("margins: spread", self.spread, minimum=0, strict=True)
        require(self.spread < 1, "margins: spread", "must be in (0, 1)", self.spread)
        for level in self.noise_levels:
            require_number("margins: noise_levels", level, minimum=0, strict=True)
        require_integer("margins: quantization_bits", self.quantization_bits, minimum=1)
        require(
            self.quantization_bits <= 52,
            "margins: quantization_bits",
            "must be an integer in 1..52",
            self.quantization_bits,
        )
        require_number("margins: travel", self.travel, minimum=0, strict=True)
        for d in self.delays:
            require_integer("margins: delays", d, minimum=1)
        require_number("margins: u_limit", self.u_limit, minimum=0, strict=True)
        require(bool(self.scenarios), "margins: scenarios", "must not be empty", self.scenarios)

    @property
    def u_bound(self) -> float:
        """The largest ``|u|`` the ``u`` limit case allows."""
        if self.u_range is not None:
            return max(abs(self.u_range[0]), abs(self.u_range[1]))
        return self.u_limit

    @property
    def quantization(self) -> float:
        """The quantisation step ``travel / 2**bits``."""
        return self.travel / 2**self.quantization_bits

    @classmethod
    def quick(cls) -> MarginSpec:
        """A short study for tests: two factors, four variants, the middle noise level,
        the largest delay, horizons of 1 s (step) and 2 s (sine)."""
        step, sine = SCENARIOS["step"], SCENARIOS["tracking"]
        return cls(
            factors=(0.5, 2.0),
            monte_carlo_runs=4,
            noise_levels=(1e-5, 1e-4),
            delays=(3,),
            scenarios=(
                dataclasses.replace(step, stop_time=1.0),
                dataclasses.replace(sine, stop_time=2.0),
            ),
        )


@dataclass(frozen=True)
class MarginTargets:
    """What each run must achieve (the robustness issue's targets), relative to the nominal
    run of the same scenario where a ratio is asked.

    * every run: no divergence;
    * nominal, plant, Monte Carlo: ``final_error <= final_error``, ``RMSE <= plant_rmse_ratio``
      times nominal; the nominal also ``u_ripple <= nominal_ripple``;
    * noise up to ``moderate_noise``: ``RMSE <= noise_rmse_ratio`` times nominal,
      ``u_ripple <= noise_ripple``; stronger noise and quantisation:
      ``mean_error <= mean_error``;
    * delay and the ``u`` limit: ``final_error <= final_error`` (still tracking); the limit
      also ``u_peak <= u_limit``.
    """

    final_error: float = 1e-3
    plant_rmse_ratio: float = 1.5
    nominal_ripple: float = 1e-3
    moderate_noise: float = 1e-5
    noise_rmse_ratio: float = 1.1
    noise_ripple: float = 1e-2
    mean_error: float = 1e-3

    def failures(self, row: MarginRow, nominal: MarginRow | None, u_limit: float) -> list[str]:
        """The targets ``row`` misses (empty if it meets them all)."""
        m = row.metrics
        if row.diverged:
            at = "" if row.stopped_at is None else f" at {row.stopped_at:.4g} s"
            return [f"diverged{at}"]
        out: list[str] = []

        def at_most(name: str, value: float, bound: float) -> None:
            if not value <= bound:  # NaN fails
                out.append(f"{name} {value:.3g} > {bound:.3g}")

        base = nominal.metrics["RMSE"] if nominal is not None and not nominal.diverged else math.nan
        group = row.case.group
        if group in ("nominal", "plant", "monte_carlo"):
            at_most("final error", m["final_error"], self.final_error)
            at_most("RMSE", m["RMSE"], self.plant_rmse_ratio * base)
            if group == "nominal":
                at_most("u ripple", m["u_ripple"], self.nominal_ripple)
        elif group == "noise" and row.case.noise_std <= self.moderate_noise:
            at_most("RMSE", m["RMSE"], self.noise_rmse_ratio * base)
            at_most("u ripple", m["u_ripple"], self.noise_ripple)
        elif group in ("noise", "quantisation"):
            at_most("mean error", m["mean_error"], self.mean_error)
        elif group in ("delay", "u_limit"):
            at_most("final error", m["final_error"], self.final_error)
            if group == "u_limit":
                at_most("peak |u|", m["u_peak"], u_limit * (1 + 1e-12))
        return out


@dataclass(frozen=True)
class MarginCase:
    """One perturbation of the loop (applied to every scenario of the study)."""

    group: str
    label: str
    plant_parameters: tuple[tuple[str, float], ...] = ()
    controller_parameters: tuple[tuple[str, float], ...] = ()
    noise_std: float = 0.0
    noise_seed: int = 0
    delay: int = 0
    quantization: float = 0.0

    def __post_init__(self) -> None:
        if self.group not in GROUPS:
            raise InputError(f"margin case group must be one of {GROUPS}, got {self.group!r}")


@dataclass(frozen=True)
class MarginRow:
    """The outcome of one case on one scenario."""

    index: int
    scenario: str
    case: MarginCase
    diverged: bool
    stopped_at: float | None
    metrics: Mapping[str, float]
    message: str = ""
    failures: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass(frozen=True)
class MarginsResult:
    """All rows, the tables and where they were written."""

    rows: tuple[MarginRow, ...]
    summary: str
    output_dir: Path | None
    wall_time: float
    workers: int

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    @property
    def failed(self) -> tuple[MarginRow, ...]:
        return tuple(r for r in self.rows if not r.passed)

    def headline(self) -> str:
        bad = len(self.failed)
        verdict = "every run meets its targets" if not bad else f"{bad} run(s) miss a target"
        return (
            f"{len(self.rows)} runs in {self.wall_time:.0f} s ({self.workers} workers): {verdict}"
        )
