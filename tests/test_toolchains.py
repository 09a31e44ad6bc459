"""What a tool that imports the FMUs relies on (issue 22): the declared output dependencies
(no false direct feedthrough), the communication step against the controller's sample time,
and the commands of the guides."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

H = 1e-4  # the default sample_time


def _all_fmus(built_fmus, native_fmus) -> dict[str, Path]:
    out = {Path(p).name: Path(p) for p in built_fmus}
    out.update({path.name: path for path in native_fmus.values()})
    return out


# -- 1. dependencies ---------------------------------------------------------------------------


def test_every_output_declares_no_direct_feedthrough(built_fmus, native_fmus):
    fmus = _all_fmus(built_fmus, native_fmus)
    assert len(fmus) == 6  # the Python controller and plant, native FMI 2.0 and 3.0 of each
    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert outputs, name
        assert len(md.outputs) == len(outputs), name
        for unknown in md.outputs:
            # declared and empty (None would mean "depends on every input")
            assert unknown.dependencies == [], f"{name}: {unknown.variable.name}"


def test_the_xml_writes_an_empty_dependencies_attribute(built_fmus, native_fmus):
    import zipfile
    from xml.etree.ElementTree import fromstring

    for name, path in _all_fmus(built_fmus, native_fmus).items():
        root = fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
        structure = root.find("ModelStructure")
        fmi2 = root.get("fmiVersion") == "2.0"
        outputs = structure.findall("Outputs/Unknown" if fmi2 else "Output")
        assert outputs, name
        assert all(node.get("dependencies") == "" for node in outputs), name


def test_a_declared_dependency_is_written_by_index():
    from controller_fmu.export import FmuSpec, FmuVariable, model_description_xml

    spec = FmuSpec(
        "Gain",
        "a feedthrough",
        (
            FmuVariable("a", "Real", "input", "continuous", 0.0, "in"),
            FmuVariable("b", "Real", "output", "continuous", None, "out", dependencies=("a",)),
            FmuVariable("c", "Real", "output", "continuous", None, "undeclared"),
        ),
        "none",
    )
    xml = model_description_xml(spec, "{0}", "test")
    assert '<Unknown index="2" dependencies="1"/>' in xml
    assert '<Unknown index="3"/>' in xml
    with pytest.raises(ValueError, match="only an output"):
        FmuVariable("p", "Real", "parameter", "fixed", 1.0, "p", dependencies=())


def _controller_paths(built_fmus, native_fmus) -> list[Path]:
    return [
        Path(built_fmus[0]),
        native_fmus[("MTNController", 2)],
        native_fmus[("MTNController", 3)],
    ]


def _open(path: Path, tmp_path: Path):
    from fmpy import extract

    md = read_model_description(str(path))
    unzipped = extract(str(path), unzipdir=tmp_path / path.stem)
    cls = FMU3Slave if md.fmiVersion.startswith("3") else FMU2Slave
    fmu = cls(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="c",
    )
    fmu.instantiate()
    if cls is FMU3Slave:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    refs = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [
        v.valueReference
        for v in md.modelVariables
        if v.causality == "output" and v.type != "Boolean"
    ]
    return fmu, refs, outputs, cls is FMU3Slave


def _set(fmu, fmi3: bool, vrs, values) -> None:
    (fmu.setFloat64 if fmi3 else fmu.setReal)(vrs, values)


def _get(fmu, fmi3: bool, vrs) -> list[float]:
    return list((fmu.getFloat64 if fmi3 else fmu.getReal)(vrs))


@pytest.mark.parametrize("which", [0, 1, 2], ids=["python", "native-fmi2", "native-fmi3"])
def test_setting_y_without_a_step_changes_no_output(built_fmus, native_fmus, tmp_path, which):
    """Measured: the outputs after a step stay as they are when y and y_ref change (what
    ``dependencies=""`` declares); the next step takes the new y."""
    path = _controller_paths(built_fmus, native_fmus)[which]
    fmu, refs, outputs, fmi3 = _open(path, tmp_path)
    try:
        _set(fmu, fmi3, [refs["y_ref"]], [1.0])
        for k in range(3):
            fmu.doStep(k * H, H)
        before = _get(fmu, fmi3, outputs)
        assert before[0] != 0.0  # u after three samples of a unit reference
        _set(fmu, fmi3, [refs["y"], refs["y_ref"]], [0.5, -2.0])
        assert _get(fmu, fmi3, outputs) == before
        fmu.doStep(3 * H, H)
        assert _get(fmu, fmi3, [refs["u"]])[0] != before[0]
    finally:
        fmu.terminate()
        fmu.freeInstance()
    assert math.isfinite(before[0])
