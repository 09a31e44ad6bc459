"""The paper's comparison (Sun et al. 2023, Section 7, Tables 1 and 2), defined once.

Two scenarios on the servo-hydraulic plant (53), plant at rest at ``t = 0``:

* ``step``: the unit step ``y_ref = 1`` over ``[0, 10]`` s (Table 1, Figure 3);
* ``tracking``: ``y_ref = 1 + 0.1 sin t`` over ``[0, 20]`` s (Table 2, Figure 4).

Metrics (:mod:`mtn_fmu.metrics`) at every communication point (0.1 ms) of ``[0, T]``,
against the raw ``y_ref`` (not the prefiltered one); MAPE in percent. Three controllers
differ only in the approximator of ``1/B_n`` and ``A_n/B_n``: ``mtn``, ``rbf``, ``bpnn``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.parameters import ControllerStructure, MTNParameters
from mtn_fmu.reference import Reference, SineReference, StepReference

__all__ = [
    "APPROXIMATORS",
    "COMPARISON_SETTINGS",
    "DELAY_CHECK",
    "IDENTIFICATION_TOLERANCE",
    "PAPER_TABLES",
    "PAPER_TUNING",
    "SCENARIOS",
    "TUNING_GRID",
    "Scenario",
    "Tuning",
    "TuningGrid",
    "comparison_score",
    "identifies",
    "selection_key",
]

ParameterValue = float | int | str


@dataclass(frozen=True)
class Scenario:
    """One of the paper's runs: reference, horizon and communication step."""

    name: str
    title: str
    reference: Reference
    stop_time: float
    step_size: float = 1e-4
    table: int = 1
    figure: int = 3


SCENARIOS: dict[str, Scenario] = {
    "step": Scenario("step", "Unit step response", StepReference(1.0), 10.0, table=1, figure=3),
    "tracking": Scenario(
        "tracking",
        "Tracking of 1 + 0.1 sin t",
        SineReference(1.0, 0.1, 1.0),
        20.0,
        table=2,
        figure=4,
    ),
}

#: The approximators compared, in the paper's row order, with their table labels.
APPROXIMATORS: dict[str, str] = {"mtn": "MTN", "bpnn": "BPNN controller", "rbf": "RBF controller"}

#: The paper's printed figures: scenario -> approximator -> (RMSE, MAE, MAPE).
PAPER_TABLES: dict[str, dict[str, tuple[float, float, float]]] = {
    "step": {
        "mtn": (0.03360, 0.04857, 1.0844),
        "bpnn": (0.06321, 0.11697, 1.18105),
        "rbf": (0.03682, 0.06465, 1.15638),
    },
    "tracking": {
        "mtn": (0.01997, 0.04468, 0.65589),
        "bpnn": (0.03958, 0.10296, 0.7236),
        "rbf": (0.02232, 0.06112, 0.69082),
    },
}


@dataclass(frozen=True)
class Tuning:
    """One method's setup for the comparison: the build-time structure and the parameter
    values that differ from the package defaults, by their dotted (= FMU) names."""

    structure: ControllerStructure
    changes: tuple[tuple[str, ParameterValue], ...] = ()

    def __post_init__(self) -> None:
        self.parameters()  # validate on construction

    @property
    def values(self) -> dict[str, ParameterValue]:
        """``{name: value}``: the start values to give the controller FMU."""
        return dict(self.changes)

    def parameters(self) -> MTNParameters:
        """The full parameter record (defaults with :attr:`changes` applied)."""
        params = MTNParameters().replace(self.values)
        params.check_structure(self.structure)
        return params

    def label(self) -> str:
        parts = [f"{k}={v}" for k, v in self.changes if k not in dict(COMPARISON_SETTINGS)]
        return ", ".join(parts)


#: Set for all three methods alike before the search (README, "The paper's comparison"):
#: a third filter stage, which cuts the steady-state equation error of the regression (19)
#: from sample-rate chatter, and the prefilter pole: the largest multiple of 5 rad/s at
#: which the package defaults still survive one extra sample of loop delay (see
#: :data:`DELAY_CHECK`; at 410 rad/s they diverge within 30 ms).
COMPARISON_SETTINGS: tuple[tuple[str, ParameterValue], ...] = (
    ("reference.bandwidth", 405.0),
    ("filter.order", 3),
)

#: The robustness check of every grid point: each scenario's first ``DELAY_CHECK`` seconds
#: with one extra sample of measurement delay, which a parallel (Jacobi) master such as
#: FMPy's SSP simulation adds. A tuning that fails it works with a sequential master only.
DELAY_CHECK = 0.5


