"""Typed, validated parameters of the MTN controller.

Every record is a frozen dataclass validated on construction: a bad value raises a
``ValueError`` that names the parameter. Each field carries ``description`` and ``unit``
metadata, from which the FMU's parameter table and the documentation are derived.
Equation numbers refer to Sun et al. (2023).

The defaults are the tuning that works on the paper's servo-hydraulic plant (53) at the
default sample time of 0.1 ms.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from mtn_fmu.errors import InputError
from mtn_fmu.validation import require, require_choice, require_number

__all__ = [
    "HYDRAULIC_A_OVER_B",
    "HYDRAULIC_INV_B",
    "ApproximatorParameters",
    "ControlParameters",
    "ControllerStructure",
    "DifferentiatorParameters",
    "EstimatorParameters",
    "FieldValue",
    "FilterParameters",
    "MTNParameters",
    "ParameterValue",
    "ReferenceParameters",
    "ScalingParameters",
    "hurwitz_from_pole",
    "iter_parameters",
]

#: The value of one FMU parameter, as a start value or a parameter file's entry.
ParameterValue = float | int | bool | str
#: The value of one field of :class:`MTNParameters`: a scalar or a vector (``control.Lambda``).
FieldValue = ParameterValue | tuple[float, ...]

APPROXIMATORS = ("mtn", "rbf", "bpnn")
#: The allowed values of each choice parameter, in order. A field lists its set in its
#: metadata (``choices``), from which the FMU's enumerations are generated (item ``i + 1``
#: is ``choices[i]``), and ``__post_init__`` validates against the same tuple.
ESTIMATOR_LAWS = ("gradient", "least_squares")
DIFFERENTIATORS = ("linear", "levant")
DIFFERENTIATOR_INPUTS = ("error", "output")
REFERENCE_MODES = ("filter", "external")
REFERENCE_STARTS = ("measurement", "reference")
FILTER_STARTS = ("rest", "zero")
ZDOT_SOURCES = ("filter", "differentiator")

#: The chain form (7) of the paper's servo-hydraulic plant (53) with its printed data:
#: ``dz_3/dt = A_3 + B_3 u`` with ``B_3 = f23`` and ``A_3 = a_1 z_1 + a_2 z_2 + a_3 z_3``.
#: The defaults' prior model (``estimator.inv_b_init``, ``estimator.a_over_b_init``) is this
#: plant's: ``1/B_3`` and ``A_3/B_3 = sum (a_i/B_3) z_i`` (see :mod:`plant_models.hydraulic`).
_F11, _F12 = 1.425e4 / 38.0, 1.425e3 / 38.0
_F21 = 4 * 600e6 * 2.8e-4**2 / (5.6e-5 * 38.0)
_F22 = 4 * 600e6 * 4e-13 / (5.6e-5 * 38.0)
_F23 = 4 * 600e6 * 2.8e-4 * 1e-2 / (5.6e-5 * 38.0)
HYDRAULIC_INV_B = 1.0 / _F23
HYDRAULIC_A_OVER_B = (
    -_F22 * _F11 / _F23,
    -(_F11 + _F21 + _F22 * _F12) / _F23,
    -(_F12 + _F22) / _F23,
)


def _param(default: Any, description: str, unit: str = "", **kw: Any) -> Any:
    return field(default=default, metadata={"description": description, "unit": unit, **kw})


def hurwitz_from_pole(n: int, pole: float) -> tuple[float, ...]:
    """``Lambda = [Lambda_1 .. Lambda_{n-1}]`` placing all roots of
    ``Lambda_1 + Lambda_2 s + .. + s^{n-1}`` at ``-pole`` (binomial coefficients)."""
    m = n - 1
    return tuple(math.comb(m, i) * pole ** (m - i) for i in range(m))


def is_hurwitz(coefficients: tuple[float, ...]) -> bool:
    """Whether ``c_1 + c_2 s + .. + c_m s^{m-1} + s^m`` has all roots in ``Re s < 0``."""
    if not coefficients:
        return True
    roots = np.roots([1.0, *reversed(coefficients)])
    return bool(np.all(roots.real < 0))


@dataclass(frozen=True)
class ControllerStructure:
    """What changes the number of variables and weights: chosen when an FMU is built.

    The approximator of ``1/B_n`` and ``A_n/B_n`` (notes, section 4): ``mtn``, the paper's
    multi-dimensional Taylor network of degree ``t``; ``rbf``, Gaussian radial basis
    functions on a grid of ``centres`` per input (plus a bias), with the same adaptive law;
    ``bpnn``, a one-hidden-layer perceptron of ``hidden`` tanh neurons (plus a bias) whose
    output layer follows the same law and whose hidden layer learns by back-propagation.
    """

    n: int = _param(3, "System order n (length of the chain z_1..z_n)")
    t: int = _param(1, "Highest total degree of the MTN monomials")
    approximator: str = _param("mtn", "Approximator of 1/B_n and A_n/B_n: mtn, rbf or bpnn")
    centres: int = _param(3, "RBF centres per input (the grid has centres^n points)")
    hidden: int = _param(20, "Hidden tanh neurons of the BPNN")

    def __post_init__(self) -> None:
        require(
            isinstance(self.n, int) and not isinstance(self.n, bool) and 1 <= self.n <= 5,
            "n",
            "must be an integer in 1..5 (Levant's gains are tabulated to order 5)",
            self.n,
        )
        require(
            isinstance(self.t, int) and not isinstance(self.t, bool) and 0 <= self.t <= 6,
            "t",
            "must be an integer in 0..6",
            self.t,
        )
        require_choice("approximator", self.approximator, APPROXIMATORS)
        require(
            isinstance(self.centres, int)
            and not isinstance(self.centres, bool)
            and 1 <= self.centres <= 9
            and self.centres**self.n <= 400,
            "centres",
            "must be an integer in 1..9 with centres^n <= 400",
            self.centres,
        )
        require(
            isinstance(self.hidden, int)
            and not isinstance(self.hidden, bool)
            and 1 <= self.hidden <= 200,
            "hidden",
            "must be an integer in 1..200",
            self.hidden,
        )

    @property
    def terms(self) -> int:
        """Number of regressor entries ``N`` (basis functions, bias included)."""
        if self.approximator == "rbf":
            return self.centres**self.n + 1
        if self.approximator == "bpnn":
            return self.hidden + 1
        return math.comb(self.n + self.t, self.t)


@dataclass(frozen=True)
class ApproximatorParameters:
    """Tuning of the comparison approximators (unused by the MTN)."""

    rbf_width: float = _param(1.0, "Width sigma of the Gaussians exp(-|z - c|^2 / (2 sigma^2))")
    rbf_span: float = _param(1.5, "RBF centres span [-span, span] of each scaled input")
    bp_rate: float = _param(1.0, "Back-propagation rate of the BPNN hidden layer", "1/s")
    bp_init: float = _param(0.5, "Scale of the BPNN's initial hidden weights")
    bp_seed: int = _param(0, "Seed of the BPNN's initial hidden weights")

    def __post_init__(self) -> None:
        for name in ("rbf_width", "rbf_span", "bp_init"):
            require_number(f"approximator.{name}", getattr(self, name), minimum=0, strict=True)
        require(
            math.isfinite(self.bp_rate) and self.bp_rate >= 0,
            "approximator.bp_rate",
            "must be a finite number >= 0",
            self.bp_rate,
        )
        require(
            isinstance(self.bp_seed, int)
            and not isinstance(self.bp_seed, bool)
            and self.bp_seed >= 0,
            "approximator.bp_seed",
            "must be an integer >= 0",
            self.bp_seed,
        )


@dataclass(frozen=True)
class DifferentiatorParameters:
    """The observer of ``z_1 .. z_{n+1}``: the paper's finite-time differentiator (8), or the
    linear discrete-time differentiator of the same chain (:mod:`mtn_fmu.differentiator`)."""

    kind: str = _param(
        "linear",
        "Observer: 'linear' (discrete-time linear differentiator, all poles at "
        "exp(-bandwidth h)) or 'levant' (the finite-time differentiator (8))",
        choices=DIFFERENTIATORS,
    )
    bandwidth: float = _param(2500.0, "Pole -omega of the linear differentiator", "rad/s")
    L: float = _param(
        3e9, "Bound on |d^(n+1)y/dt^(n+1)| that sets the gains K_i of (8) (levant)", "1/s^(n+1)"
    )
    gains: tuple[float, ...] | None = _param(
        None, "Explicit gains K_1..K_{n+1}; None derives them from L (Levant's table)"
    )
    taylor: bool = _param(True, "Add the Taylor terms of Livne & Levant's discretisation (levant)")
    input: str = _param(
        "error",
        "What the differentiator differentiates: 'error' (y - x_d, then the known x_d "
        "derivatives are added back) or 'output' (y itself, as printed in (8))",
        choices=DIFFERENTIATOR_INPUTS,
    )

    def __post_init__(self) -> None:
        require_choice("differentiator.kind", self.kind, DIFFERENTIATORS)
        require_number("differentiator.bandwidth", self.bandwidth, minimum=0, strict=True)
        require_number("differentiator.L", self.L, minimum=0, strict=True)
        require_choice("differentiator.input", self.input, DIFFERENTIATOR_INPUTS)
        if self.gains is not None:
            object.__setattr__(self, "gains", tuple(float(g) for g in self.gains))
            for i, g in enumerate(self.gains, start=1):
                require_number(f"differentiator.gains[{i}]", g, minimum=0, strict=True)


@dataclass(frozen=True)
class ReferenceParameters:
    """Where ``x_d, x_d', .., x_d^(n)`` come from (note 8 of the algorithm notes)."""

    mode: str = _param(
        "filter",
        "'filter': derivatives from a critically damped prefilter of order n; "
        "'external': the caller supplies y_ref and its n derivatives",
        choices=REFERENCE_MODES,
    )
    bandwidth: float = _param(400.0, "Pole of the reference prefilter w^n/(s+w)^n", "rad/s")
    order: int | None = _param(
        None, "Order m >= n of the prefilter; None: n + 1, so that x_d^(n) is continuous"
    )
    start: str = _param(
        "measurement",
        "Initial prefilter output: 'measurement' (the first y, no initial error) or "
        "'reference' (the first y_ref)",
        choices=REFERENCE_STARTS,
    )
    max_rate: float = _param(
        0.0,
        "Bound on the rate (in y/s) of the shaped reference that feeds the prefilter "
        "(mtn_fmu.shaping); 0: no limit",
        "y/s",
    )
    max_accel: float = _param(
        0.0,
        "Bound on the acceleration (in y/s^2) of the shaped reference that feeds the "
        "prefilter (mtn_fmu.shaping); 0: no limit (with max_rate > 0: a rate limiter)",
        "y/s^2",
    )
    lead: int = _param(
        0,
        "Terms of the prefilter's lag the shaped reference makes up for (mtn_fmu.shaping): "
        "0 none; 1 its velocity times m/w; 2 also its acceleration times m(m-1)/(2 w^2); "
        "1 and 2 need max_accel > 0",
    )

    def __post_init__(self) -> None:
        require_choice("reference.mode", self.mode, REFERENCE_MODES)
        require_number("reference.bandwidth", self.bandwidth, minimum=0, strict=True)
        require_choice("reference.start", self.start, REFERENCE_STARTS)
        for name in ("max_rate", "max_accel"):
            value = getattr(self, name)
            require(
                isinstance(value, (int, float, np.floating))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value >= 0,
                f"reference.{name}",
                "must be a finite number >= 0 (0: no limit)",
                value,
            )
            require(
                value == 0 or self.mode == "filter",
                f"reference.{name}",
                "shapes the filtered reference: it must be 0 with reference.mode 'external'",
                value,
            )
        require(
            isinstance(self.lead, int) and not isinstance(self.lead, bool) and 0 <= self.lead <= 2,
            "reference.lead",
            "must be 0, 1 or 2",
            self.lead,
        )
        require(
            self.lead == 0 or self.max_accel > 0,
            "reference.lead",
            "makes up for the prefilter's lag with the shaped reference's velocity and "
            "acceleration: it needs reference.max_accel > 0",
            self.lead,
        )
        if self.order is not None:
            require(
                isinstance(self.order, int) and 1 <= self.order <= 8,
                "reference.order",
                "must be None or an integer in 1..8 (and >= n)",
                self.order,
            )


