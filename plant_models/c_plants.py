"""Example plant FMUs written by hand in C, foreign to the controller: a library to validate on.

Each plant lives in ``plant_models/c/<name>/``: ``model.c`` (the whole FMI 2.0
Co-Simulation implementation, plain C99 and libm, in the style of the Modelica
Reference-FMUs), a hand-written ``modelDescription.xml`` and a ``README.md`` with the
equations, the chain form (7), the data and their source. None is made by the project's
exporters: to the controller they are third-party black boxes.

:data:`EXAMPLE_PLANTS` describes them (variables, suggested input limits, an operating
range, the exact chain-form input gain ``B_n`` at the nominal point); the parameter values
are read from each ``modelDescription.xml`` (the start values), not typed again here.
:func:`build_example_plant` compiles one with the system C compiler against the FMI
headers FMPy ships; :func:`build_c_fmu` does the same for any folder of that layout (the
test fixture ``tests/fmus/servo_plant_c`` uses it too).

``mtn-fmu build --example-plants`` writes them all next to the project's FMUs.
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from xml.etree import ElementTree

from controller_fmu.native.toolchain import compile_library, fmi_headers
from mtn_fmu.errors import InputError, RunError
from plant_models.manipulator import ManipulatorParameters

__all__ = [
    "C_SOURCE_DIR",
    "EXAMPLE_PLANTS",
    "ExamplePlant",
    "Linearisation",
    "build_c_fmu",
    "build_example_plant",
    "build_example_plants",
    "linearisation",
    "model_identifier",
    "parameter_defaults",
]

#: The plants' sources: one folder per plant.
C_SOURCE_DIR = Path(__file__).resolve().parent / "c"


def _description(source_dir: Path) -> ElementTree.Element:
    return ElementTree.parse(Path(source_dir) / "modelDescription.xml").getroot()


def model_identifier(source_dir: str | Path) -> str:
    """The Co-Simulation model identifier declared in ``source_dir/modelDescription.xml``."""
    cs = _description(Path(source_dir)).find("CoSimulation")
    if cs is None or not cs.get("modelIdentifier"):
        raise InputError(f"{source_dir}/modelDescription.xml declares no CoSimulation interface")
    return cs.get("modelIdentifier", "")


def parameter_defaults(source_dir: str | Path) -> dict[str, float]:
    """The start values of the Real parameters of ``source_dir/modelDescription.xml``."""
    out = {}
    for var in _description(Path(source_dir)).iter("ScalarVariable"):
        real = var.find("Real")
        if var.get("causality") == "parameter" and real is not None:
            out[var.get("name", "")] = float(real.get("start", "nan"))
    return out


@dataclass(frozen=True)
class ExamplePlant:
    """One example plant: what a user connects and the design data for the docs.

    ``input_gain`` is ``B_n`` of the chain form (7), ``dz_n/dt = A_n + B_n u``, at the
    nominal output with the plant at rest there, for the default parameters.
    """

    name: str  #: folder under ``plant_models/c``
    description: str
    input: str  #: the FMU input the controller's ``u`` drives
    output: str  #: the FMU output fed back as ``y``
    order: int  #: relative degree ``n``
    u_limits: tuple[float, float]  #: suggested input range, in the input's unit
    operating_range: tuple[float, float]  #: reference range of the output, its unit
    nominal_output: float  #: the operating point of ``input_gain``
    #: ``B_n(parameters, y)`` at rest at output ``y``
    gain: Callable[[Mapping[str, float], float], float] = field(repr=False)
    #: the model's right-hand side ``f(parameters, x, u)`` (a transcription of ``model.c``)
    #: and its rest state and input at output ``y``: for :func:`linearisation`
    rhs: Callable[[Mapping[str, float], Sequence[float], float], list[float]] | None = field(
        default=None, repr=False
    )
    rest: Callable[[Mapping[str, float], float], tuple[list[float], float]] | None = field(
        default=None, repr=False
    )
    one_sided: bool = False  #: the input acts only within ``u_limits`` (clipped by the FMU)

    @property
    def source_dir(self) -> Path:
        """``plant_models/c/<name>``."""
        return C_SOURCE_DIR / self.name

    @cached_property
    def model_identifier(self) -> str:
        """The FMU's model identifier (from its ``modelDescription.xml``)."""
        return model_identifier(self.source_dir)

    @cached_property
    def parameters(self) -> Mapping[str, float]:
        """The default parameters (start values of ``modelDescription.xml``)."""
        return MappingProxyType(parameter_defaults(self.source_dir))

    @property
    def input_gain(self) -> float:
        """``B_n`` at :attr:`nominal_output` for the default parameters."""
        return self.gain(self.parameters, self.nominal_output)