@dataclass(frozen=True)
class TuningGrid:
    """The same search for every method: the common axes times one size axis of its own."""

    common: tuple[tuple[str, tuple[ParameterValue, ...]], ...]
    size: Mapping[str, tuple[str, tuple[int, ...]]] = field(default_factory=dict)

    def points(
        self, approximator: str
    ) -> Iterator[tuple[ControllerStructure, tuple[tuple[str, ParameterValue], ...]]]:
        """``(structure, changes)`` of every grid point of ``approximator``, in grid order;
        an invalid combination raises when a :class:`Tuning` is made of it."""
        size_field, sizes = self.size[approximator]
        names = [name for name, _ in self.common]
        for size in sizes:
            structure = ControllerStructure(approximator=approximator, **{size_field: size})
            for combo in itertools.product(*(values for _, values in self.common)):
                yield structure, (*COMPARISON_SETTINGS, *zip(names, combo, strict=True))

    def count(self, approximator: str) -> int:
        total = len(self.size[approximator][1])
        for _, values in self.common:
            total *= len(values)
        return total


#: 24 points per method: identification law, adaptation rate Gamma, forgetting rate, and
#: the approximator's size (MTN degree t, RBF centres per input, BPNN hidden neurons).
TUNING_GRID = TuningGrid(
    common=(
        ("estimator.law", ("gradient", "least_squares")),
        ("estimator.gain", (0.01, 0.1, 1.0)),
        ("estimator.ell", (1.0, 0.01)),
    ),
    size={"mtn": ("t", (1, 3)), "rbf": ("centres", (2, 3)), "bpnn": ("hidden", (10, 20))},
)


def comparison_score(metrics: Mapping[str, TrackingMetrics]) -> float:
    r"""What the search minimises: the geometric mean, over both scenarios and the three
    metrics, of each metric divided by the paper's MTN figure for it (lower is better),

    .. math:: J = \Big(\prod_{s, m} m_s / m_s^{\text{paper}}\Big)^{1/6},

    so that the same relative change of any one metric moves ``J`` by the same amount."""
    logs = [
        math.log(value / bar)
        for name, m in metrics.items()
        for value, bar in zip((m.rmse, m.mae, m.mape), PAPER_TABLES[name]["mtn"], strict=True)
    ]
    return math.exp(sum(logs) / len(logs))


#: How close to the true ``1/B_n`` the identified one must end, as a fraction (the issue's
#: target): a tuning that meets it is preferred to one that tracks marginally better.
IDENTIFICATION_TOLERANCE = 0.05


def identifies(inv_b_ratio: float) -> bool:
    """Whether a run's final identified-over-true ``1/B_n`` is within
    :data:`IDENTIFICATION_TOLERANCE` of 1."""
    return math.isfinite(inv_b_ratio) and abs(inv_b_ratio - 1.0) <= IDENTIFICATION_TOLERANCE


def selection_key(delay_robust: bool, inv_b_ratio: float, score: float) -> tuple[bool, bool, float]:
    """The order in which the search ranks a method's converged points, the same for all
    methods (the smallest wins): first the points that pass :data:`DELAY_CHECK`, then,
    among those, the points that :func:`identifies` ``1/B_n``, then the lower
    :func:`comparison_score`."""
    return (not delay_robust, not identifies(inv_b_ratio), score)


def _chosen(structure: ControllerStructure, gain: float, ell: float) -> Tuning:
    """A point of the grid: every chosen point has the least-squares law."""
    changes = (("estimator.law", "least_squares"), ("estimator.gain", gain), ("estimator.ell", ell))
    return Tuning(structure, (*COMPARISON_SETTINGS, *changes))


#: The chosen point of :data:`TUNING_GRID` for each method (``examples/tune_paper.py``; the
#: whole search is ``examples/reference/tuning.csv``, and a test checks that these are its
#: choices). All three pass :data:`DELAY_CHECK`; only the MTN's identifies ``1/B_n``.
PAPER_TUNING: dict[str, Tuning] = {
    "mtn": _chosen(ControllerStructure(approximator="mtn", t=1), 0.01, 0.01),
    "bpnn": _chosen(ControllerStructure(approximator="bpnn", hidden=20), 0.01, 1.0),
    "rbf": _chosen(ControllerStructure(approximator="rbf", centres=2), 0.01, 1.0),
}