@dataclass(frozen=True)
class FilterParameters:
    """The low-pass filters ``1/(1 + theta s)`` of (16)-(18)."""

    theta: float = _param(0.005, "Filter time constant theta of (16)", "s")
    order: int = _param(
        2,
        "Stages of 1/(1 + theta s) in cascade: 1 is the paper's (16); 2 attenuates the "
        "observer's noise in d(z_n)/dt (README, departures)",
    )
    start: str = _param(
        "rest",
        "Initial filter states: 'rest' (the first samples, as if at rest before t_0) or "
        "'zero' (as printed after (16); breaks Lemma 1 while the filters settle)",
        choices=FILTER_STARTS,
    )
    zdot_source: str = _param(
        "filter",
        "Source of d(z_n)/dt in Psi: 'filter' ((z_n - z_n,theta)/theta, (16)) or "
        "'differentiator' (the filtered z_hat_{n+1})",
        choices=ZDOT_SOURCES,
    )

    def __post_init__(self) -> None:
        require_number("filter.theta", self.theta, minimum=0, strict=True)
        require(self.order in (1, 2, 3), "filter.order", "must be 1, 2 or 3", self.order)
        require_choice("filter.start", self.start, FILTER_STARTS)
        require_choice("filter.zdot_source", self.zdot_source, ZDOT_SOURCES)