def _motor_link_gain(p: Mapping[str, float], y: float) -> float:
    # B_3 = 1/(M L_a), the same everywhere; the Python model is the definition
    del y
    names = ("J", "m", "M0", "L0", "R0", "B0", "L_a", "R", "K_tau", "K_B", "G")
    return ManipulatorParameters(**{n: p[n] for n in names}).input_gain


def actuator_moment_arm(p: Mapping[str, float], angle: float) -> float:
    """Moment arm ``r = a b sin(phi) / l`` of the arm's linear actuator at ``angle`` [m].

    ``phi = angle + anchor_angle`` is the angle at the pivot between the base anchor (at
    ``anchor_base`` from the pivot) and the link anchor (at ``anchor_link`` along the link);
    ``l`` is the actuator's length (law of cosines), and ``r = dl/d(angle)``.
    """
    a, b = p["anchor_base"], p["anchor_link"]
    phi = angle + p["anchor_angle"]
    length = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(phi))
    return a * b * math.sin(phi) / length


def arm_inertia(p: Mapping[str, float]) -> float:
    """Inertia of the arm about its pivot: a uniform link and a point payload [kg m^2]."""
    length = p["link_length"]
    return p["link_mass"] * length**2 / 3.0 + p["payload_mass"] * length**2


def _n2_gain(p: Mapping[str, float], y: float) -> float:
    return actuator_moment_arm(p, y) / arm_inertia(p)


def pendulum_inertia(p: Mapping[str, float]) -> float:
    """Rotor, hub, pendulum link (uniform rod) and tip mass about the shaft [kg m^2]."""
    length = p["rod_length"]
    return p["J_m"] + p["J_h"] + p["rod_mass"] * length**2 / 3.0 + p["tip_mass"] * length**2


def _pendulum_gain(p: Mapping[str, float], y: float) -> float:
    # B_3 = K_t/(J L_m), the same everywhere
    del y
    return p["k_t"] / (pendulum_inertia(p) * p["L_m"])


STEFAN_BOLTZMANN = 5.670374419e-8  #: W/(m^2 K^4), as in ``thermal_oven/model.c``


def _oven_loss(p: Mapping[str, float], temperature: float) -> float:
    """Heat lost by the chamber at ``temperature`` [W]: walls and radiation."""
    k_rad = p["emissivity"] * STEFAN_BOLTZMANN * p["area"]
    tk, ta = temperature + 273.15, p["T_amb"] + 273.15
    return p["k_loss"] * (temperature - p["T_amb"]) + k_rad * (tk**4 - ta**4)


def _oven_rhs(p: Mapping[str, float], x: Sequence[float], u: float) -> list[float]:
    power = min(max(u, 0.0), p["P_max"])
    to_chamber = p["k_e"] * (x[1] - x[0])
    return [(to_chamber - _oven_loss(p, x[0])) / p["C"], (power - to_chamber) / p["C_e"]]


def _oven_rest(p: Mapping[str, float], y: float) -> tuple[list[float], float]:
    loss = _oven_loss(p, y)
    return [y, y + loss / p["k_e"]], loss


def _oven_gain(p: Mapping[str, float], y: float) -> float:
    # B_2 = k_e / (C C_e), the same everywhere
    del y
    return p["k_e"] / (p["C"] * p["C_e"])


def _arm_torque_gain(p: Mapping[str, float], angle: float) -> float:
    return p["k_t"] * (1.0 + p["k_var"] * math.sin(angle))


def _arm_rhs(p: Mapping[str, float], x: Sequence[float], u: float) -> list[float]:
    k = _arm_torque_gain(p, x[0])
    n = p["mass"] * p["G"] * p["l_c"]
    return [
        x[1],
        (k * x[2] - p["b"] * x[1] - n * math.sin(x[0])) / p["J"],
        (u - p["R"] * x[2] - k * x[1]) / p["L"],
    ]


def _arm_rest(p: Mapping[str, float], y: float) -> tuple[list[float], float]:
    current = p["mass"] * p["G"] * p["l_c"] * math.sin(y) / _arm_torque_gain(p, y)
    return [y, 0.0, current], p["R"] * current


def _arm_gain(p: Mapping[str, float], y: float) -> float:
    return _arm_torque_gain(p, y) / (p["J"] * p["L"])


def _tank_area(p: Mapping[str, float], level: float) -> float:
    return math.pi * (p["r_0"] + p["slope"] * max(level, 0.0)) ** 2


def _tank_rhs(p: Mapping[str, float], x: Sequence[float], u: float) -> list[float]:
    h = max(x[0], 0.0)
    outflow = p["c_out"] * math.sqrt(h)
    return [(x[1] + p["q_supply"] - outflow) / _tank_area(p, h), (p["K_p"] * u - x[1]) / p["tau_p"]]


