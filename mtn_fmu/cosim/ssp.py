"""An SSP 1.0 package of the closed loop (controller FMU + plant FMU), for SSP tools.

Both FMUs are copied into ``resources/``; parameter overrides become inline
``ParameterBindings``, typed from the FMUs' model descriptions. The ``DefaultExperiment``
carries the stop time and, as the OSP annotation libcosim reads
(``osp:FixedStepAlgorithm baseStepSize``), the communication step.

With a constant reference (``reference_value``, the unit step at ``t = 0`` of
``mtn-fmu cosim``) the system is closed: no system connector, every connection from one
FMU to the other, and the reference is the controller's start value of ``y_ref`` (a
binding). OSP libcosim's SSP loader takes that (it needs a ``startElement`` on every
connection). Otherwise the system has an input connector ``y_ref`` for the tool to drive
and an output, the plant output, which FMPy takes and libcosim's loader does not.

FMPy's :func:`fmpy.ssp.simulation.simulate_ssp` and libcosim (:func:`mtn_fmu.cosim.libcosim.
simulate_ssp_libcosim`) both step all components in parallel (Jacobi) and so add one
sample of delay around the loop, unlike :func:`mtn_fmu.cosim.cosimulate`; FMPy does not
apply parameter bindings: pass them as its ``parameter_set`` argument
(:func:`fmpy_parameter_set`). Both step co-simulation FMUs only: a plant with model exchange
alone is refused (:func:`check_ssp_plant`); one with both runs through co-simulation there.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.dom import minidom
from xml.etree.ElementTree import Element, SubElement, register_namespace, tostring

from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

from controller_fmu.export import fmi_parameter_values
from mtn_fmu.cosim.loader import read_description
from mtn_fmu.errors import InputError
from mtn_fmu.parameters import ParameterValue

__all__ = ["check_ssp_plant", "fmpy_parameter_set", "write_ssp"]


def check_ssp_plant(plant_fmu: str | Path) -> None:
    """Refuse a plant FMU the SSP masters here cannot run: FMPy's ``simulate_ssp`` and
    libcosim step co-simulation FMUs only (FMPy: FMI 2.0 ``FMU2Slave``; libcosim: FMI 1.0
    and 2.0 co-simulation), so a plant with model exchange alone has no SSP. A plant with
    both interfaces goes in; the SSP masters run its co-simulation interface.

    Raises
    ------
    InputError
        The plant FMU has no co-simulation interface.
    """
    plant_fmu = Path(plant_fmu)
    if read_description(plant_fmu).coSimulation is None:
        raise InputError(
            f"no SSP of {plant_fmu.name}: it has model exchange only, and the SSP masters "
            "here (FMPy's simulate_ssp, OSP libcosim) step co-simulation FMUs only; export "
            "the plant with a co-simulation interface too, or leave out the SSP"
        )


SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: OSP's annotations (libcosim matches the prefixed names ``osp:Algorithm`` etc. as written)
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
for _prefix, _uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP)):
    register_namespace(_prefix, _uri)


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _connector(parent: Element, name: str, kind: str) -> None:
    c = SubElement(parent, _q(SSD, "Connector"), {"name": name, "kind": kind})
    SubElement(c, _q(SSC, "Real"))


def _variable_types(fmu: Path) -> dict[str, str]:
    return {v.name: v.type for v in read_description(fmu).modelVariables}


def _parameter_bindings(
    parent: Element, name: str, values: Mapping[str, ParameterValue], types: Mapping[str, str]
) -> None:
    if not values:
        return
    bindings = SubElement(parent, _q(SSD, "ParameterBindings"))
    binding = SubElement(bindings, _q(SSD, "ParameterBinding"))
    holder = SubElement(binding, _q(SSD, "ParameterValues"))
    pset = SubElement(holder, _q(SSV, "ParameterSet"), {"version": "1.0", "name": name})
    params = SubElement(pset, _q(SSV, "Parameters"))
    for key, value in values.items():
        kind = types.get(key)
        if kind is None:
            raise InputError(f"{name} has no variable {key!r} to bind")
        p = SubElement(params, _q(SSV, "Parameter"), {"name": key})
        if kind == "Real":
            x = float(value)
            if not math.isfinite(x):
                raise InputError(f"parameter {key} must be finite in an SSP file, got {value}")
            SubElement(p, _q(SSV, "Real"), {"value": repr(x)})
        elif kind == "Boolean":
            SubElement(p, _q(SSV, "Boolean"), {"value": str(bool(value)).lower()})
        elif kind in ("Integer", "Enumeration"):
            SubElement(p, _q(SSV, "Integer"), {"value": str(int(value))})
        else:
            SubElement(p, _q(SSV, "String"), {"value": str(value)})


def write_ssp(
    path: str | Path,
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    *,
    plant_to_controller: Mapping[str, str] | None = None,
    controller_to_plant: Mapping[str, str] | None = None,
    reference_input: str = "y_ref",
    controller_parameters: Mapping[str, ParameterValue] | None = None,
    plant_parameters: Mapping[str, ParameterValue] | None = None,
    stop_time: float = 10.0,
    step_size: float | None = None,
    reference_value: float | None = None,
) -> Path:
    """Write the closed loop as an ``.ssp`` file and return its path.

    Connections are by variable name, ``{source: target}`` as in
    :func:`mtn_fmu.cosim.cosimulate`. ``step_size`` goes into the ``DefaultExperiment``;
    ``reference_value`` (a constant reference) closes the system (see the module notes).
    A plant without a co-simulation interface is refused (:func:`check_ssp_plant`).
    """
    p2c = dict(plant_to_controller or {"y": "y"})
    c2p = dict(controller_to_plant or {"u": "u"})
    closed = reference_value is not None
    if closed:
        x = float(reference_value)  # type: ignore[arg-type]
        if not math.isfinite(x):
            raise InputError(f"reference_value must be finite, got {reference_value!r}")
        controller_parameters = {reference_input: x, **(controller_parameters or {})}
    if step_size is not None and not (math.isfinite(step_size) and step_size > 0):
        raise InputError(f"step_size must be a finite number > 0, got {step_size!r}")
    controller_fmu, plant_fmu = Path(controller_fmu), Path(plant_fmu)
    for f in (controller_fmu, plant_fmu):
        if not f.is_file():
            raise FileNotFoundError(f"FMU not found: {f}")
    check_ssp_plant(plant_fmu)
    root = Element(
        _q(SSD, "SystemStructureDescription"), {"version": "1.0", "name": "MTNClosedLoop"}
    )
    system = SubElement(root, _q(SSD, "System"), {"name": "ClosedLoop"})
    output = next(iter(p2c))
    if not closed:
        connectors = SubElement(system, _q(SSD, "Connectors"))
        _connector(connectors, reference_input, "input")
        _connector(connectors, output, "output")
    elements = SubElement(system, _q(SSD, "Elements"))
    for name, fmu, inputs, outputs, values in (
        (
            "controller",
            controller_fmu,
            [*p2c.values(), *([] if closed else [reference_input])],
            list(c2p),
            controller_parameters or {},
        ),
        ("plant", plant_fmu, list(c2p.values()), list(p2c), plant_parameters or {}),
    ):
        comp = SubElement(
            elements,
            _q(SSD, "Component"),
            {
                "name": name,
                "type": "application/x-fmu-sharedlibrary",
                "source": f"resources/{fmu.name}",
            },
        )
        cc = SubElement(comp, _q(SSD, "Connectors"))
        for n in dict.fromkeys(inputs):
            _connector(cc, n, "input")
        for n in dict.fromkeys(outputs):
            _connector(cc, n, "output")
        values = fmi_parameter_values(fmu, values)
        _parameter_bindings(comp, name, values, _variable_types(fmu))
    connections = SubElement(system, _q(SSD, "Connections"))

    def connect(start: str | None, sc: str, end: str | None, ec: str) -> None:
        attrs = {"startConnector": sc, "endConnector": ec}
        if start:
            attrs["startElement"] = start
        if end:
            attrs["endElement"] = end
        SubElement(connections, _q(SSD, "Connection"), attrs)

    if not closed:
        connect(None, reference_input, "controller", reference_input)
    for src, dst in p2c.items():
        connect("plant", src, "controller", dst)
    for src, dst in c2p.items():
        connect("controller", src, "plant", dst)
    if not closed:
        connect("plant", output, None, output)
    experiment = SubElement(
        root, _q(SSD, "DefaultExperiment"), {"startTime": "0.0", "stopTime": repr(float(stop_time))}
    )
    if step_size is not None:
        annotations = SubElement(experiment, _q(SSD, "Annotations"))
        annotation = SubElement(
            annotations, _q(SSC, "Annotation"), {"type": "com.opensimulationplatform"}
        )
        algorithm = SubElement(annotation, _q(OSP, "Algorithm"))
        SubElement(
            algorithm, _q(OSP, "FixedStepAlgorithm"), {"baseStepSize": repr(float(step_size))}
        )
    xml = minidom.parseString(tostring(root, encoding="unicode")).toprettyxml(indent="  ")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", xml)
        z.write(controller_fmu, f"resources/{controller_fmu.name}")
        z.write(plant_fmu, f"resources/{plant_fmu.name}")
    return path


def fmpy_parameter_set(path: str | Path) -> Any:
    """The parameter bindings of an SSP file written by :func:`write_ssp` as the
    ``parameter_set`` of :func:`fmpy.ssp.simulation.simulate_ssp`, which does not apply
    bindings itself: an FMPy ``ParameterSet`` of ``<component>.<variable>`` values.

    Raises
    ------
    ValueError
        A String binding: FMPy's SSP master cannot set String variables.
    """
    parameters = []
    for element in read_ssd(str(path)).system.elements:
        for binding in element.parameterBindings:
            for pset in binding.parameterValues:
                for p in pset.parameters:
                    if p.type not in ("Real", "Integer", "Boolean"):
                        raise InputError(
                            f"FMPy's SSP master cannot set {element.name}.{p.name} ({p.type})"
                        )
                    value = float(p.value) if p.type == "Real" else p.value
                    if p.type == "Integer":
                        value = int(p.value)
                    elif p.type == "Boolean":
                        value = 1.0 if str(p.value).lower() in ("true", "1") else 0.0
                    parameters.append(
                        Parameter(name=f"{element.name}.{p.name}", type=p.type, value=value)
                    )
    return ParameterSet(parameters=parameters)
