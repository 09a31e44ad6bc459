"""Scenario files: one closed-loop co-simulation, what to record and what it must satisfy.

A scenario is a TOML file (format in ``scenarios/README.md``) read by :func:`load_scenario`
into a :class:`Scenario`, a frozen dataclass whose parts validate themselves on
construction. Every problem raises :class:`ScenarioError` (a ``ValueError``) naming the file
and the offending key, e.g. ``scenarios/x.toml: run.stop_time: must be a finite number > 0,
got -1``.

``mtn-fmu regress`` (:mod:`mtn_fmu.studies.regress`) runs scenarios against their thresholds and
golden results; ``mtn-fmu sweep`` (:mod:`mtn_fmu.studies.sweep`) runs the ``[sweep]`` study of one.
:func:`resolve_fmus` and :func:`run_scenario` are what both use to run a scenario.
"""

from mtn_fmu.studies.scenario.reader import (
    load_scenario,
    parse_scenario,
)
from mtn_fmu.studies.scenario.records import (
    DEFAULT_CONTROLLER_RECORD,
    METRICS,
    RIPPLE_WINDOW,
    Connections,
    ControllerBuild,
    FmuSetup,
    GoldenSpec,
    MeasurementSpec,
    NoiseSpec,
    PlantBuild,
    RunSettings,
    Scenario,
    ScenarioError,
    SignalTolerance,
    SweepParameter,
    SweepSpec,
    Threshold,
)
from mtn_fmu.studies.scenario.runner import (
    FmuBuilder,
    plant_interface,
    read_signal_csv,
    resolve_fmus,
    run_scenario,
    scenario_metrics,
    u_ripple,
    write_signal_csv,
)

__all__ = [
    "DEFAULT_CONTROLLER_RECORD",
    "METRICS",
    "RIPPLE_WINDOW",
    "Connections",
    "ControllerBuild",
    "FmuBuilder",
    "FmuSetup",
    "GoldenSpec",
    "MeasurementSpec",
    "NoiseSpec",
    "PlantBuild",
    "RunSettings",
    "Scenario",
    "ScenarioError",
    "SignalTolerance",
    "SweepParameter",
    "SweepSpec",
    "Threshold",
    "load_scenario",
    "parse_scenario",
    "plant_interface",
    "read_signal_csv",
    "resolve_fmus",
    "run_scenario",
    "scenario_metrics",
    "u_ripple",
    "write_signal_csv",
]