def _tank_rest(p: Mapping[str, float], y: float) -> tuple[list[float], float]:
    flow = p["c_out"] * math.sqrt(y) - p["q_supply"]
    return [y, flow], flow / p["K_p"]


def _tank_gain(p: Mapping[str, float], y: float) -> float:
    return p["K_p"] / (p["tau_p"] * _tank_area(p, y))


def _drain_rhs(p: Mapping[str, float], x: Sequence[float], u: float) -> list[float]:
    inflow = min(max(u, 0.0), p["q_max"]) / 1000.0  # L/s -> m^3/s
    return [(inflow - p["c_out"] * math.sqrt(max(x[0], 0.0))) / p["area"]]


def _drain_rest(p: Mapping[str, float], y: float) -> tuple[list[float], float]:
    return [y], 1000.0 * p["c_out"] * math.sqrt(y)


def _drain_gain(p: Mapping[str, float], y: float) -> float:
    # B_1 = 1/(1000 A), the same everywhere (the input in L/s)
    del y
    return 1.0 / (1000.0 * p["area"])


@dataclass(frozen=True)
class Linearisation:
    """A plant linearised at rest at an output: the chain form (7) of the linear model."""

    output: float
    input: float  #: the input that holds the plant there
    input_gain: float  #: ``B_n = C A^(n-1) B``
    poles: tuple[complex, ...]  #: the eigenvalues of ``A`` [1/s]


def linearisation(
    name: str, output: float, parameters: Mapping[str, float] | None = None
) -> Linearisation:
    """The true linearisation of the example plant ``name`` at rest at ``output`` (a
    numerical Jacobian of its right-hand side, central differences), for the plants that
    carry a transcription of their model (``rhs``).

    Raises
    ------
    ValueError
        The plant has no transcription of its model.
    """
    import numpy as np

    plant = EXAMPLE_PLANTS[name]
    if plant.rhs is None or plant.rest is None:
        raise InputError(f"the example plant {name!r} carries no transcription of its model")
    p = dict(plant.parameters if parameters is None else parameters)
    x0, u0 = plant.rest(p, output)
    n = len(x0)
    a = np.zeros((n, n))
    b = np.zeros(n)
    for j in range(n):
        step = 1e-6 * max(1.0, abs(x0[j]))
        up, down = list(x0), list(x0)
        up[j] += step
        down[j] -= step
        a[:, j] = (np.array(plant.rhs(p, up, u0)) - np.array(plant.rhs(p, down, u0))) / (2 * step)
    # forward in u: at a one-sided input's lower end (the oven at rest) the clip is below
    du = 1e-6 * max(1.0, abs(u0))
    b[:] = (np.array(plant.rhs(p, x0, u0 + du)) - np.array(plant.rhs(p, x0, u0))) / du
    c = np.zeros(n)
    c[0] = 1.0
    row = c
    for _ in range(plant.order - 1):
        row = row @ a
    return Linearisation(
        output, u0, float(row @ b), tuple(complex(z) for z in np.linalg.eigvals(a))
    )


#: The example plants by name. ``B_n`` (``input_gain``) spans 4e-6 (the oven) to 3.8e4
#: here; with the hydraulic plant's 3.16e6 the input gains cover almost 12 decades.
EXAMPLE_PLANTS: Mapping[str, ExamplePlant] = MappingProxyType(
    {
        p.name: p
        for p in (
            ExamplePlant(
                name="motor_link",
                description="one-link arm turned by a brush DC motor (Dawson et al. 1994); n = 3",
                input="voltage",
                output="angle",
                order=3,
                u_limits=(-20.0, 20.0),
                operating_range=(0.0, 0.8),
                nominal_output=0.5,
                gain=_motor_link_gain,
            ),
            ExamplePlant(
                name="n2_nonlinear",
                description=(
                    "arm lifted by a force-controlled linear actuator: moment arm, so input "
                    "gain, varies with the angle; Coulomb friction, gravity; n = 2"
                ),
                input="force_cmd",
                output="joint_angle",
                order=2,
                u_limits=(-100.0, 100.0),
                operating_range=(0.1, 1.0),
                nominal_output=0.5,
                gain=_n2_gain,
            ),
            ExamplePlant(
                name="pendulum_motor",
                description=(
                    "inverted pendulum on a DC motor's shaft (Qube-Servo 3 motor data), open-loop "
                    "unstable; n = 3"
                ),
                input="voltage",
                output="angle",
                order=3,
                u_limits=(-10.0, 10.0),
                operating_range=(-0.2, 0.2),
                nominal_output=0.0,
                gain=_pendulum_gain,
            ),
            ExamplePlant(
                name="thermal_oven",
                description=(
                    "electric oven: element and chamber heat capacities, wall and radiation "
                    "losses; heater power in [0, P_max], starts at the ambient 20 degC; n = 2"
                ),
                input="power",
                output="temperature",
                order=2,
                u_limits=(0.0, 2000.0),
                operating_range=(20.0, 120.0),
                nominal_output=80.0,
                gain=_oven_gain,
                rhs=_oven_rhs,
                rest=_oven_rest,
                one_sided=True,
            ),
            ExamplePlant(
                name="gravity_arm",
                description=(
                    "arm lifted against gravity by a geared DC motor through a linkage of "
                    "angle-dependent torque ratio; n = 3"
                ),
                input="voltage",
                output="angle",
                order=3,
                u_limits=(-24.0, 24.0),
                operating_range=(0.0, 1.4),
                nominal_output=1.0,
                gain=_arm_gain,
                rhs=_arm_rhs,
                rest=_arm_rest,
            ),
            ExamplePlant(
                name="conical_tank",
                description=(
                    "conical tank, reversible pump against a supply and a free outlet: the "
                    "input gain falls 2.7 times from 0.25 to 1.05 m; n = 2"
                ),
                input="pump_voltage",
                output="level",
                order=2,
                u_limits=(-10.0, 10.0),
                operating_range=(0.25, 1.05),
                nominal_output=0.25,
                gain=_tank_gain,
                rhs=_tank_rhs,
                rest=_tank_rest,
            ),
            ExamplePlant(
                name="drain_tank",
                description=(
                    "tank filled by a one-sided pump and drained through a free outlet "
                    "(Torricelli), starts empty; n = 1"
                ),
                input="pump_flow",
                output="level",
                order=1,
                u_limits=(0.0, 2.0),
                operating_range=(0.0, 0.9),
                nominal_output=0.5,
                gain=_drain_gain,
                rhs=_drain_rhs,
                rest=_drain_rest,
                one_sided=True,
            ),
        )
    }
)


