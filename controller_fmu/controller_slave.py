"""The controller FMU's slave: registers the table's variables, delegates to the core.

Timing, as a discrete block of sample time ``h`` (``sample_time``): the sample instants
are ``t_0 + j h`` from the experiment's start time ``t_0``. The ``doStep(t, H)`` whose
interval ``[t, t + H)`` holds a sample instant takes a sample: it reads ``y`` and
``y_ref`` at ``t``, the communication point at or just before the instant, and sets
``u`` (and the other outputs), meant to be held by the plant from ``t``. The other steps
hold the outputs. So any communication step ``H <= h``, aligned or not, regular or not,
runs the controller once per sample instant (at ``H = h``: one sample per step, as
before). The rule needs no memory of earlier steps, so a master that restores a state or
restarts its time is served the same way. A communication point up to
:data:`~controller_fmu.variables.SAMPLE_TOLERANCE` ``h`` after an instant counts as at it
(a master's rounded time). A step longer than ``h`` is refused
(:func:`~controller_fmu.variables.coarse_step_message`). A master that steps the
controller before the plant at each communication point (Gauss-Seidel, as the project's
runner does) adds no delay; a master that steps both in parallel adds one step.
"""

from __future__ import annotations

import math
from typing import Any

# PythonFMU finds the slave class by the text "class <Name>(Fmi2Slave):" in this file, so
# the project's base class is imported under that name.
from controller_fmu.slave_base import TableSlave as Fmi2Slave
from controller_fmu.variables import (
    SAMPLE_TOLERANCE,
    coarse_step_message,
    controller_spec,
    parameters_from_file_values,
    parameters_from_values,
)
from mtn_fmu.controller import ControllerState, MTNController
from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ControllerStructure


class MTNControllerSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave around :class:`mtn_fmu.MTNController`."""

    @classmethod
    def make_spec(cls, options: dict[str, Any]):
        structure = _structure(options)
        start = options.get("start_values")
        params = parameters_from_file_values(start, structure) if start else None
        return controller_spec(structure, params)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.structure = ControllerStructure(**self.spec.build_options)
        self.controller: MTNController | None = None
        self.start_time = 0.0  # t_0 of the sample instants (setupExperiment's)
        vr, n = self.vr, self.structure.n
        self._in = (vr["y"], vr["y_ref"])
        self._ders = [vr[f"y_ref_der[{i}]"] for i in range(1, n + 1)]
        # the outputs are contiguous in the table: one slice assignment per step
        self._outputs = slice(vr["u"], vr["saturated"] + 1)
        expected = ["u", *(f"z_hat[{i}]" for i in range(1, n + 2))]
        expected += [*(f"x_d[{i}]" for i in range(1, n + 2))]
        expected += ["e", "nu", "inv_b_hat", "a_over_b_hat", "w_norm", "saturated"]
        names = [v.name for v in self.spec.variables[self._outputs]]
        if names != expected:
            raise RuntimeError(f"controller output table out of order: {names}")
        self._write_outputs(None)

    def setup_experiment(
        self, start_time: float, stop_time: float | None, tolerance: float | None
    ) -> None:
        self.start_time = float(start_time)

    def build_model(self, values: dict[str, Any]) -> None:
        self.controller = MTNController(
            self.structure, parameters_from_values(values, self.structure)
        )
        self._external = self.controller.params.reference.mode == "external"

    def retune(self, values: dict[str, Any]) -> None:
        if self.controller is None:  # initialisation had failed: try building again
            self.build_model(values)
            self.failure = None
            return
        self.controller.set_parameters(parameters_from_values(values, self.structure))

    def advance(self, current_time: float, step_size: float) -> None:
        ctrl = self.controller
        if not (math.isfinite(current_time) and math.isfinite(step_size)):
            raise InputError("the communication point and step must be finite")
        if not step_size > 0.0:
            raise InputError(f"the communication step must be > 0, got {step_size!r} s")
        refused = coarse_step_message(step_size, ctrl.h)
        if refused:
            raise InputError(refused)
        # a sample instant t_0 + j h in [t, t + H) (one at most): sample now, else hold (in
        # float64 as the native FMU computes it)
        position = (current_time - self.start_time) / ctrl.h
        first = float(math.ceil(position - SAMPLE_TOLERANCE))
        if not first < position + step_size / ctrl.h - SAMPLE_TOLERANCE:
            return  # between samples: the outputs are held
        values = self.values
        y, y_ref = values[self._in[0]], values[self._in[1]]
        ders = tuple(values[i] for i in self._ders) if self._external else None
        ctrl.step(y, y_ref, ders)
        self._write_outputs(ctrl.outputs)

    def _write_outputs(self, out) -> None:
        if out is None:
            n = self.structure.n
            self.values[self._outputs] = [0.0] * (2 * n + 8) + [False]
            return
        self.values[self._outputs] = [
            out.u,
            *out.z_hat,
            *out.x_d,
            out.e,
            out.nu,
            out.inv_b_hat,
            out.a_over_b_hat,
            out.w_norm,
            out.saturated,
        ]

    def model_state(self) -> bytes:
        return self.controller.get_state().to_bytes()

    def model_built(self) -> bool:
        return self.controller is not None

    def restore_model_state(self, data: bytes) -> None:
        self.controller.set_state(ControllerState.from_bytes(data))
        self._write_outputs(self.controller.outputs)


def _structure(options: dict[str, Any]) -> ControllerStructure:
    keys = ("n", "t", "approximator", "centres", "hidden")
    return ControllerStructure(**{k: options[k] for k in keys if k in options})
