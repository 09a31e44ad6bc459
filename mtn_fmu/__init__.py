"""mtn_fmu: the adaptive MTN output-feedback tracking controller of Sun et al. (2023).

The core is free of FMI: plain NumPy state, typed parameters, and a per-sample ``step``.
Importing it loads neither FMPy nor the FMU plumbing; the tools that drive FMUs are the
subpackages :mod:`mtn_fmu.cosim`, :mod:`mtn_fmu.studies`, :mod:`mtn_fmu.commissioning`,
and :mod:`mtn_fmu.cli` above them (README, "Layout").
"""

from mtn_fmu.basis import MTNBasis, exponent_table, term_count
from mtn_fmu.controller import ControllerOutput, ControllerState, MTNController
from mtn_fmu.errors import (
    ControllerDivergedError,
    InputError,
    MTNError,
    NonFiniteInputError,
    RunError,
)
from mtn_fmu.metrics import TrackingMetrics, mae, mape, rmse, tracking_metrics
from mtn_fmu.parameters import (
    ControllerStructure,
    ControlParameters,
    DifferentiatorParameters,
    EstimatorParameters,
    FilterParameters,
    MTNParameters,
    ReferenceParameters,
    ScalingParameters,
)
from mtn_fmu.reference import SineReference, StepReference, TableReference
from mtn_fmu.simulation import ClosedLoopResult, simulate_closed_loop

__version__ = "0.2.0"

__all__ = [
    "ClosedLoopResult",
    "ControlParameters",
    "ControllerDivergedError",
    "ControllerOutput",
    "ControllerState",
    "ControllerStructure",
    "DifferentiatorParameters",
    "EstimatorParameters",
    "FilterParameters",
    "InputError",
    "MTNBasis",
    "MTNController",
    "MTNError",
    "MTNParameters",
    "NonFiniteInputError",
    "ReferenceParameters",
    "RunError",
    "ScalingParameters",
    "SineReference",
    "StepReference",
    "TableReference",
    "TrackingMetrics",
    "exponent_table",
    "mae",
    "mape",
    "rmse",
    "simulate_closed_loop",
    "term_count",
    "tracking_metrics",
]
