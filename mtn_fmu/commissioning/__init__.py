"""Commissioning a plant FMU: experiments on it, a controller designed from them, checked in
co-simulation (``mtn-fmu tune``).

The modules, in the order the procedure runs them: :mod:`~.request` (what the user gives,
the errors), :mod:`~.plant` (the plant FMU open loop), :mod:`~.experiments` (what is run
on it), :mod:`~.identification` and :mod:`~.design` (pure NumPy: arrays in, records out),
:mod:`~.check` (the design in co-simulation), :mod:`~.report` (the result, its figure and
its parameters file), :mod:`~.procedure` (:func:`tune`, the whole), :mod:`~.clock` (its
wall-time budget, ``max_time``, and its progress lines). The modules
``design`` and ``check`` keep their functions of the same names to themselves (the
package would otherwise hide the module behind the function).

The plant is a black box: :func:`tune` knows only the FMU, the connections and the user's
limits (:class:`TuneRequest`: the input range, optionally a safe output range ``y_min``,
``y_max`` that every experiment stops short of). It fails fast: a plant FMU that refuses a
call or returns a non-finite output is named (:class:`PlantFailureError`: the call, the
experiment, the plant time); a move the input range cannot hold is refused right after the
step test; an output that does not settle at a constant input needs ``y_min``/``y_max`` or
``y_step``; the whole run is bounded by ``max_time`` of wall time. It

1. **experiments** on the plant from its initial state each time (FMU state get/set where
   the FMU supports it, a fresh instance where it does not), every input clipped to
   ``[u_min, u_max]``: a run at the rest input (noise and drift); a step test that finds
   the plant's time scale (held until the output settles; the cap is a number of samples,
   a slow plant is sampled longer); doublets sized by it, around the rest for an
   integrating or unstable plant, at two points of the move (reached by a ramped input)
   for one that settles (:func:`~mtn_fmu.commissioning.experiments.identify`);
2. **identifies** from the responses to the doublets the chain form (7) of the paper
   linearised there, ``d^n y/dt^n = a_1 y + .. + a_n y^(n-1) + B_n u``, by least squares
   on state-variable-filtered signals (Young 1981), for each order ``n`` in turn; the
   relative degree is the lowest order that explains the response (:class:`Findings`,
   one :class:`OperatingPoint` per point, their spread);
3. **designs** the controller (:func:`.design.design`): the package defaults, tuned for the
   paper's plant at the loop bandwidth ``omega_c = 150`` rad/s, scaled in time by
   ``omega_c`` and in the input by ``B_n``; ``omega_c`` is the largest bandwidth the sample
   time and the measured noise allow; the reference shaped (``reference.max_rate``,
   ``reference.max_accel``, ``reference.lead``: :mod:`mtn_fmu.shaping`) so that a step of
   ``y_step`` keeps ``u`` in its room with half the gain, the prefilter between its lag of
   a sine at the plant's time scale and the sampling bias of its top derivative (README,
   "Commissioning");
4. **checks** the design in co-simulation against the plant FMU (:func:`.check.check`): a step of
   ``y_step`` (its error after settling within 1 % of it), a sine of ``0.4 y_step`` at the
   plant's time scale (its error after the transient within 10 % of its amplitude), ``u``
   at its limit on at most 1 % of the samples where the reference moves, and the
   robustness cases of the margins study that do not need the plant's constants:
   measurement noise, a sample of extra delay, the plant's input gain times 0.5 and 2
   (through a scaled drive). A design that fails is retried at a lower bandwidth, never
   below what the identified plant needs (its unstable pole, its own time scale); the one
   that passed most runs is kept; if none passes, the result says what failed.

:func:`write_tuned_parameters` writes the result as a TOML file of FMU parameter values by
name (with the findings and the check's figures in a ``[tune]`` table), which ``mtn-fmu
cosim --parameters``, scenario files, ``mtn-fmu sweep`` and ``mtn-fmu build --parameters``
read with :func:`mtn_fmu.parameter_file.read_parameter_file`.

References
----------
P. C. Young, "Parameter estimation for continuous-time models - a survey", Automatica 17
(1981) 23-39 (state-variable filters).
"""

from mtn_fmu.commissioning.check import CheckRun
from mtn_fmu.commissioning.design import Design
from mtn_fmu.commissioning.experiments import identify
from mtn_fmu.commissioning.identification import Findings, OperatingPoint, StepTest
from mtn_fmu.commissioning.plant import PlantFailureError, PlantRunner
from mtn_fmu.commissioning.procedure import tune
from mtn_fmu.commissioning.report import TuneResult, write_tuned_parameters
from mtn_fmu.commissioning.request import DEFAULT_BANDWIDTH, TuneError, TuneInputError, TuneRequest

__all__ = [
    "DEFAULT_BANDWIDTH",
    "CheckRun",
    "Design",
    "Findings",
    "OperatingPoint",
    "PlantFailureError",
    "PlantRunner",
    "StepTest",
    "TuneError",
    "TuneInputError",
    "TuneRequest",
    "TuneResult",
    "identify",
    "tune",
    "write_tuned_parameters",
]
