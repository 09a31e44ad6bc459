"""The variable table of ``MTNController.fmu``, derived from the core's parameter records.

Inputs and outputs are listed here once; every tuning parameter comes from the metadata of
:class:`mtn_fmu.MTNParameters` (description, unit, default), flattened to dotted names
(``filter.theta``, ``control.Lambda[1]``). Vector parameters are exposed element by element
with their resolved defaults; the alternatives that only serve to derive them in Python
(``control.error_pole``, ``scaling.y_scale``, ``scaling.rate``, ``differentiator.gains``)
are not FMU parameters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from controller_fmu.export import (
    DefaultExperimentSpec,
    FmuSpec,
    FmuVariable,
    enumeration_value,
)
from mtn_fmu.controller import MTNController
from mtn_fmu.errors import InputError
from mtn_fmu.parameters import (
    ControllerStructure,
    MTNParameters,
    iter_parameters,
)

__all__ = [
    "MODEL_IDENTIFIER",
    "SAMPLE_TOLERANCE",
    "coarse_step_message",
    "controller_spec",
    "parameter_values",
    "parameters_from_file_values",
    "parameters_from_values",
]

MODEL_IDENTIFIER = "MTNController"

#: A communication point this fraction of ``sample_time`` or less after a sample instant
#: counts as at it (the step that starts there takes the sample), and a step this much
#: longer than ``sample_time`` is taken: a master's time may carry rounding (``t += H``
#: drifts by ~1e-10 s over 1e5 steps). Both the Python and the native controller FMU use it.
SAMPLE_TOLERANCE = 1e-3


def coarse_step_message(step_size: float, sample_time: float) -> str | None:
    """Why a communication step ``step_size`` longer than ``sample_time`` is refused, or
    ``None`` when the controller can take it.

    The controller samples ``y`` once per ``sample_time`` (at the communication point at
    or just before each sample instant); a longer step would hold ``y`` over several
    samples, which the design does not take (measured with the native FMUs, 1 s step:
    RMSE 0.0857 at ``h``, 0.1157 at ``2 h`` with MAE 3.5 times larger, divergence at
    14.5 ms at ``5 h``). The Python FMU, the native FMUs and ``mtn-fmu cosim`` (before
    ``t = 0``) give this message.
    """
    if step_size <= sample_time * (1.0 + SAMPLE_TOLERANCE):
        return None
    return (
        f"communication step {step_size!r} s is longer than sample_time = {sample_time!r} s "
        f"({step_size / sample_time:.3g} samples): the controller samples y once per "
        f"sample_time and cannot hold it over several samples; use a communication step "
        f"<= {sample_time!r} s, or a controller designed for {step_size!r} s "
        f"(mtn-fmu tune --sample-time {step_size!r}, or mtn-fmu build --parameters "
        f"FILE.toml with sample_time = {step_size!r})"
    )


#: Parameters that exist only to derive another in Python; the FMU exposes the result.
NOT_EXPOSED = ("differentiator.gains", "control.error_pole", "scaling.y_scale", "scaling.rate")


def _io_variables(n: int) -> list[FmuVariable]:
    out = [
        FmuVariable("y", "Real", "input", "continuous", 0.0, "Measured plant output y = x_1"),
        FmuVariable("y_ref", "Real", "input", "continuous", 0.0, "Reference y_ref to track"),
    ]
    out += [
        FmuVariable(
            f"y_ref_der[{i}]",
            "Real",
            "input",
            "continuous",
            0.0,
            f"Derivative {i} of y_ref (read only when reference.mode = 'external')",
        )
        for i in range(1, n + 1)
    ]
    out.append(
        FmuVariable("u", "Real", "output", "discrete", None, "Control input, held over the step")
    )
    out += [
        FmuVariable(
            f"z_hat[{i}]",
            "Real",
            "output",
            "discrete",
            None,
            f"Differentiator estimate of d^{i - 1}y/dt^{i - 1}" if i > 1 else "Estimate of y",
        )
        for i in range(1, n + 2)
    ]
    out += [
        FmuVariable(
            f"x_d[{i}]",
            "Real",
            "output",
            "discrete",
            None,
            f"Reference derivative {i - 1} (x_d[1] = filtered y_ref)",
        )
        for i in range(1, n + 2)
    ]
    out += [
        FmuVariable("e", "Real", "output", "discrete", None, "Tracking error y - x_d[1]"),
        FmuVariable("nu", "Real", "output", "discrete", None, "Filtered error nu_hat of (35)"),
        FmuVariable("inv_b_hat", "Real", "output", "discrete", None, "Identified 1/B_n"),
        FmuVariable("a_over_b_hat", "Real", "output", "discrete", None, "Identified A_n/B_n"),
        FmuVariable("w_norm", "Real", "output", "discrete", None, "Norm of the weights |W_hat|"),
        FmuVariable(
            "saturated", "Boolean", "output", "discrete", None, "u was clipped to its limits"
        ),
    ]
    # No direct feedthrough: every output is computed in doStep from the inputs at the
    # step's start and held until the next doStep; setting y or y_ref changes none.
    return [dataclasses.replace(v, dependencies=()) if v.causality == "output" else v for v in out]


def _resolved_vectors(n: int, params: MTNParameters) -> dict[str, tuple[float, ...]]:
    return {
        "control.Lambda": params.control.coefficients(n),
        "scaling.z_scale": params.scaling.sigmas(n),
        "estimator.a_over_b_init": params.estimator.a_over_b(n),
    }


def _parameter_variables(
    structure: ControllerStructure, params: MTNParameters
) -> list[FmuVariable]:
    n = structure.n
    vectors = _resolved_vectors(n, params)
    out = []
    for name, value, meta in iter_parameters(params):
        if name in NOT_EXPOSED:
            continue
        description, unit = meta.get("description", ""), _fmi_unit(meta.get("unit", ""))
        if name in vectors:
            for i, element in enumerate(vectors[name], start=1):
                out.append(
                    FmuVariable(
                        f"{name}[{i}]",
                        "Real",
                        "parameter",
                        _variability(name),
                        element,
                        f"{description} (element {i})",
                        "",
                        name,
                    )
                )
            continue
        if name == "reference.order":
            value = params.reference.order or n + 1
        # the kind is the default's (a tuned value may be an int where a float is due); a
        # choice from a fixed set (its field's ``choices``) is an enumeration of its names
        kind = _kind(_DEFAULTS[name])
        items: tuple[str, ...] = tuple(meta.get("choices", ()))
        if kind == "String" and items:
            kind = "Enumeration"
        if kind == "Real":
            value = float(value)
        out.append(
            FmuVariable(
                name,
                kind,
                "parameter",
                _variability(name),
                value,
                description,
                unit,
                name,
                items=items if kind == "Enumeration" else (),
            )
        )
    return out


_DEFAULTS = {name: value for name, value, _ in iter_parameters(MTNParameters())}
_DEFAULTS["reference.order"] = 0  # an integer (None means n + 1)


def _kind(value: Any) -> str:
    return (
        "Boolean"
        if isinstance(value, bool)
        else "Integer"
        if isinstance(value, int)
        else "String"
        if isinstance(value, str)
        else "Real"
    )


def _variability(name: str) -> str:
    """``tunable`` (changeable between steps) unless the parameter shapes the state."""
    return "fixed" if name in MTNController.STATE_DEFINING else "tunable"


def _fmi_unit(unit: str) -> str:
    # only physical units go into the model description; symbolic ones stay in the text
    return unit if unit in ("s", "rad/s", "1/s") else ""


def controller_spec(
    structure: ControllerStructure | None = None, params: MTNParameters | None = None
) -> FmuSpec:
    """The whole table of the controller FMU for a build-time ``structure``; the parameters'
    start values are ``params`` (default: the package defaults), e.g. a tuned setup."""
    structure = structure or ControllerStructure()
    tuned = params is not None
    defaults = params if params is not None else MTNParameters()
    defaults.check_structure(structure)
    config = {}
    if tuned:
        config["start_values"] = parameter_values(defaults, structure, changed=True)
    return FmuSpec(
        model_identifier=MODEL_IDENTIFIER,
        description=(
            "Adaptive MTN output-feedback tracking controller (Sun et al., Appl. Sci. 13 "
            f"(2023) 12864), n = {structure.n}, t = {structure.t}, "
            f"approximator = {structure.approximator} ({structure.terms} regressor terms)"
            + ("; parameters' start values tuned" if tuned and config["start_values"] else "")
        ),
        config=config,
        variables=tuple(_io_variables(structure.n) + _parameter_variables(structure, defaults)),
        slave_module="controller_fmu.controller_slave",
        experiment=DefaultExperimentSpec(0.0, 10.0, defaults.sample_time),
        build_options={
            "n": structure.n,
            "t": structure.t,
            "approximator": structure.approximator,
            "centres": structure.centres,
            "hidden": structure.hidden,
        },
    )


def parameters_from_values(values: dict[str, Any], structure: ControllerStructure) -> MTNParameters:
    """Build (and so validate) :class:`MTNParameters` from the FMU's parameter values (an
    enumeration's by its integer, as the FMU holds it, or by its item name)."""
    changes: dict[str, Any] = {}
    for var in controller_spec(structure).variables:
        if var.causality != "parameter":
            continue
        value = values[var.name]
        if var.items:  # the core's choice is the item's name
            value = var.items[enumeration_value(var.name, var.item_values(), value) - 1]
        if var.name != var.target:  # an element of a vector parameter, in order
            changes[var.target] = (*changes.get(var.target, ()), float(value))
            continue
        if "." not in var.target and isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"{var.target} must be finite, got {value!r}")
        changes[var.target] = value
    params = MTNParameters().replace(changes)
    params.check_structure(structure)
    return params


