"""The PythonFMU slave shared by the project's FMUs: variables from one table, no fatal errors.

A slave subclass only names its table (``make_spec``), builds its model from the parameter
values (``build_model``), advances it (``advance``) and saves and restores it
(``model_state``/``restore_model_state``). Everything FMI is here, once:

* values live in one list indexed by value reference; ``get_*``/``set_*`` read and write it;
* a bad parameter is reported at ``exitInitializationMode`` through the FMI logger and every
  later ``doStep`` returns ``fmi2Discard`` with the message; an exception from the model in
  ``doStep`` is logged and gives ``fmi2Discard``: PythonFMU turns an escaping exception
  into ``fmi2Fatal``, which would end the instance, so none escapes;
* the FMU state is a byte string (JSON with the values and the model's own state, floats
  written exactly, and a CRC-32 of the rest), so get/set and serialisation are the same
  object. A state that is not one of this FMU's (corrupt, truncated, of another FMU or
  another table) is refused field by field: logged in ``logStatusError``, the instance
  unchanged but refusing every step with the reason until a valid state is set or it is
  reset (PythonFMU's ``fmi2SetFMUstate`` cannot return an error status: an exception
  would be ``fmi2Fatal``).
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import zlib
from pathlib import Path
from typing import Any, ClassVar

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from controller_fmu.export import BUILD_CONFIG, LOG_CATEGORIES, FmuSpec, FmuVariable, format_start
from mtn_fmu.errors import InputError

__all__ = ["TableSlave"]

_PY_TYPES = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
_PYTHONFMU_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_STATE_TAG = "mtn-fmu-state-2"


def _access(var: FmuVariable) -> str:
    """The type a variable is got and set as: an enumeration as an Integer (FMI 2.0)."""
    return "Integer" if var.type == "Enumeration" else var.type


class TableSlave(Fmi2Slave):
    """Base of the project's slaves (see the module docstring)."""

    log_categories: ClassVar[dict[str, str]] = dict(LOG_CATEGORIES)

    # -- to be provided by a subclass ------------------------------------------------------

    @classmethod
    def make_spec(cls, options: dict[str, Any]) -> FmuSpec:
        raise NotImplementedError

    def build_model(self, values: dict[str, Any]) -> None:
        """Create the model from the parameter values; raise ``ValueError`` if invalid."""
        raise NotImplementedError

    def retune(self, values: dict[str, Any]) -> None:
        """Apply changed tunable parameters to the running model; raise if invalid."""
        raise NotImplementedError

    def advance(self, current_time: float, step_size: float) -> None:
        """Read inputs from ``self.values``, advance the model, write outputs back."""
        raise NotImplementedError

    def model_state(self) -> bytes:
        raise NotImplementedError

    def restore_model_state(self, data: bytes) -> None:
        raise NotImplementedError

    def model_built(self) -> bool:
        """Whether there is a model (a failed initialisation leaves none)."""
        raise NotImplementedError

    # -- plumbing ------------------------------------------------------------------------

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        options: dict[str, Any] = {}
        resources = kwargs.get("resources")
        if resources:
            config = Path(resources) / BUILD_CONFIG
            if config.is_file():
                options = json.loads(config.read_text("utf-8"))
        self.spec = self.make_spec(options)
        self.modelName = self.spec.model_identifier
        self.description = self.spec.description
        self.vr = self.spec.value_references()
        # outputs have no start; until the model computes them they read as zero; an
        # enumeration is held (and got and set) as its item's integer
        self.values: list[Any] = [
            _PY_TYPES[_access(v)]()
            if v.start is None
            else int(format_start(v))
            if v.items
            else v.start
            for v in self.spec.variables
        ]
        self._kinds = [_access(v) for v in self.spec.variables]
        self._settable = [v.causality in ("input", "parameter") for v in self.spec.variables]
        self._fixed = [v.variability == "fixed" for v in self.spec.variables]
        self._tunable = {i for i, v in enumerate(self.spec.variables) if v.variability == "tunable"}
        self._retune_pending = False
        self._of_kind = {
            kind: {i for i, k in enumerate(self._kinds) if k == kind} for kind in _PY_TYPES
        }
        self.initialised = False
        self._update_writable()
        self.failure: str | None = None
        for vr, var in enumerate(self.spec.variables):
            self._register(vr, var)

    def _register(self, vr: int, var: FmuVariable) -> None:
        cls = _PYTHONFMU_TYPES[_access(var)]
        values = self.values
        self.register_variable(
            cls(
                var.name,
                causality=Fmi2Causality[var.causality],
                variability=Fmi2Variability[var.variability],
                description=var.description,
                getter=lambda: values[vr],
                setter=lambda value: values.__setitem__(vr, value),
            ),
            nested=False,
        )

    def named_values(self) -> dict[str, Any]:
        return {v.name: self.values[i] for i, v in enumerate(self.spec.variables)}

    def report(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        category = {
            Fmi2Status.ok: "logEvents",
            Fmi2Status.warning: "logStatusWarning",
            Fmi2Status.discard: "logStatusDiscard",
            Fmi2Status.error: "logStatusError",
            Fmi2Status.fatal: "logStatusFatal",
        }[status]
        self.log(message, status, category)

    # values: one list, type-checked on the way in. Nothing raises into PythonFMU: its
    # wrapper turns an exception into fmi2Fatal, drops the instance, and crashes the host
    # at the instance's next call (measured with PythonFMU 0.7).

    def _get(self, kind: str, vrs: list[int]) -> list[Any]:
        values = self.values
        of_kind = self._of_kind[kind]
        if of_kind.issuperset(vrs):
            return [values[vr] for vr in vrs]
        zero = _PY_TYPES[kind]()
        for vr in vrs:
            if vr not in of_kind:
                self.report(f"valueReference {vr} is not of type {kind}; read as {zero!r}")
        return [values[vr] if vr in of_kind else zero for vr in vrs]

    def _set(self, kind: str, vrs: list[int], new: list[Any]) -> None:
        values = self.values
        writable = self._writable[kind]
        if (
            kind != "String"
            and writable.issuperset(vrs)
            and not (self.initialised and self._tunable.intersection(vrs))
        ):
            # the per-step path: inputs (and parameters before initialisation)
            for vr, value in zip(vrs, new, strict=True):
                values[vr] = value
            return
        convert = _PY_TYPES[kind]
        if kind == "String":  # a NULL string (PythonFMU passes None) is empty, as in C
            new = ["" if value is None else value for value in new]
        for vr, value in zip(vrs, new, strict=True):
            name = self.spec.variables[vr].name if 0 <= vr < len(values) else f"#{vr}"
            if vr not in writable:
                reason = (
                    "is a fixed parameter: set it before initialisation (or reset the FMU)"
                    if self.initialised and vr in self._of_kind[kind] and self._fixed[vr]
                    else f"cannot be set as {kind}"
                )
                self.report(f"{name} (valueReference {vr}) {reason}; ignored")
                continue
            values[vr] = convert(value)
            if self.initialised and vr in self._tunable:
                self._retune_pending = True

    def _update_writable(self) -> None:
        """Which value references each ``set_*`` may write in the current mode."""
        self._writable = {
            kind: {
                vr
                for vr in self._of_kind[kind]
                if self._settable[vr] and not (self.initialised and self._fixed[vr])
            }
            for kind in _PY_TYPES
        }

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get("Real", vrs)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get("Integer", vrs)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get("Boolean", vrs)

    def get_string(self, vrs: list[int]) -> list[str]:
        return self._get("String", vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set("Real", vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set("Integer", vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set("Boolean", vrs, values)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set("String", vrs, values)

    # life cycle

    def exit_initialization_mode(self) -> None:
        try:
            self.build_model(self.named_values())
        except Exception as exc:  # reported, not raised: raising would be fmi2Fatal
            self.failure = f"invalid parameters: {exc}"
            self.report(self.failure)
        else:
            self.report(f"{self.spec.model_identifier} initialised", Fmi2Status.ok)
        self.initialised = True
        self._update_writable()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self.initialised:
            self.report(
                "step refused: the FMU is not initialised (call exitInitializationMode first)",
                Fmi2Status.discard,
            )
            return False
        if self._retune_pending:
            try:
                self.retune(self.named_values())
            except Exception as exc:  # the model keeps its old parameters
                self.report(f"step refused: invalid parameters: {exc}", Fmi2Status.discard)
                return False
            self._retune_pending = False
            self.report("parameters retuned", Fmi2Status.ok)
        if self.failure is not None:
            self.report(f"step refused: {self.failure}", Fmi2Status.discard)
            return False
        try:
            self.advance(current_time, step_size)
        except Exception as exc:  # the state is unchanged; the master may retry or roll back
            self.report(f"step at t={current_time!r} refused: {exc}", Fmi2Status.discard)
            return False
        return True

    # FMU state: bytes, so that get/set and (de)serialisation are one and the same

    def _get_fmu_state(self) -> bytes:
        values = [
            {"inf": repr(v)} if isinstance(v, float) and not math.isfinite(v) else v
            for v in self.values
        ]
        blob = {
            "tag": _STATE_TAG,
            "model": self.spec.model_identifier,
            "values": values,
            "initialised": self.initialised,
            "failure": self.failure,
            "state": (
                base64.b64encode(self.model_state()).decode()
                if self.initialised and self.model_built()
                else None
            ),
        }
        # the checksum of the rest as json.dumps writes it (which json.loads reads back
        # unchanged), so that a changed digit is found, not only broken syntax
        blob["crc32"] = zlib.crc32(json.dumps(blob).encode())
        self.report("FMU state saved", Fmi2Status.ok)
        return json.dumps(blob).encode()

    def _parse_fmu_state(self, state: bytes) -> tuple[list[Any], dict[str, Any]]:
        """The values and the fields of a state from :meth:`_get_fmu_state`; ``ValueError``
        naming the problem if it is not one of this FMU's."""
        try:
            blob = json.loads(bytes(state).decode())
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            raise InputError(f"not a state of this FMU ({exc})") from None
        if not isinstance(blob, dict) or blob.get("tag") != _STATE_TAG:
            raise InputError("not a state of this FMU")
        if blob.get("model") != self.spec.model_identifier:
            raise InputError(f"a state of {blob.get('model')!r}, not {self.spec.model_identifier}")
        stored = blob.pop("crc32", None)
        if stored != zlib.crc32(json.dumps(blob).encode()):
            raise InputError("the state is corrupt (its CRC-32 does not match)")
        raw = blob.get("values")
        if not isinstance(raw, list) or len(raw) != len(self.values):
            raise InputError("state has a different number of variables")
        values = [self._state_value(vr, v) for vr, v in enumerate(raw)]
        if not isinstance(blob.get("initialised"), bool):
            raise InputError("the state's 'initialised' is not a boolean")
        if not (blob.get("failure") is None or isinstance(blob["failure"], str)):
            raise InputError("the state's 'failure' is not a string")
        model = blob.get("state")
        if model is None:  # no model: not initialised, or its initialisation failed
            if blob["initialised"] and blob["failure"] is None:
                raise InputError("the state of an initialised FMU has no model state")
        elif not (blob["initialised"] and isinstance(model, str)):
            raise InputError("the state's model state is not a string of an initialised FMU")
        return values, blob

    def _state_value(self, vr: int, value: Any) -> Any:
        """One value of a saved state, checked against the variable's type."""
        kind = self._kinds[vr]
        if kind == "Real" and isinstance(value, dict) and set(value) == {"inf"}:
            text = value["inf"]
            if text in ("inf", "-inf", "nan"):
                return float(text)
        elif kind == "Real" and isinstance(value, float):
            return value
        elif kind == "Integer" and type(value) is int and -(2**31) <= value < 2**31:
            return value
        elif kind == "Boolean" and isinstance(value, bool):
            return value
        elif kind == "String" and isinstance(value, str):
            try:  # PythonFMU hands strings to the host as UTF-8 (JSON can carry surrogates)
                value.encode("utf-8")
            except UnicodeEncodeError:
                pass
            else:
                return value
        name = self.spec.variables[vr].name
        raise InputError(f"the state's value of {name} is not a {kind}: {value!r:.80}")

    def _set_fmu_state(self, state: bytes) -> None:
        try:
            values, blob = self._parse_fmu_state(state)
            was_initialised = blob["initialised"]
            with_model = was_initialised and blob["state"] is not None
            if with_model and not self.initialised:
                self.build_model(
                    dict(zip((v.name for v in self.spec.variables), values, strict=True))
                )
            if with_model:
                try:
                    data = base64.b64decode(blob["state"], validate=True)
                except binascii.Error as exc:
                    raise InputError(f"the model state is not base64 ({exc})") from None
                self.restore_model_state(data)
        except Exception as exc:  # reported, not raised: raising would be fmi2Fatal
            self.failure = (
                f"FMU state could not be restored: {exc}; set a valid state or reset the FMU"
            )
            self.report(self.failure)
            return
        self.values[:] = values
        self.initialised = was_initialised
        self._update_writable()
        self.failure = blob["failure"]
        self.report("FMU state restored", Fmi2Status.ok)

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> bytes:
        return bytes(state)
