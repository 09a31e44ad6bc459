"""``HydraulicServo.fmu``: the plant (53) as an FMI 2.0 co-simulation slave, and the table of
its native twin (:func:`native_plant_model`, C99 in ``controller_fmu/native/src/plant``).

Input ``u``; outputs ``y`` (= ``x[1]``, piston displacement) and ``x[1]``..``x[3]``;
the physical constants of :class:`~plant_models.HydraulicParameters` as parameters with
units, and the initial state ``x0[1]``..``x0[3]``. Each ``doStep`` is the exact
zero-order-hold solution over the step, so the result does not depend on the
communication step beyond the hold on ``u``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from controller_fmu.export import DefaultExperimentSpec, FmuSpec, FmuVariable
from controller_fmu.native.generate import NativeModel

# PythonFMU finds the slave class by the text "class <Name>(Fmi2Slave):" in this file.
from controller_fmu.slave_base import TableSlave as Fmi2Slave
from mtn_fmu.errors import InputError
from plant_models.hydraulic import HydraulicParameters, HydraulicServo

MODEL_IDENTIFIER = "HydraulicServo"

_UNITS = {
    "m": "kg",
    "k_s": "N/m",
    "c": "N.s/m",
    "V_t": "m3",
    "beta_e": "Pa",
    "omega": "m2",
    "C_t": "m3/(s.Pa)",
    "chi": "",
}
_TEXT = {
    "m": "Load mass",
    "k_s": "Spring coefficient",
    "c": "Damping coefficient",
    "V_t": "Total cylinder volume",
    "beta_e": "Bulk modulus of the fluid",
    "omega": "Effective piston area",
    "C_t": "Total leakage coefficient",
    "chi": "Servo-valve conversion ratio (input to flow)",
}
_STATE_TEXT = ("piston displacement", "piston velocity", "pressure term of (53)")


def plant_spec(options: dict[str, Any] | None = None) -> FmuSpec:
    """The variable table of the hydraulic plant FMU."""
    defaults = HydraulicParameters()
    variables = [
        FmuVariable(
            "u", "Real", "input", "continuous", 0.0, "Servo-valve input, held over the step"
        ),
        # the outputs are the state after the step: no direct feedthrough from u
        FmuVariable(
            "y",
            "Real",
            "output",
            "continuous",
            None,
            "Measured output y = x[1]",
            "m",
            dependencies=(),
        ),
    ]
    units = ("m", "m/s", "m/s2")
    variables += [
        FmuVariable(
            f"x[{i}]",
            "Real",
            "output",
            "continuous",
            None,
            _STATE_TEXT[i - 1],
            units[i - 1],
            dependencies=(),
        )
        for i in range(1, 4)
    ]
    variables += [
        FmuVariable(
            f.name,
            "Real",
            "parameter",
            "fixed",
            getattr(defaults, f.name),
            _TEXT[f.name],
            _UNITS[f.name],
            f.name,
        )
        for f in dataclasses.fields(HydraulicParameters)
    ]
    variables += [
        FmuVariable(
            f"x0[{i}]",
            "Real",
            "parameter",
            "fixed",
            0.0,
            f"Initial {_STATE_TEXT[i - 1]}",
            units[i - 1],
            "x0",
        )
        for i in range(1, 4)
    ]
    return FmuSpec(
        model_identifier=MODEL_IDENTIFIER,
        description="Servo-hydraulic plant of Sun et al. (2023), equation (53), exact ZOH steps",
        variables=tuple(variables),
        slave_module="plant_models.hydraulic_fmu",
        experiment=DefaultExperimentSpec(0.0, 10.0, 1e-4),
    )


def native_plant_model() -> NativeModel:
    """The native hydraulic plant (53): the table of :func:`plant_spec`, compiled from the
    C model ``plant`` of :data:`controller_fmu.native.generate.SOURCE_DIR`."""
    spec = plant_spec()
    spec = dataclasses.replace(
        spec,
        description=spec.description + "; native C99 implementation (no Python needed)",
        build_options={**spec.build_options, "implementation": "native-c99"},
    )
    return NativeModel(spec=spec, directory="plant", constants={}, families=("x", "x0"))


class HydraulicServoSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave around :class:`plant_models.HydraulicServo`."""

    @classmethod
    def make_spec(cls, options: dict[str, Any]) -> FmuSpec:
        return plant_spec(options)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        vr = self.vr
        self._u = vr["u"]
        # y, x[1], x[2], x[3] are contiguous in the table
        self._outputs = slice(vr["y"], vr["x[3]"] + 1)
        self.plant: HydraulicServo | None = None

    def build_model(self, values: dict[str, Any]) -> None:
        params = HydraulicParameters(
            **{f.name: values[f.name] for f in dataclasses.fields(HydraulicParameters)}
        )
        x0 = np.array([values[f"x0[{i}]"] for i in range(1, 4)])
        self.plant = HydraulicServo(params, x0)
        self._write_outputs()

    def advance(self, current_time: float, step_size: float) -> None:
        u = self.values[self._u]
        if not math.isfinite(u):
            raise InputError(f"non-finite input u = {u!r}")
        before = self.plant.state.copy()
        self.plant.step(u, step_size)
        if not np.all(np.isfinite(self.plant.state)):  # e.g. a step of 1e300 s: refused
            self.plant.state = before
            raise InputError(
                f"the plant state would not be finite after a step of {step_size!r} s (u = {u!r})"
            )
        self._write_outputs()

    def _write_outputs(self) -> None:
        x1, x2, x3 = self.plant.state.tolist()
        self.values[self._outputs] = [x1, x1, x2, x3]

    def model_state(self) -> bytes:
        return self.plant.state.astype("<f8").tobytes()

    def model_built(self) -> bool:
        return self.plant is not None

    def restore_model_state(self, data: bytes) -> None:
        state = np.frombuffer(data, dtype="<f8") if len(data) == 24 else np.empty(0)
        if state.shape != (3,) or not np.all(np.isfinite(state)):
            raise InputError("the plant state must be 3 finite float64 values")
        self.plant.state = state.copy()
        self._write_outputs()
