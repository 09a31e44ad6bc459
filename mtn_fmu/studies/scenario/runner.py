"""Running a scenario: its FMUs (built on demand), the co-simulation, its metrics, and the
signal CSV files of golden results."""

from __future__ import annotations

import csv
import io
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d

from controller_fmu.build import build_controller_fmu
from mtn_fmu.build import build_plant_fmu
from mtn_fmu.cosim import cosimulate
from mtn_fmu.cosim.loader import describe_interface, interface_of
from mtn_fmu.errors import InputError
from mtn_fmu.metrics import tracking_metrics
from mtn_fmu.outputs import INPUT_FILE_LIMIT, OutputError, atomic_write, read_input_file
from mtn_fmu.parameters import ControllerStructure

if sys.version_info >= (3, 11):
    pass
else:  # pragma: no cover - Python 3.10
    pass

from mtn_fmu.studies.scenario.records import (
    METRICS,
    RIPPLE_WINDOW,
    ControllerBuild,
    FmuSetup,
    Scenario,
    ScenarioError,
)

__all__ = [
    "FmuBuilder",
    "plant_interface",
    "read_signal_csv",
    "resolve_fmus",
    "run_scenario",
    "scenario_metrics",
    "write_signal_csv",
]

# running


class FmuBuilder:
    """Builds the project's FMUs on demand into ``directory``, each option set once."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._built: dict[object, Path] = {}

    def path(self, setup: FmuSetup) -> Path:
        """The FMU file of ``setup``: its own path, or the FMU built for its options."""
        if setup.path is not None:
            return setup.path
        build = setup.build
        if build not in self._built:
            out = self.directory / build.label  # type: ignore[union-attr]
            if isinstance(build, ControllerBuild):
                structure = ControllerStructure(
                    n=build.n, t=build.t, approximator=build.approximator
                )
                self._built[build] = build_controller_fmu(out, structure)
            else:
                self._built[build] = build_plant_fmu(out)
        return self._built[build]


def resolve_fmus(scenario: Scenario, builder: FmuBuilder) -> tuple[Path, Path]:
    """``(controller_fmu, plant_fmu)`` for the scenario, building what it asks to build."""
    return builder.path(scenario.controller), builder.path(scenario.plant)


def plant_interface(scenario: Scenario, plant_fmu: str | Path) -> str:
    """How the scenario's plant runs, as reports say it (``describe_interface``): through
    ``run.plant_interface``, or co-simulation where the plant FMU has it, else model exchange.

    Raises
    ------
    mtn_fmu.cosim.FmuLoadError
        The plant FMU is unreadable or lacks the interface asked for.
    ScenarioError
        ``run.me_tolerance`` for a plant that runs through co-simulation.
    """
    run = scenario.run
    chosen = interface_of(plant_fmu, run.plant_interface)
    if run.me_tolerance is not None and chosen != "me":
        raise ScenarioError(
            "run.me_tolerance",
            f"applies to a model-exchange plant; {Path(plant_fmu).name} runs through "
            "co-simulation (set plant_interface = 'me' to integrate it here)",
            scenario.path,
        )
    return describe_interface(chosen, run.me_settings)


def run_scenario(scenario: Scenario, controller_fmu: str | Path, plant_fmu: str | Path):
    """Co-simulate the scenario with :func:`mtn_fmu.cosim.cosimulate`.

    Returns
    -------
    mtn_fmu.cosim.CosimulationResult

    Raises
    ------
    mtn_fmu.cosim.FmuLoadError, mtn_fmu.cosim.CosimulationError
        As :func:`~mtn_fmu.cosim.cosimulate`.
    """

    run = scenario.run
    return cosimulate(
        controller_fmu,
        plant_fmu,
        scenario.reference,
        run.stop_time,
        run.step_size,
        start_time=run.start_time,
        plant_to_controller=dict(scenario.connections.plant_to_controller),
        controller_to_plant=dict(scenario.connections.controller_to_plant),
        reference_input=scenario.connections.reference_input,
        controller_parameters=scenario.controller.parameter_dict(),
        plant_parameters=scenario.plant.parameter_dict(),
        record_controller=scenario.controller.record,
        record_plant=scenario.plant.record,
        measurement_noise=scenario.noise.samples(run.steps + 1),
        measurement_delay=scenario.measurement.delay,
        quantization=scenario.measurement.quantization,
        plant_interface=run.plant_interface,
        plant_me_settings=run.me_settings,
    )


def scenario_metrics(
    data: NDArray[np.void], output: str, reference: str, control: str | None = None
) -> dict[str, float]:
    """The metrics of :data:`METRICS` of one result (NaN where undefined); the ``u_*``
    metrics need the ``control`` column."""

    nan = float("nan")
    y = np.asarray(data[output], dtype=float)
    r = np.asarray(data[reference], dtype=float)
    out = dict.fromkeys(METRICS, nan)
    if y.size == 0 or not (np.all(np.isfinite(y)) and np.all(np.isfinite(r))):
        return out
    m = tracking_metrics(y, r)
    half = slice(len(y) // 2, None)
    out.update(
        RMSE=m.rmse,
        MAE=m.mae,
        MAPE=m.mape,
        final_error=float(abs(y[-1] - r[-1])),
        mean_error=float(abs(np.mean(y[half] - r[half]))),
    )
    if control is not None and control in (data.dtype.names or ()):
        u = np.asarray(data[control], dtype=float)
        if np.all(np.isfinite(u)):
            out.update(u_ripple=u_ripple(u[half], data["time"]), u_peak=float(np.max(np.abs(u))))
    return out


def u_ripple(u: NDArray[np.float64], time: NDArray[np.float64]) -> float:
    """Standard deviation of ``u`` about its centred moving average over
    :data:`RIPPLE_WINDOW` (SciPy's ``uniform_filter1d``, edges reflected)."""

    if len(u) < 2:
        return 0.0
    h = float(time[1] - time[0])
    width = max(1, round(RIPPLE_WINDOW / h)) if h > 0 else 1
    return float(np.std(u - uniform_filter1d(u, width, mode="reflect")))


# --------------------------------------------------------------------------------------
# signal CSV files (golden results)


def write_signal_csv(path: str | Path, columns: Mapping[str, NDArray[np.float64]]) -> Path:
    """Write columns (``time`` first) as CSV with every float exact (``repr``).

    The file is written atomically (:func:`mtn_fmu.outputs.atomic_write`): under its name
    there is the previous file or the whole new one, never a truncated one.

    Raises
    ------
    mtn_fmu.outputs.OutputError
        The file could not be written (a full disk, a read-only directory).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"could not write {path}: {exc.strerror or exc}") from exc
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with atomic_write(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(names)
        writer.writerows([[repr(float(v)) for v in row] for row in table])
    return path


def read_signal_csv(
    path: str | Path, what: str = "signal CSV", *, limit: int = INPUT_FILE_LIMIT
) -> dict[str, NDArray[np.float64]]:
    """Read a CSV written by :func:`write_signal_csv` (or FMPy): ``{name: column}``.

    The file is read with :func:`mtn_fmu.outputs.read_input_file` (a regular file of at
    most ``limit`` bytes, UTF-8). Every row under the header must hold one number per
    column; ``nan`` and ``inf`` are numbers here (a partial record holds them), a golden
    file's reader refuses them (:func:`mtn_fmu.studies.regress.read_golden`). Row ``i``
    of a message is the ``i``-th row under the header, line ``i + 1`` of the file.

    Parameters
    ----------
    path : path
        The CSV file.
    what : str
        What the file is, for the messages (``"golden file"``).
    limit : int
        The largest file read, in bytes.

    Returns
    -------
    dict
        One float array per column, in the file's order.

    Raises
    ------
    InputError
        No such file, not a regular file, too large, not UTF-8, or not a CSV of numbers with
        a header row (the message names the file, and the row and column of the first bad
        cell).
    """
    path = Path(path)
    text = read_input_file(path, what, limit=limit)
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise InputError(f"{what} {path}: not a CSV file: {exc}") from exc
    while rows and not rows[-1]:  # blank lines at the end
        rows.pop()
    if not rows or not rows[0]:
        raise InputError(f"{what} {path}: empty, no header row")
    names = [n.strip().strip('"') for n in rows[0]]
    for j, n in enumerate(names):
        if not n:
            raise InputError(f"{what} {path}: column {j + 1} of the header has no name")
        if n in names[:j]:
            raise InputError(f"{what} {path}: column {n!r} appears twice in the header")
    if len(rows) == 1:
        raise InputError(f"{what} {path}: a header and no rows")
    table = np.empty((len(rows) - 1, len(names)), dtype=float)
    for i, row in enumerate(rows[1:], start=1):
        if len(row) != len(names):
            raise InputError(
                f"{what} {path}: row {i} (line {i + 1}) has {len(row)} values, the header "
                f"{len(names)} columns"
            )
        for j, cell in enumerate(row):
            try:
                table[i - 1, j] = float(cell)
            except ValueError:
                raise InputError(
                    f"{what} {path}: column {names[j]!r}, row {i} (line {i + 1}): "
                    f"{cell[:40]!r} is not a number"
                ) from None
    return {n: table[:, j] for j, n in enumerate(names)}
