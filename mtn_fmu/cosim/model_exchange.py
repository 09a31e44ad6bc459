"""Model Exchange plant FMUs as stepped plants: CVODE integrates the FMU's equations between
communication points, with the input held over each step and the events handled as FMI
prescribes.

A Model Exchange FMU exports its equations and leaves the integration to the importer.
:class:`ModelExchangeStepper` makes one behave like a co-simulation slave for the loops of
this package: ``do_step(t, h)`` integrates from ``t`` to ``t + h`` with SUNDIALS' CVODE (BDF
with a dense Newton solver, as FMPy binds it: :class:`fmpy.sundials.CVodeSolver`), and

* a change of the held input at a communication point that flips an event indicator is an
  external event (event mode, event iteration, continuous-time mode, the solver restarted);
* a state event (a root of an event indicator, located by CVODE's root finder) and a time
  event (``nextEventTime``) stop the integration there for the event iteration
  (``newDiscreteStates`` until no new discrete states are needed), after which CVODE is
  re-initialised, since states may have jumped;
* ``completedIntegratorStep`` is called after every accepted solver step where the FMU needs
  it and may ask for an event;
* FMI 2.0 and 3.0: the same sequence with each version's names.

The relative tolerance defaults to :data:`RELATIVE_TOLERANCE` (absolute: that times each
state's nominal value), far below the closed loop's sensitivity to the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mtn_fmu.errors import InputError, RunError
from mtn_fmu.validation import require_number

__all__ = [
    "RELATIVE_TOLERANCE",
    "ModelExchangeError",
    "ModelExchangeSettings",
    "ModelExchangeSlave",
    "ModelExchangeStepper",
]

#: CVODE's default relative tolerance here (FMPy's ``simulate_fmu`` uses 1e-5). The solver
#: restarts at every communication point (the held input jumps there), so its local error
#: adds up over the steps: on the StopMass test plant (``tests/fmus/stop_mass``, 3000 steps
#: of 1 ms) 1e-8 leaves the position 6.6e-6 from the plant's own RK4 integration, 1e-10
#: 6e-8 (``tests/test_model_exchange.py``).
RELATIVE_TOLERANCE = 1e-10


class ModelExchangeError(RunError):
    """The solver failed, or the FMU asked to terminate, between two communication points."""


@dataclass(frozen=True)
class ModelExchangeSettings:
    """How a Model Exchange plant is integrated.

    Attributes
    ----------
    relative_tolerance : float
        CVODE's relative tolerance (the absolute tolerance is it times each state's nominal).
    max_step : float
        The longest solver step (s); ``inf`` leaves it to CVODE.
    max_steps_per_interval : int
        CVODE's ``maxNumSteps`` per communication interval.
    """

    relative_tolerance: float = RELATIVE_TOLERANCE
    max_step: float = math.inf
    max_steps_per_interval: int = 100_000

    def __post_init__(self) -> None:
        tol = require_number(
            "relative_tolerance", self.relative_tolerance, minimum=0.0, strict=True
        )
        if tol >= 1e-2:
            raise InputError(f"relative_tolerance must be below 1e-2, got {tol!r}")
        require_number("max_step", self.max_step, minimum=0.0, strict=True, finite=False)
        if int(self.max_steps_per_interval) != self.max_steps_per_interval or (
            self.max_steps_per_interval < 1
        ):
            raise InputError(
                f"max_steps_per_interval must be an integer >= 1, got "
                f"{self.max_steps_per_interval!r}"
            )


class _HeldInput:
    """The input as CVODE's root function sees it: set by the loop before each step and held,
    so there is nothing to apply (FMPy's solver calls ``apply`` in its root function)."""

    def apply(self, time: float, continuous: bool = True, discrete: bool = True) -> None:
        pass


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


class ModelExchangeStepper:
    """An instantiated Model Exchange FMU, stepped like a co-simulation slave.

    Parameters
    ----------
    fmu : fmpy.fmi2.FMU2Model or fmpy.fmi3.FMU3Model
        Instantiated, with its parameters set, not yet initialised.
    description : fmpy.model_description.ModelDescription
        Its model description.
    settings : ModelExchangeSettings, optional
        Tolerance and solver limits.

    Notes
    -----
    Call :meth:`initialize` once (it enters and exits initialisation mode and runs the
    initial event iteration), set inputs with the FMU's own ``setReal``/``setFloat64``
    between steps, call :meth:`do_step`, read outputs with ``getReal``/``getFloat64``.
    """

    def __init__(
        self,
        fmu: Any,
        description: Any,
        settings: ModelExchangeSettings | None = None,
    ) -> None:
        self.fmu = fmu
        self.description = description
        self.settings = settings or ModelExchangeSettings()
        self.fmi3 = description.fmiVersion.startswith("3")
        self.nx = int(description.numberOfContinuousStates)
        self.nz = int(description.numberOfEventIndicators)
        # FMPy reads FMI 2.0's completedIntegratorStepNotNeeded into this field too
        self._needs_completed = bool(description.modelExchange.needsCompletedIntegratorStep)
        self.time = math.nan
        self.events = 0
        self.event_times: list[float] = []
        self._next_event: float | None = None
        self._solver: Any = None
        self._z = np.zeros(self.nz)

    # the FMI calls that differ by version
    def _update_discrete_states(self) -> tuple[bool, bool, bool, float | None]:
        """One call of ``newDiscreteStates``/``updateDiscreteStates``: (more needed,
        terminate, continuous states changed, next event time)."""
        if self.fmi3:
            need, terminate, _, changed, defined, next_time = self.fmu.updateDiscreteStates()
        else:
            need, terminate, _, changed, defined, next_time = self.fmu.newDiscreteStates()
        return bool(need), bool(terminate), bool(changed), next_time if defined else None

    def _event_iteration(self) -> None:
        """Event mode, ``newDiscreteStates`` until settled, back to continuous time."""
        need = True
        guard = 0
        while need:
            need, terminate, _, self._next_event = self._update_discrete_states()
            if terminate:
                raise ModelExchangeError(
                    f"the plant FMU asked to terminate at t = {self.time:.9g} s"
                )
            guard += 1
            if guard > 1000:
                raise ModelExchangeError(
                    f"the plant FMU's event iteration did not settle at t = {self.time:.9g} s"
                )
        self.events += 1
        self.event_times.append(self.time)
        self.fmu.enterContinuousTimeMode()

    def _indicators(self) -> np.ndarray:
        if self.nz:
            self.fmu.getEventIndicators(np.ctypeslib.as_ctypes(self._z), self.nz)
        return self._z.copy()

    def _make_solver(self) -> None:
        from fmpy.sundials import CVodeSolver

        fmu = self.fmu
        s = self.settings
        self._solver = CVodeSolver(
            nx=self.nx,
            nz=self.nz,
            get_x=fmu.getContinuousStates,
            set_x=fmu.setContinuousStates,
            get_dx=fmu.getContinuousStateDerivatives if self.fmi3 else fmu.getDerivatives,
            get_z=fmu.getEventIndicators,
            get_nominals=fmu.getNominalsOfContinuousStates,
            set_time=fmu.setTime,
            input=_HeldInput(),
            startTime=self.time,
            maxStep=s.max_step,
            relativeTolerance=s.relative_tolerance,
            maxNumSteps=s.max_steps_per_interval,
        )

    def initialize(self, start_time: float = 0.0, stop_time: float | None = None) -> None:
        """Initialisation mode with the inputs and parameters set so far, then the initial
        event iteration; continuous-time mode and the solver at ``start_time``."""
        fmu = self.fmu
        if self.fmi3:
            fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
        else:
            fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self.start(start_time)

    def start(self, start_time: float) -> None:
        """After ``exitInitializationMode`` (the FMU is in event mode): the initial event
        iteration, continuous-time mode, the solver at ``start_time``."""
        self.time = float(start_time)
        self._event_iteration()
        self.events = 0
        self.event_times.clear()
        self._z_before = self._indicators()
        self._make_solver()

    def inputs_changed(self) -> None:
        """Call after setting the inputs at a communication point: an input that flips an
        event indicator is an external event; any change restarts the solver (the
        right-hand side jumped)."""
        z = self._indicators()
        if self.nz and np.any(np.signbit(z) != np.signbit(self._z_before)):
            self.fmu.enterEventMode()
            self._event_iteration()
            z = self._indicators()
        self._z_before = z
        self._solver.reset(self.time)

    def do_step(self, t: float, h: float) -> None:
        """Integrate from ``t`` (the current time) to ``t + h`` with the inputs held.

        Raises
        ------
        ModelExchangeError
            CVODE failed (its message), or the FMU asked to terminate.
        """
        if not _close(t, self.time):
            raise ModelExchangeError(f"do_step at t = {t!r}, but the plant is at {self.time!r}")
        end = t + h
        self.inputs_changed()
        guard = 0
        while not _close(self.time, end) and self.time < end:
            target = end
            if self._next_event is not None and self._next_event < end:
                target = self._next_event
            try:
                state_event, _, reached = self._solver.step(self.time, target)
            except RuntimeError as exc:  # FMPy raises a bare RuntimeError for CVODE's flag
                raise ModelExchangeError(
                    f"the ME plant's solver failed at t = {self.time:.9g} s: {exc}"
                ) from exc
            self.time = target if _close(reached, target) else float(reached)
            self.fmu.setTime(self.time)
            step_event = False
            if self._needs_completed:
                step_event, terminate = self.fmu.completedIntegratorStep()
                if terminate:
                    raise ModelExchangeError(
                        f"the plant FMU asked to terminate at t = {self.time:.9g} s"
                    )
            time_event = self._next_event is not None and _close(self.time, self._next_event)
            if state_event or step_event or time_event:
                self.fmu.enterEventMode()
                self._event_iteration()
                self._z_before = self._indicators()
                self._solver.reset(self.time)
            guard += 1
            if guard > 100_000:
                raise ModelExchangeError(
                    f"more than 100000 events between t = {t:.9g} s and {end:.9g} s (chattering?)"
                )
        self.time = end
        self.fmu.setTime(end)


class ModelExchangeSlave:
    """A Model Exchange instance that answers the co-simulation calls the tools make, so
    that every tool takes an ME plant where it takes a CS one.

    ``setupExperiment``/``enterInitializationMode`` record the start time;
    ``exitInitializationMode`` runs the initial event iteration and starts the solver;
    ``doStep`` integrates (:meth:`ModelExchangeStepper.do_step`) and returns what FMPy's
    ``FMU2Slave.doStep`` (nothing) or ``FMU3Slave.doStep`` (the four flags) return. Every other
    attribute is the ME instance's own (``getReal``/``setReal``, ``getFloat64``, ...).
    """

    #: Tells the tools that this is not a co-simulation slave (no ``dll`` ``doStep``).
    model_exchange = True

    def __init__(self, fmu: Any, description: Any, settings: ModelExchangeSettings | None = None):
        self._fmu = fmu
        self.stepper = ModelExchangeStepper(fmu, description, settings)
        self._start = 0.0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._fmu, name)

    def setupExperiment(self, startTime: float = 0.0, **kwargs: Any) -> Any:
        self._start = float(startTime)
        return self._fmu.setupExperiment(startTime=startTime, **kwargs)

    def enterInitializationMode(self, *args: Any, **kwargs: Any) -> Any:
        if self.stepper.fmi3:
            self._start = float(kwargs.get("startTime", args[1] if len(args) > 1 else 0.0))
        return self._fmu.enterInitializationMode(*args, **kwargs)

    def exitInitializationMode(self) -> Any:
        status = self._fmu.exitInitializationMode()
        self.stepper.start(self._start)
        return status

    def doStep(
        self,
        currentCommunicationPoint: float,
        communicationStepSize: float,
        *args: Any,
        **kwargs: Any,
    ) -> Any:
        self.stepper.do_step(currentCommunicationPoint, communicationStepSize)
        if self.stepper.fmi3:
            return False, False, False, currentCommunicationPoint + communicationStepSize
        return None

    def do_step_status(self, t: float, h: float) -> int:
        """:meth:`doStep` as the loop's raw call returns it: 0 (OK), 3 (error: the message is
        logged in :attr:`failure`)."""
        try:
            self.stepper.do_step(t, h)
        except Exception as exc:  # the solver or an FMI call failed: the loop reports it
            self.failure = exc
            return 3
        return 0

    failure: Exception | None = None
