"""Studies over FMU runs, in the tools layer above :mod:`mtn_fmu.cosim`:

- :mod:`mtn_fmu.studies.scenario`: scenario files (TOML), each a run of
  :func:`~mtn_fmu.cosim.cosimulate`;
- :mod:`mtn_fmu.studies.regress`: scenarios against thresholds and golden results;
- :mod:`mtn_fmu.studies.sweep`: grids and Monte Carlo studies of a scenario;
- :mod:`mtn_fmu.studies.margins`: the robustness margins of a controller on a plant FMU.
"""
