"""What the user gives (:class:`TuneRequest`: the plant FMU, the connections, the input
range, optional wishes), the design constants every step shares, and the commissioning
errors: :class:`TuneInputError` (the user's input) and :class:`TuneError` (the plant could
not be commissioned). Messages name the request's fields (``u_min``, ``y_step``); the CLI
turns them into its options."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mtn_fmu.cosim.loader import INTERFACES
from mtn_fmu.cosim.model_exchange import ModelExchangeSettings
from mtn_fmu.errors import InputError, RunError, did_you_mean
from mtn_fmu.parameters import ParameterValue
from mtn_fmu.validation import require, require_integer, require_number

__all__ = [
    "CHECK_SAMPLES",
    "DEFAULT_BANDWIDTH",
    "DEFAULT_MAX_TIME",
    "DOUBLET",
    "SAMPLE_RATIO",
    "UNSTABLE_MARGIN",
    "TuneError",
    "TuneInputError",
    "TuneRequest",
]


#: The loop bandwidth the package defaults are tuned for on the paper's plant (the error
#: poles); every rate of the design scales with it (:mod:`mtn_fmu.commissioning.design`).
DEFAULT_BANDWIDTH = 150.0

#: ``omega_c h`` of the defaults (150 rad/s at 0.1 ms): the observer's poles are then at
#: ``exp(-0.25)``, 16.7 times the loop bandwidth; a larger ``omega_c h`` is not designed.
SAMPLE_RATIO = 0.015

#: How many times its fastest unstable pole a loop must be to hold an unstable plant.
UNSTABLE_MARGIN = 3.0

#: The longest a run of ``tune`` may take by default [s of wall time].
DEFAULT_MAX_TIME = 600.0

#: The longest step run of the check [samples]; no design step simulates more.
CHECK_SAMPLES = 40_000

#: The doublet's amplitude, a fraction of the input range: large enough to move a plant
#: against its static friction, small enough to stay near the initial state.
DOUBLET = 0.3


class TuneInputError(InputError):
    """Unusable input: a missing or refusing FMU, an unknown variable, limits that cannot
    hold the output (the CLI exits 2)."""


class TuneError(RunError):
    """The plant could not be commissioned: the experiments did not identify it, or no
    design is possible within its limits (the CLI exits 1)."""


@dataclass(frozen=True)
class TuneRequest:
    """What the user gives: the plant, the connections, the limits, optional wishes.

    Attributes
    ----------
    plant_fmu : Path
        An FMI 2.0 or 3.0 FMU, co-simulation or model exchange.
    output, input : str
        The plant output fed back as ``y`` and the plant input ``u`` drives.
    u_min, u_max : float
        The input range; every experiment and the design stay within it.
    y_step : float, optional
        The size of the reference steps to design and check for (in the output's unit);
        default: the largest the input range allows at the chosen bandwidth, halved.
    bandwidth : float, optional
        The wanted loop bandwidth ``omega_c`` [rad/s]; default: the largest allowed.
    sample_time : float, optional
        The controller's sample time (and communication step); default: the plant FMU's
        ``DefaultExperiment`` step size, or smaller if the plant's unstable poles need it.
    order : int, optional
        The relative degree ``n``; default: found by the experiments.
    plant_parameters : tuple of (name, value)
        Start values for the plant FMU (the plant as it will be run).
    y_min, y_max : float, optional
        The safe output range: no experiment takes the output past it (each stops before it
        reaches a limit), and the move must fit inside it. Required for a plant whose output
        does not settle at a constant input (an integrator) when no ``y_step`` is given.
    max_time : float
        The longest the whole run may take [s of wall time] (default 10 min): past it the
        run stops, naming the stage it had reached.
    plant_interface : {None, "cs", "me"}
        How the plant runs, in the experiments and the check: co-simulation or model
        exchange (CVODE integrates it); default co-simulation where the FMU has it.
    me_tolerance : float, optional
        CVODE's relative tolerance for a model-exchange plant (default
        :data:`~mtn_fmu.cosim.model_exchange.RELATIVE_TOLERANCE`).
    """

    plant_fmu: Path
    output: str = "y"
    input: str = "u"
    u_min: float = -1.0
    u_max: float = 1.0
    y_step: float | None = None
    bandwidth: float | None = None
    sample_time: float | None = None
    order: int | None = None
    plant_parameters: tuple[tuple[str, ParameterValue], ...] = ()
    y_min: float | None = None
    y_max: float | None = None
    max_time: float = DEFAULT_MAX_TIME
    plant_interface: str | None = None
    me_tolerance: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "plant_fmu", Path(self.plant_fmu))
        object.__setattr__(self, "plant_parameters", tuple(self.plant_parameters))

        # the project's checks (mtn_fmu.validation), raising TuneInputError
        def error(name: str, problem: str) -> TuneInputError:
            return TuneInputError(f"{name} {problem}")

        for name in ("u_min", "u_max"):
            require_number(name, getattr(self, name), error=error)
        require(self.u_min < self.u_max, "u_min", "must be below u_max", self.u_min, error)
        for name in ("y_step", "bandwidth", "sample_time"):
            if getattr(self, name) is not None:
                require_number(name, getattr(self, name), minimum=0, strict=True, error=error)
        for name in ("y_min", "y_max"):
            if getattr(self, name) is not None:
                require_number(name, getattr(self, name), error=error)
        if self.y_min is not None and self.y_max is not None:
            require(self.y_min < self.y_max, "y_min", "must be below y_max", self.y_min, error)
        require_number("max_time", self.max_time, minimum=0, strict=True, error=error)
        if self.order is not None:
            require_integer("order", self.order, minimum=1, error=error)
            require(self.order <= 5, "order", "must be an integer in 1..5", self.order, error)
        if self.plant_interface is not None and self.plant_interface not in INTERFACES:
            raise TuneInputError(
                f"plant_interface must be one of {', '.join(INTERFACES)}"
                f"{did_you_mean(str(self.plant_interface), INTERFACES)}, got "
                f"{self.plant_interface!r}"
            )
        if self.me_tolerance is not None:
            try:
                ModelExchangeSettings(relative_tolerance=self.me_tolerance)
            except InputError as exc:
                message = str(exc).replace("relative_tolerance", "me_tolerance")
                raise TuneInputError(message) from exc
        require(
            bool(self.output) and bool(self.input),
            "the connections",
            "must name variables",
            (self.output, self.input),
            error,
        )

    @property
    def me_settings(self) -> ModelExchangeSettings | None:
        """How CVODE integrates a model-exchange plant: ``None`` without ``me_tolerance``."""
        if self.me_tolerance is None:
            return None
        return ModelExchangeSettings(relative_tolerance=self.me_tolerance)

    @property
    def u_rest(self) -> float:
        """The input at rest for the experiments: 0 if the range holds it, else its middle."""
        return 0.0 if self.u_min <= 0.0 <= self.u_max else 0.5 * (self.u_min + self.u_max)