def build_c_fmu(source_dir: str | Path, dest_dir: str | Path, compiler: str | None = None) -> Path:
    """Compile ``source_dir/model.c`` and package it with ``source_dir/modelDescription.xml``.

    Parameters
    ----------
    source_dir : path
        A folder with ``model.c``, ``modelDescription.xml`` and optionally ``README.md``.
    dest_dir : path
        Folder of the FMU; created if missing. An FMU of the same name there is replaced.
    compiler : str, optional
        The C compiler (default ``cc`` on ``PATH``).

    Returns
    -------
    pathlib.Path
        ``dest_dir / "<modelIdentifier>.fmu"``: a zip with ``modelDescription.xml``,
        ``binaries/linux64/<modelIdentifier>.so``, ``sources/model.c`` and
        ``documentation/README.md`` (if present).

    Raises
    ------
    RuntimeError
        Not on Linux, no C compiler, the FMI headers missing, or the compilation failed
        (the message carries the compiler's command line and stderr).
    """
    if sys.platform != "linux":
        raise RunError("the example plant FMUs are built for linux64 only")
    source_dir, dest_dir = Path(source_dir), Path(dest_dir)
    identifier = model_identifier(source_dir)
    dest_dir.mkdir(parents=True, exist_ok=True)
    target = dest_dir / f"{identifier}.fmu"
    readme = source_dir / "README.md"
    with tempfile.TemporaryDirectory(prefix=f"{identifier}_") as tmp:
        library = Path(tmp) / f"{identifier}.so"
        compile_library([source_dir / "model.c"], [fmi_headers()], library, compiler)
        part = target.with_suffix(".fmu.part")
        try:
            with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                zf.write(source_dir / "modelDescription.xml", "modelDescription.xml")
                zf.write(library, f"binaries/linux64/{identifier}.so")
                zf.write(source_dir / "model.c", "sources/model.c")
                if readme.is_file():
                    zf.write(readme, "documentation/README.md")
            shutil.move(part, target)
        finally:
            part.unlink(missing_ok=True)
    return target


def build_example_plant(name: str, dest_dir: str | Path) -> Path:
    """Build the example plant ``name`` (a key of :data:`EXAMPLE_PLANTS`) into ``dest_dir``.

    Returns
    -------
    pathlib.Path
        ``dest_dir / "<modelIdentifier>.fmu"``.

    Raises
    ------
    KeyError
        ``name`` is not an example plant (the message lists them).
    RuntimeError
        No C compiler, no FMI headers, or the compilation failed (with the compiler's stderr).
    """
    if name not in EXAMPLE_PLANTS:
        raise KeyError(f"no example plant {name!r}; there are: {', '.join(EXAMPLE_PLANTS)}")
    return build_c_fmu(EXAMPLE_PLANTS[name].source_dir, dest_dir)


def build_example_plants(dest_dir: str | Path) -> list[Path]:
    """Build every plant of :data:`EXAMPLE_PLANTS` into ``dest_dir``; their paths in order."""
    return [build_example_plant(name, dest_dir) for name in EXAMPLE_PLANTS]