def parameter_values(
    params: MTNParameters, structure: ControllerStructure | None = None, *, changed: bool = False
) -> dict[str, Any]:
    """The FMU's parameter values for ``params``: ``{variable name: value}``, vectors by
    element (``control.Lambda[1]``), the inverse of :func:`parameters_from_values`.

    With ``changed=True`` only the values that differ from the FMU's start values."""
    structure = structure or ControllerStructure()
    params.check_structure(structure)
    vectors = _resolved_vectors(structure.n, params)
    leaves = {name: value for name, value, _ in iter_parameters(params)}
    out: dict[str, Any] = {}
    for var in controller_spec(structure).variables:
        if var.causality != "parameter":
            continue
        if var.name != var.target:
            index = int(var.name[len(var.target) + 1 : -1]) - 1
            value: Any = vectors[var.target][index]
        elif var.target == "reference.order":
            value = params.reference.order or structure.n + 1
        else:
            value = leaves[var.target]
        if not changed or value != var.start:
            out[var.name] = value
    return out


def parameters_from_file_values(
    values: dict[str, Any], structure: ControllerStructure
) -> MTNParameters:
    """:func:`parameters_from_values` for a partial set of values (a parameters file, the
    tuned start values): the others at their defaults. ``ValueError`` names an unknown
    variable or a bad value."""
    table = {v.name: v for v in controller_spec(structure).variables if v.causality == "parameter"}
    unknown = [name for name in values if name not in table]
    if unknown:
        raise InputError(
            f"not a parameter of the controller ({structure.n=}, {structure.t=}): "
            + ", ".join(map(repr, unknown))
        )
    full = {name: var.start for name, var in table.items()}
    for name, value in values.items():
        kind = table[name].type
        if kind == "Real" and not isinstance(value, bool) and isinstance(value, (int, float)):
            value = float(value)
        full[name] = value
    return parameters_from_values(full, structure)