@dataclass(frozen=True)
class EstimatorParameters:
    """The identification law (20)-(26), the composite adaptive law (43) and the prior model.

    The paper's ``beta`` has three jobs (gain of ``F`` in (20), forgetting rate of ``P``,
    ``Q`` in (21), weight of ``S`` in (43)); each has its own parameter here.

    The prior model is what is known before the run: ``1/B_n ~ inv_b_init`` and
    ``A_n/B_n ~ sum_i a_over_b_init[i] z_i``. The approximator learns the difference from it
    (it starts at zero), and ``ridge`` is the weight of the prior in the least-squares
    solution (``(P + ridge I)^-1 (Q + ridge W_0)``), so that directions of ``W`` that the
    run does not excite stay at the prior instead of drifting.
    """

    beta_f: float = _param(1.0, "Gain beta of F in (20)")
    gamma: float = _param(1.0, "Normalisation gamma of F in (20)")
    ell: float = _param(0.01, "Forgetting rate of P and Q in (21) (the paper's beta)", "1/s")
    beta_s: float = _param(1e3, "Weight of S in the adaptive law (43) (the paper's beta)")
    gain: float = _param(
        0.1, "Adaptation gain Gamma of dW/dt = Gamma (Phi nu - beta_s S), (43)", "1/s"
    )
    inv_b_init: float = _param(
        HYDRAULIC_INV_B, "Prior 1/B_n: the initial constant term of w1", "u/(y/s^n)"
    )
    a_over_b_init: tuple[float, ...] | None = _param(
        None,
        "Prior A_n/B_n = sum_i a_i z_i: coefficients a_1..a_n; None: the paper's hydraulic "
        "plant for n = 3, zero otherwise",
    )
    w_norm_max: float = _param(1e8, "Bound on |W_hat|: beyond it the controller reports divergence")
    law: str = _param(
        "least_squares",
        "S-part of (43): gradient (the paper's -beta_s S) or least_squares "
        "(-beta_s (P + ridge I)^-1 S)",
        choices=ESTIMATOR_LAWS,
    )
    ridge: float = _param(
        1e-6, "Weight rho of the prior W_0 in S + rho (W - W_0) (sigma-modification)"
    )
    inv_b_min: float = _param(
        0.0, "Lower bound 1/B_max onto which the identified 1/B_n is projected", "u/(y/s^n)"
    )
    inv_b_max: float = _param(
        math.inf, "Upper bound 1/B_min onto which the identified 1/B_n is projected", "u/(y/s^n)"
    )

    def __post_init__(self) -> None:
        for name in ("beta_f", "gamma", "ell", "gain", "w_norm_max", "ridge"):
            require_number(f"estimator.{name}", getattr(self, name), minimum=0, strict=True)
        require_choice("estimator.law", self.law, ESTIMATOR_LAWS)
        require(
            math.isfinite(self.beta_s) and self.beta_s >= 0,
            "estimator.beta_s",
            "must be a finite number >= 0",
            self.beta_s,
        )
        require_number("estimator.inv_b_init", self.inv_b_init)
        if self.a_over_b_init is not None:
            prior = tuple(float(v) for v in self.a_over_b_init)
            object.__setattr__(self, "a_over_b_init", prior)
            for i, v in enumerate(prior, start=1):
                require_number(f"estimator.a_over_b_init[{i}]", v)
        require(
            isinstance(self.inv_b_min, (int, float, np.floating))
            and math.isfinite(self.inv_b_min)
            and self.inv_b_min >= 0,
            "estimator.inv_b_min",
            "must be a finite number >= 0",
            self.inv_b_min,
        )
        require(
            isinstance(self.inv_b_max, (int, float, np.floating))
            and not math.isnan(self.inv_b_max)
            and self.inv_b_max > self.inv_b_min,
            "estimator.inv_b_max",
            "must be > estimator.inv_b_min",
            self.inv_b_max,
        )

    def a_over_b(self, n: int) -> tuple[float, ...]:
        """The prior ``a_1 .. a_n`` for order ``n`` (explicit, or the default's)."""
        if self.a_over_b_init is None:
            return HYDRAULIC_A_OVER_B if n == len(HYDRAULIC_A_OVER_B) else (0.0,) * n
        if len(self.a_over_b_init) != n:
            raise InputError(
                f"estimator.a_over_b_init must have n = {n} entries, got {len(self.a_over_b_init)}"
            )
        return self.a_over_b_init


