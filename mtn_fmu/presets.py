"""Named controller setups: the shipped default, and the one it replaced.

A :class:`Preset` is a build-time structure and the parameter values that differ from the
package defaults, by their dotted (= FMU) names. ``mtn-fmu margins --preset NAME`` takes
them by name, so that a margins table can show the default beside what came before it,
measured the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ControllerStructure, FieldValue, MTNParameters

__all__ = ["PRESETS", "Preset", "preset"]


@dataclass(frozen=True)
class Preset:
    """A structure and the changes to :class:`~mtn_fmu.parameters.MTNParameters`."""

    name: str
    description: str
    structure: ControllerStructure
    changes: tuple[tuple[str, FieldValue], ...] = ()

    def __post_init__(self) -> None:
        self.parameters()  # validate on construction

    def parameters(self) -> MTNParameters:
        """The full, validated parameter record."""
        params = MTNParameters().replace(dict(self.changes))
        params.check_structure(self.structure)
        return params


#: ``default``: the package defaults (README, "The algorithm as implemented"): the linear
#: differentiator, the least-squares law with the prior model, degree 1. ``levant-v0.1``:
#: the defaults of version 0.1, the paper's finite-time differentiator (8) with ``L = 3e9``
#: and the gradient law of degree 3, hand-tuned on the nominal plant.
PRESETS: dict[str, Preset] = {
    "default": Preset("default", "the package defaults", ControllerStructure()),
    "levant-v0.1": Preset(
        "levant-v0.1",
        "the defaults of version 0.1: Levant's differentiator (8), gradient law, t = 3",
        ControllerStructure(t=3),
        (
            ("differentiator.kind", "levant"),
            ("differentiator.L", 3e9),
            ("estimator.law", "gradient"),
            ("estimator.gain", 0.01),
            ("estimator.ell", 1.0),
            ("estimator.ridge", 1e-9),
            ("estimator.inv_b_init", 2.0e-7),
            ("estimator.a_over_b_init", (0.0, 0.0, 0.0)),
            ("control.error_pole", 300.0),
            ("scaling.u_scale", 1.0),
        ),
    ),
}


def preset(name: str) -> Preset:
    """The preset called ``name``; ``ValueError`` naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from None
