"""Plant models for the MTN controller: the paper's servo-hydraulic plant (53), the general
strict-feedback form (1), and a nonlinear strict-feedback example from the literature."""

from mtn_fmu.simulation import Plant
from plant_models.hydraulic import HydraulicParameters, HydraulicServo
from plant_models.manipulator import ManipulatorParameters, motor_driven_link
from plant_models.strict_feedback import StrictFeedbackPlant

__all__ = [
    "HydraulicParameters",
    "HydraulicServo",
    "ManipulatorParameters",
    "Plant",
    "StrictFeedbackPlant",
    "motor_driven_link",
]