@dataclass(frozen=True)
class ControlParameters:
    """The control law (41), corrected (note 2), and the saturation of ``u``."""

    k: float = _param(2.0, "Gain k on the scaled filtered error nu/sigma_n in (41)")
    Lambda: tuple[float, ...] | None = _param(
        None, "Hurwitz coefficients Lambda_1..Lambda_{n-1} of (33); None: from error_pole"
    )
    error_pole: float = _param(
        150.0, "Repeated root -p of Lambda_1 + .. + s^(n-1) when Lambda is None", "rad/s"
    )
    u_min: float = _param(-math.inf, "Lower saturation limit of u", "u")
    u_max: float = _param(math.inf, "Upper saturation limit of u", "u")

    def __post_init__(self) -> None:
        require_number("control.k", self.k, minimum=0, strict=True)
        require_number("control.error_pole", self.error_pole, minimum=0, strict=True)
        if self.Lambda is not None:
            lam = tuple(float(v) for v in self.Lambda)
            object.__setattr__(self, "Lambda", lam)
            for i, v in enumerate(lam, start=1):
                require_number(f"control.Lambda[{i}]", v)
            require(is_hurwitz(lam), "control.Lambda", "must be Hurwitz", lam)
        for name in ("u_min", "u_max"):
            v = getattr(self, name)
            require(not math.isnan(v), f"control.{name}", "must not be NaN", v)
        require(self.u_min < self.u_max, "control.u_min", "must be < control.u_max", self.u_min)

    def coefficients(self, n: int) -> tuple[float, ...]:
        """``Lambda`` for order ``n`` (explicit, or from ``error_pole``)."""
        if self.Lambda is None:
            return hurwitz_from_pole(n, self.error_pole)
        if len(self.Lambda) != n - 1:
            raise InputError(
                f"control.Lambda must have n-1 = {n - 1} entries, got {len(self.Lambda)}"
            )
        return self.Lambda


