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

from mtn_fmu.errors import InputError
from mtn_fmu.metrics import TrackingMetrics
from mtn_fmu.parameters import (
    HYDRAULIC_INV_B,
    ControllerStructure,
    FieldValue,
    MTNParameters,
    iter_parameters,
)
from mtn_fmu.reference import Reference, SineReference, StepReference

__all__ = [
    "APPROXIMATORS",
    "CHOSEN_POINTS",
    "COMPARISON_SETTINGS",
    "DELAY_CHECK",
    "IDENTIFICATION_TOLERANCE",
    "PAPER_TABLES",
    "PAPER_TUNING",
    "SCENARIOS",
    "TUNING_GRID",
    "OwnPoint",
    "Scenario",
    "Tuning",
    "TuningGrid",
    "comparison_score",
    "grid_tuning",
    "identifies",
    "selection_key",
]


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
    changes: tuple[tuple[str, FieldValue], ...] = ()

    def __post_init__(self) -> None:
        self.parameters()  # validate on construction

    @property
    def values(self) -> dict[str, FieldValue]:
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


#: The comparison's starting point, the same for all three methods: the package defaults
#: with the prior model taken away, so that the approximators have something to identify.
#: With the defaults' prior (the paper plant's exact chain form) every approximator has a
#: residual of about zero to learn and the three RMSEs lie within 0.015 % of each other
#: (README, "Reproducing the paper"); here ``A_n/B_n`` starts from nothing, as in the
#: paper, and ``1/B_n`` from half its true value (the sign and the order of magnitude of
#: ``B_n``, which the control law needs from the start).
COMPARISON_SETTINGS: tuple[tuple[str, FieldValue], ...] = (
    ("estimator.a_over_b_init", (0.0, 0.0, 0.0)),
    ("estimator.inv_b_init", 0.5 * HYDRAULIC_INV_B),
)

#: The robustness check of every grid point: each scenario's first ``DELAY_CHECK`` seconds
#: with one extra sample of measurement delay, which a parallel (Jacobi) master such as
#: FMPy's SSP simulation adds. A tuning that fails it works with a sequential master only.
DELAY_CHECK = 0.5

#: The package defaults by dotted name (what an own point leaves out).
_DEFAULTS: dict[str, FieldValue] = {
    name: value for name, value, _ in iter_parameters(MTNParameters())
}

#: One point of a method's own hyperparameters: structure fields by their name (``t``,
#: ``centres``, ``hidden``), parameters by their dotted name; what it leaves out is the
#: default.
OwnPoint = tuple[tuple[str, FieldValue], ...]


@dataclass(frozen=True)
class TuningGrid:
    """The same search for every method: the shared axes times as many points of the
    method's own hyperparameters for every method."""

    shared: tuple[tuple[str, tuple[FieldValue, ...]], ...]
    own: Mapping[str, tuple[OwnPoint, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        sizes = {len(points) for points in self.own.values()}
        if len(sizes) > 1:
            raise InputError(f"every method needs as many own points, got {sizes}")

    def own_axes(self, approximator: str) -> tuple[str, ...]:
        """The names that the own points of ``approximator`` change, in order of appearance."""
        names: dict[str, None] = {}
        for own in self.own[approximator]:
            names.update(dict.fromkeys(name for name, _ in own))
        return tuple(names)

    def own_values(
        self, structure: ControllerStructure, changes: tuple[tuple[str, FieldValue], ...]
    ) -> dict[str, FieldValue]:
        """Every own axis of the method of a point ``(structure, changes)``: the structure's
        field, or the parameter's value in ``changes`` (the default if it is not there)."""
        given = dict(changes)
        return {
            name: given.get(name, _DEFAULTS[name]) if "." in name else getattr(structure, name)
            for name in self.own_axes(structure.approximator)
        }

    def points(
        self, approximator: str
    ) -> Iterator[tuple[ControllerStructure, tuple[tuple[str, FieldValue], ...]]]:
        """``(structure, changes)`` of every grid point of ``approximator``, in grid order
        (own points outer, shared axes inner); an invalid combination raises when a
        :class:`Tuning` is made of it."""
        names = [name for name, _ in self.shared]
        for own in self.own[approximator]:
            fields = {name: value for name, value in own if "." not in name}
            structure = ControllerStructure(approximator=approximator, **fields)  # type: ignore[arg-type]
            dotted = tuple((name, value) for name, value in own if "." in name)
            for combo in itertools.product(*(values for _, values in self.shared)):
                yield structure, (*COMPARISON_SETTINGS, *zip(names, combo, strict=True), *dotted)

    def count(self, approximator: str) -> int:
        total = len(self.own[approximator])
        for _, values in self.shared:
            total *= len(values)
        return total


#: 12 points per method: the shared settings that shape every method's loop (the prefilter
#: pole and the filter stages of (16)-(18)) times three points of the method's own
#: hyperparameters: its default and two changes that together move each of its own
#: hyperparameters once (MTN: the degree t; RBF: centres, width, span; BPNN: hidden neurons,
#: back-propagation rate, initial weights and their seed).
TUNING_GRID = TuningGrid(
    shared=(
        ("reference.bandwidth", (300.0, 400.0)),
        ("filter.order", (2, 3)),
    ),
    own={
        "mtn": ((), (("t", 2),), (("t", 3),)),
        "rbf": (
            (),
            (("centres", 2),),
            (("approximator.rbf_width", 2.0), ("approximator.rbf_span", 3.0)),
        ),
        "bpnn": (
            (),
            (("hidden", 10), ("approximator.bp_rate", 0.1)),
            (("approximator.bp_init", 1.0), ("approximator.bp_seed", 1)),
        ),
    },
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


def grid_tuning(approximator: str, index: int) -> Tuning:
    """The :class:`Tuning` of point ``index`` (0-based, grid order) of ``approximator``'s
    part of :data:`TUNING_GRID`."""
    structure, changes = next(itertools.islice(TUNING_GRID.points(approximator), index, None))
    return Tuning(structure, changes)


#: The chosen point of :data:`TUNING_GRID` for each method, by its index in grid order
#: (``examples/tune_paper.py``; the whole search is ``examples/reference/tuning.csv``, and a
#: test checks that these are its choices).
CHOSEN_POINTS: dict[str, int] = {"mtn": 0, "bpnn": 11, "rbf": 2}

#: The chosen setups: :func:`grid_tuning` of :data:`CHOSEN_POINTS`.
PAPER_TUNING: dict[str, Tuning] = {a: grid_tuning(a, i) for a, i in CHOSEN_POINTS.items()}
