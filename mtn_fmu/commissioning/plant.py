"""The plant FMU driven open loop (:class:`PlantRunner`): each run from its initial state
(FMU state get/set where the FMU supports it, a fresh instance where not), every input
clipped to ``[u_min, u_max]``; loaded and initialised through :mod:`mtn_fmu.cosim.loader`."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from fmpy.fmi1 import FMICallException
from numpy.typing import NDArray

from mtn_fmu.commissioning.request import (
    TuneError,
    TuneInputError,
    TuneRequest,
)
from mtn_fmu.cosim.guard import active
from mtn_fmu.cosim.loader import FmuLoadError, extract_fmu, initialize

__all__ = [
    "PlantFailureError",
    "PlantRunner",
]


#: ``fmi2Discard`` (``fmi3Discard``): a step the plant could not complete, its state valid.
DISCARD = 2


class PlantFailureError(TuneError):
    """The plant FMU failed during an experiment (a refused call, a non-finite output):
    the message names the call, the experiment and the plant time (the CLI exits 1)."""


class PlantRunner:
    """The plant FMU (FMI 2.0 or 3.0 co-simulation) driven open loop, each run from its
    initial state.

    ``restore`` is ``"state"`` when the FMU can get and set its state (one instance, its
    initial state set back before each run), else ``"instance"`` (a fresh instance each run).
    The instances are made and initialised by :mod:`mtn_fmu.cosim.loader`, as
    :func:`mtn_fmu.cosim.cosimulate` makes them (typed, checked start values), so both FMI
    versions run the same experiments.
    """

    def __init__(self, request: TuneRequest, step_size: float) -> None:
        path = request.plant_fmu
        try:
            self.fmu = extract_fmu(path, request.plant_interface, request.me_settings)
        except FmuLoadError as exc:  # missing, not an FMU, without the interface: the user's
            raise TuneInputError(str(exc)) from exc
        md = self.fmu.description
        self.description = md
        #: the FMI version, 2 or 3
        self.version = self.fmu.version
        real = "Real" if self.version == 2 else "Float64"  # FMI 3.0's Real is Float64
        variables = {v.name: v for v in md.modelVariables}
        try:
            for name, role in ((request.output, "output"), (request.input, "input")):
                var = variables.get(name)
                if var is None or var.causality != role or var.type != real:
                    listed = [n for n, v in variables.items() if v.causality == role]
                    raise TuneInputError(
                        f"{path.name} has no Real {role} {name!r}; its {role}s are: "
                        + (", ".join(listed) or "none")
                    )
            for name, _ in request.plant_parameters:
                if name not in variables or variables[name].causality != "parameter":
                    raise TuneInputError(f"{path.name} has no parameter {name!r}")
        except TuneInputError:
            self.fmu.remove()
            raise
        self.vr_out = variables[request.output].valueReference
        self.vr_in = variables[request.input].valueReference
        self.request = request
        self.h = step_size
        # an ME plant restarts as a new instance (its solver holds state of its own)
        cs = md.coSimulation if self.fmu.interface == "cs" else None
        self.restore = "state" if cs is not None and cs.canGetAndSetFMUstate else "instance"
        # FMPy's names of the state calls: fmi2GetFMUstate, fmi3GetFMUState
        self._state = "FMUstate" if self.version == 2 else "FMUState"
        self.instances = 0
        self._fmu: Any = None
        self._initial: Any = None
        #: the FMU's log messages since its last instance was made
        self.log: list[str] = []
        #: the least and largest input applied to the plant in any run (inside the range)
        self.applied = (math.inf, -math.inf)
        #: the samples run, over all experiments, and the runs
        self.samples = 0
        self.runs = 0
        #: the experiment running (named in a plant failure's message)
        self.experiment = "an experiment"
        #: the run's wall-time budget (:class:`~mtn_fmu.commissioning.clock.Clock`), if any
        self.clock: Any = None
        #: the output range a run ends outside of (at the first sample past it)
        self.bounds = (-math.inf, math.inf)

    def _instantiate(self) -> Any:
        """A new instance, initialised with the request's plant start values."""
        self.log = []
        name = f"plant{self.instances}"
        try:
            instance = self.fmu.instantiate(name, self.log)
        except FmuLoadError as exc:  # no binary for this platform, or instantiate failed
            raise TuneInputError(f"the plant FMU refuses to start: {exc}") from exc
        loaded = self.fmu.loaded(instance)
        try:
            initialize(loaded, dict(self.request.plant_parameters))
        except FmuLoadError as exc:  # a start value of the wrong type: the user's, not the FMU's
            instance.freeInstance()
            raise TuneInputError(str(exc)) from exc
        except FMICallException as exc:  # the FMU refused a call
            instance.freeInstance()
            detail = "; ".join(m for m in self.log if "[ERROR]" in m or "[FATAL]" in m)
            raise TuneInputError(
                f"the plant FMU refuses to start: {exc}" + (f" ({detail})" if detail else "")
            ) from exc
        self.instances += 1
        return instance

    def run(
        self,
        u: NDArray[np.float64],
        stop: Callable[[int, NDArray[np.float64]], bool] | None = None,
    ) -> NDArray[np.float64]:
        """``y`` at the points ``0 .. len(u)``: ``u[k]`` held over ``[t_k, t_k+1)``. A run
        that the plant asks to terminate (FMI 3.0) or whose step it discards (a diverging
        state) returns what it recorded, then NaN; a call that fails (``fmi2Error``,
        ``fmi2Fatal``, an exception), or a non-finite output, raises :class:`PlantFailureError`
        (naming the call, :attr:`experiment` and the plant time); past the :attr:`clock`'s
        budget, :class:`~mtn_fmu.commissioning.clock.TuneTimeoutError`.

        ``u`` is clipped to ``[u_min, u_max]`` (no experiment leaves the range; what was
        applied is kept in :attr:`applied`). ``stop(k, y)``, asked every 64 samples with
        the output so far (``y[:k + 1]``), ends the run early: the result is then
        ``y[:k + 1]``; so does an output outside :attr:`bounds`, at the first such sample."""
        req = self.request
        self.runs += 1
        u = np.clip(np.asarray(u, dtype=float), req.u_min, req.u_max)
        if len(u):
            self.applied = (
                min(self.applied[0], float(u.min())),
                max(self.applied[1], float(u.max())),
            )
        if self._fmu is None or self.restore == "instance":
            self.close()
            self._fmu = self._instantiate()
            if self.restore == "state":
                self._initial = getattr(self._fmu, f"get{self._state}")()
        else:
            getattr(self._fmu, f"set{self._state}")(self._initial)
        fmu, h, v3 = self._fmu, self.h, self.version == 3
        get, set_ = (fmu.getFloat64, fmu.setFloat64) if v3 else (fmu.getReal, fmu.setReal)
        y = np.full(len(u) + 1, np.nan)
        k, call = 0, "get" + ("Float64" if v3 else "Real")
        monitor = active()  # where the run is, for a message if the plant crashes or hangs
        monitor.note(f"plant experiment {self.runs}", 0.0)
        clock = monitor.clock
        try:
            y[0] = get([self.vr_out])[0]
            self._finite(y[0], 0.0)
            for k, value in enumerate(u):
                call = "set" + ("Float64" if v3 else "Real")
                clock[0] = k * h
                set_([self.vr_in], [float(value)])
                call = "doStep"
                done = fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
                if v3 and done[1]:  # terminateSimulation: the state at t_k+1 is not valid
                    self.close()
                    return y
                call = "get" + ("Float64" if v3 else "Real")
                y[k + 1] = get([self.vr_out])[0]
                self.samples += 1
                self._finite(y[k + 1], (k + 1) * h)
                if not self.bounds[0] < y[k + 1] < self.bounds[1]:
                    return y[: k + 2]  # past the safe output range: the run ends here
                if (k + 1) % 256 == 0 and self.clock is not None:
                    self.clock.plant_time += 256 * h
                    self.clock.check()
                if stop is not None and (k + 1) % 64 == 0 and stop(k + 1, y[: k + 2]):
                    return y[: k + 2]
        except TuneError:
            self.close()
            raise
        except Exception as exc:  # the plant refused a call: a plant failure, not a response
            detail = "; ".join(m for m in self.log if "[ERROR]" in m or "[FATAL]" in m)
            self.close()
            if getattr(exc, "status", None) == DISCARD:  # a step it could not complete (a
                return y  # diverging state, FMI's fmi2Discard): the record, then NaN
            name = f"fmi{self.version}{call[0].upper()}{call[1:]}"
            raise PlantFailureError(
                f"the plant FMU failed in {self.experiment} at t = {k * h:.6g} s of plant time: "
                f"{name}: {exc}" + (f" ({detail})" if detail else "")
            ) from exc
        return y

    def _finite(self, value: float, t: float) -> None:
        """Raise :class:`PlantFailureError` for a non-finite output."""
        if not math.isfinite(value):
            raise PlantFailureError(
                f"the plant FMU returned {self.request.output} = {float(value)!r} in "
                f"{self.experiment} at t = {t:.6g} s of plant time "
                f"(fmi{self.version}Get{'Float64' if self.version == 3 else 'Real'})"
            )

    def close(self) -> None:
        if self._fmu is not None:
            try:
                if self._initial is not None:
                    getattr(self._fmu, f"free{self._state}")(self._initial)
                self._fmu.terminate()
            except Exception:  # a refused step may have left it unable to terminate
                pass
            self._fmu.freeInstance()
            self._fmu, self._initial = None, None

    def dispose(self) -> None:
        """Free the instance and remove the unzipped FMU."""
        self.close()
        self.fmu.remove()

    def __enter__(self) -> PlantRunner:
        return self

    def __exit__(self, kind: object, exc: object, traceback: object) -> None:
        if isinstance(exc, KeyboardInterrupt):
            # SIGINT or SIGTERM: the instance is not called again (a call may have been
            # broken); the process ends soon, it is left to it
            self._fmu, self._initial = None, None
            self.fmu.remove()
            return
        self.dispose()