@dataclass(frozen=True)
class ScalingParameters:
    """Scales of the MTN inputs and the control channel (notes, section 3).

    ``z_s / sigma_s`` enter the basis with ``sigma_i = y_scale * rate^(i-1)`` unless
    ``z_scale`` is given, ``dz_n/dt`` is divided by ``sigma_{n+1} = y_scale * rate^n``
    and the weights act on ``u / u_scale``.
    """

    y_scale: float = _param(1.0, "Scale of the output y", "y")
    rate: float = _param(100.0, "Ratio of successive derivative scales", "1/s")
    z_scale: tuple[float, ...] | None = _param(
        None, "Explicit scales sigma_1..sigma_{n+1} of z_1..z_n and dz_n/dt"
    )
    u_scale: float = _param(
        HYDRAULIC_INV_B * 1e6,
        "Scale of the control input u (default sigma_{n+1}/B_n of the paper's plant, so that "
        "the scaled 1/B_n is 1 and the nu-loop pole is k * rate)",
        "u",
    )

    def __post_init__(self) -> None:
        require_number("scaling.y_scale", self.y_scale, minimum=0, strict=True)
        require_number("scaling.rate", self.rate, minimum=0, strict=True)
        require_number("scaling.u_scale", self.u_scale, minimum=0, strict=True)
        if self.z_scale is not None:
            zs = tuple(float(v) for v in self.z_scale)
            object.__setattr__(self, "z_scale", zs)
            for i, v in enumerate(zs, start=1):
                require_number(f"scaling.z_scale[{i}]", v, minimum=0, strict=True)

    def sigmas(self, n: int) -> tuple[float, ...]:
        """``sigma_1 .. sigma_{n+1}``."""
        if self.z_scale is None:
            return tuple(self.y_scale * self.rate**i for i in range(n + 1))
        if len(self.z_scale) != n + 1:
            raise InputError(
                f"scaling.z_scale must have n+1 = {n + 1} entries, got {len(self.z_scale)}"
            )
        return self.z_scale


@dataclass(frozen=True)
class MTNParameters:
    """All tuning of the MTN controller, grouped by the part of the paper it belongs to."""

    sample_time: float = _param(1e-4, "Controller sample time h", "s")
    differentiator: DifferentiatorParameters = field(default_factory=DifferentiatorParameters)
    reference: ReferenceParameters = field(default_factory=ReferenceParameters)
    filter: FilterParameters = field(default_factory=FilterParameters)
    estimator: EstimatorParameters = field(default_factory=EstimatorParameters)
    control: ControlParameters = field(default_factory=ControlParameters)
    scaling: ScalingParameters = field(default_factory=ScalingParameters)
    approximator: ApproximatorParameters = field(default_factory=ApproximatorParameters)

    def __post_init__(self) -> None:
        require_number("sample_time", self.sample_time, minimum=0, strict=True)
        groups = {
            "differentiator": DifferentiatorParameters,
            "reference": ReferenceParameters,
            "filter": FilterParameters,
            "estimator": EstimatorParameters,
            "control": ControlParameters,
            "scaling": ScalingParameters,
            "approximator": ApproximatorParameters,
        }
        for name, cls in groups.items():
            require(isinstance(getattr(self, name), cls), name, f"must be a {cls.__name__}", None)
        est = self.estimator
        # Explicit Euler of the S-term of (43) is stable when h*Gamma*beta_s*lambda_max(M) < 2,
        # with M = P for the gradient law, lambda_max(P) <= beta_f / ell by (20)-(21), and
        # M = (P + ridge I)^-1 P, lambda_max(M) < 1, for the least-squares law.
        if est.law == "gradient":
            bound = self.sample_time * est.gain * est.beta_s * est.beta_f / est.ell
            what = "h*gain*beta_s*beta_f/ell"
        else:
            bound = self.sample_time * est.gain * est.beta_s
            what = "h*gain*beta_s"
        require(
            bound < 2.0,
            "estimator.gain",
            f"too large for sample_time: {what} = {bound:.3g} must be < 2",
            est.gain,
        )

    def replace(self, changes: Mapping[str, Any]) -> MTNParameters:
        """A validated copy with ``{dotted_name: value}`` changes, e.g. ``{"estimator.gain":
        0.1}``: the names of :func:`iter_parameters`, which are the FMU's parameter names."""
        known = {name for name, _, _ in iter_parameters(self)}
        top: dict[str, Any] = {}
        groups: dict[str, dict[str, Any]] = {}
        for name, value in changes.items():
            if name not in known:
                raise InputError(f"unknown parameter {name!r}")
            group, _, leaf = name.rpartition(".")
            if group:
                groups.setdefault(group, {})[leaf] = value
            else:
                top[name] = value
        for group, leaves in groups.items():
            top[group] = dataclasses.replace(getattr(self, group), **leaves)
        return dataclasses.replace(self, **top)

    def check_structure(self, structure: ControllerStructure) -> None:
        """Raise ``ValueError`` if vector parameters do not fit the order ``n``."""
        n = structure.n
        if self.reference.order is not None and self.reference.order < n:
            raise InputError(f"reference.order must be >= n = {n}, got {self.reference.order}")
        self.control.coefficients(n)
        self.scaling.sigmas(n)
        self.estimator.a_over_b(n)
        gains = self.differentiator.gains
        if gains is not None and len(gains) != n + 1:
            raise InputError(
                f"differentiator.gains must have n+1 = {n + 1} entries, got {len(gains)}"
            )


def iter_parameters(record: object, prefix: str = "") -> Iterator[tuple[str, Any, dict[str, Any]]]:
    """Yield ``(dotted_name, value, metadata)`` for every leaf field of a parameter record."""
    for f in fields(record):  # type: ignore[arg-type]
        value = getattr(record, f.name)
        name = f"{prefix}{f.name}"
        if hasattr(value, "__dataclass_fields__"):
            yield from iter_parameters(value, prefix=f"{name}.")
        else:
            yield name, value, dict(f.metadata)
