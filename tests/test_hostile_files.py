"""Hostile input files get exit 2 and a message, never a traceback, a hang or a full disk
(issue 27, item 5 and part of 6).

The hostile FMUs are made here from a real one (the C servo plant of ``c_plant_fmu``: its
files, then one bad entry), and go through the loader (:func:`extract_fmu`,
:func:`read_description`) and through ``mtn-fmu validate`` and ``mtn-fmu cosim``. Every
test points the temporary directory at its own folder and asserts that nothing is left
in it. The parameters files and sweep grids go through their readers and the CLI.
"""

from __future__ import annotations

import os
import signal
import stat
import struct
import tempfile
import time
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from mtn_fmu.cli import main
from mtn_fmu.cosim.archive import (
    DEFAULT_MAX_UNPACKED,
    MAX_UNPACKED_VARIABLE,
    FmuLoadError,
    check_archive,
    extract_archive,
    max_unpacked,
    read_description,
)
from mtn_fmu.cosim.loader import extract_fmu
from mtn_fmu.errors import InputError
from mtn_fmu.outputs import OutputError
from mtn_fmu.parameter_file import check_parameter_types, read_parameter_file
from mtn_fmu.studies.scenario import load_scenario
from mtn_fmu.studies.scenario.records import (
    MAX_SWEEP_RUNS,
    ScenarioError,
    SweepParameter,
    SweepSpec,
)

ROOT = Path(__file__).resolve().parent.parent
MiB = 1024 * 1024


@pytest.fixture
def tmpdir_watch(tmp_path, monkeypatch) -> Path:
    """A fresh, empty temporary directory for :mod:`tempfile` (``TMPDIR`` and the cached
    ``tempfile.tempdir``): a test asserts it is empty at its end."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setenv("TMPDIR", str(folder))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.delenv(MAX_UNPACKED_VARIABLE, raising=False)
    return folder


@pytest.fixture
def no_hang() -> Iterator[None]:
    """Fail (not hang) a test that blocks for more than 20 s (a FIFO read, say)."""

    def expired(signum, frame):
        raise AssertionError("blocked for 20 s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(20)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _copy_with(src: Path, dst: Path, extra: Callable[[zipfile.ZipFile], None]) -> Path:
    """``src``'s entries into ``dst``, then what ``extra`` writes."""
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as b:
        for info in a.infolist():
            b.writestr(info, a.read(info))
        extra(b)
    return dst


def _entry(name: str, data: bytes = b"x", attr: int = 0):
    def write(z: zipfile.ZipFile) -> None:
        info = zipfile.ZipInfo(name)
        info.external_attr = attr << 16
        info.compress_type = zipfile.ZIP_DEFLATED
        z.writestr(info, data)

    return write


#: name -> (the bad entry, what the message says about it)
HOSTILE = {
    "absolute": (_entry("/tmp/evil.txt"), "'/tmp/evil.txt' is an absolute path"),
    "backslash": (_entry("resources\\evil.txt"), "has a backslash in its path"),
    "drive": (_entry("C:/evil.txt"), "'C:/evil.txt' names a drive or device"),
    "dotdot": (_entry("resources/../../evil.txt"), "points outside the archive ('..')"),
    "symlink": (
        _entry("resources/link", b"/etc/passwd", stat.S_IFLNK | 0o777),
        "'resources/link' is a symbolic link",
    ),
    "encrypted": (_entry("resources/secret.bin"), "'resources/secret.bin' is encrypted"),
}


@pytest.fixture(scope="module")
def hostile_dir(tmp_path_factory, c_plant_fmu) -> Path:
    folder = tmp_path_factory.mktemp("hostile")
    for name, (extra, _) in HOSTILE.items():
        _copy_with(c_plant_fmu, folder / f"{name}.fmu", extra)
    _patch_central(folder / "encrypted.fmu", "resources/secret.bin", flags=0x1)  # the flag
    return folder


def _bomb(src: Path, dst: Path, size: int) -> Path:
    """``src`` and ``size`` bytes of zeros, deflated (1 GiB: a 1 MB file)."""

    def zeros(z: zipfile.ZipFile) -> None:
        with z.open("resources/zeros.bin", "w", force_zip64=True) as f:
            block = bytes(MiB)
            for _ in range(size // MiB):
                f.write(block)

    return _copy_with(src, dst, zeros)


def _patch_central(path: Path, name: str, size: int | None = None, flags: int = 0) -> None:
    """Make the central directory declare ``size`` as the uncompressed size of ``name``
    (what a zip that lies about its sizes does) and set ``flags`` in its flag bits, the
    data untouched."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        at = z.start_dir
    while data[at : at + 4] == b"PK\x01\x02":
        name_len, extra_len, comment_len = struct.unpack_from("<HHH", data, at + 28)
        if data[at + 46 : at + 46 + name_len] == name.encode():
            if size is not None:
                struct.pack_into("<I", data, at + 24, size)  # uncompressed size
            struct.pack_into("<H", data, at + 8, struct.unpack_from("<H", data, at + 8)[0] | flags)
            path.write_bytes(bytes(data))
            return
        at += 46 + name_len + extra_len + comment_len
    raise AssertionError(f"no central record of {name}")


# --------------------------------------------------------------------------------------
# FMU archives through the loader
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_the_loader_refuses_a_hostile_entry_naming_it(kind, hostile_dir, tmpdir_watch):
    path = hostile_dir / f"{kind}.fmu"
    with pytest.raises(FmuLoadError) as info:
        extract_fmu(path)
    message = str(info.value)
    assert f"{path}: refused, its entry" in message and HOSTILE[kind][1] in message
    assert list(tmpdir_watch.iterdir()) == []
    with pytest.raises(FmuLoadError, match="refused"):
        read_description(path)


def test_a_good_fmu_extracts_only_what_runs_and_is_removed(c_plant_fmu, tmpdir_watch):
    fmu = extract_fmu(c_plant_fmu)
    assert fmu.unzipped.parent == tmpdir_watch
    files = sorted(p.relative_to(fmu.unzipped).as_posix() for p in fmu.unzipped.rglob("*"))
    assert "modelDescription.xml" in files and not any(f.startswith("sources") for f in files)
    assert any(f.startswith("binaries/") and f.endswith(".so") for f in files)
    fmu.remove()
    assert list(tmpdir_watch.iterdir()) == []
    assert check_archive(c_plant_fmu) == sum(
        i.file_size for i in zipfile.ZipFile(c_plant_fmu).infolist()
    )


def test_a_harmless_dotdot_inside_the_archive_is_accepted(c_plant_fmu, tmp_path, tmpdir_watch):
    path = _copy_with(c_plant_fmu, tmp_path / "inner.fmu", _entry("resources/a/../b.txt"))
    root = extract_archive(path)
    assert (root / "resources" / "b.txt").read_bytes() == b"x"
    assert sorted(p.name for p in tmpdir_watch.iterdir()) == [root.name]


def test_a_bomb_is_refused_before_anything_is_written(
    c_plant_fmu, tmp_path, tmpdir_watch, monkeypatch
):
    import mtn_fmu.cosim.archive as loader

    path = _bomb(c_plant_fmu, tmp_path / "bomb.fmu", 64 * MiB)
    assert path.stat().st_size < MiB  # 64 MiB of zeros in a small file
    written: list[str] = []
    real = loader._extract_entry

    def spy(z, info, *args):
        written.append(info.filename)
        return real(z, info, *args)

    monkeypatch.setattr(loader, "_extract_entry", spy)
    monkeypatch.setenv(MAX_UNPACKED_VARIABLE, "16M")
    assert max_unpacked() == 16 * MiB
    with pytest.raises(FmuLoadError) as info:
        extract_fmu(path)
    assert "over the limit of 16777216 bytes (16.0 MiB)" in str(info.value)
    assert MAX_UNPACKED_VARIABLE in str(info.value)
    assert written == [] and list(tmpdir_watch.iterdir()) == []  # not one file written
    # the same file within a raised limit extracts in full, and is removed after
    monkeypatch.setenv(MAX_UNPACKED_VARIABLE, "128M")
    fmu = extract_fmu(path)
    assert (fmu.unzipped / "resources" / "zeros.bin").stat().st_size == 64 * MiB
    assert "resources/zeros.bin" in written and "sources/model.c" not in written
    fmu.remove()
    assert list(tmpdir_watch.iterdir()) == []


def test_the_default_limit_refuses_what_declares_over_2_gib(c_plant_fmu, tmp_path, tmpdir_watch):
    path = _copy_with(c_plant_fmu, tmp_path / "big.fmu", _entry("resources/big.bin", bytes(4096)))
    _patch_central(path, "resources/big.bin", DEFAULT_MAX_UNPACKED + 1)
    assert zipfile.ZipFile(path).getinfo("resources/big.bin").file_size == 2**31 + 1
    with pytest.raises(FmuLoadError, match=r"over the limit of 2147483648 bytes \(2048.0 MiB\)"):
        extract_fmu(path)
    assert list(tmpdir_watch.iterdir()) == []


def test_a_zip_that_lies_about_a_size_is_stopped_and_removed(c_plant_fmu, tmp_path, tmpdir_watch):
    # the entry declares 1000 bytes and holds 8 MiB: extraction stops at the declared
    # size (the bytes are counted) and the CRC check names the damage
    path = _copy_with(
        c_plant_fmu, tmp_path / "liar.fmu", _entry("resources/big.bin", bytes(8 * MiB))
    )
    _patch_central(path, "resources/big.bin", 1000)
    with pytest.raises(FmuLoadError, match=r"'resources/big.bin' is damaged"):
        extract_fmu(path)
    assert list(tmpdir_watch.iterdir()) == []


def test_too_little_free_space_is_refused_before_writing(c_plant_fmu, tmpdir_watch, monkeypatch):
    import shutil as shutil_module

    real = shutil_module.disk_usage

    def small(path):
        usage = real(path)
        return type(usage)(usage.total, usage.total - 1000, 1000)

    monkeypatch.setattr("mtn_fmu.cosim.archive.shutil.disk_usage", small)
    with pytest.raises(OutputError, match=r"has 1000 bytes \(0.0 MiB\) free \(set TMPDIR"):
        extract_fmu(c_plant_fmu)
    assert list(tmpdir_watch.iterdir()) == []


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"hello", "not a valid FMU: File is not a zip file"),
        ({"a.txt": "x"}, "not a valid FMU: it has no modelDescription.xml"),
        ({"modelDescription.xml": "<fmiModelDescription"}, "not a valid FMU: Couldn't find end"),
    ],
)
def test_not_an_fmu_is_an_input_error(content, message, tmp_path, tmpdir_watch):
    path = tmp_path / "bad.fmu"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        with zipfile.ZipFile(path, "w") as z:
            for name, text in content.items():
                z.writestr(name, text)
    with pytest.raises(FmuLoadError, match=message):
        extract_fmu(path)
    assert list(tmpdir_watch.iterdir()) == []


def test_a_bad_limit_variable_is_an_input_error(monkeypatch):
    monkeypatch.setenv(MAX_UNPACKED_VARIABLE, "lots")
    with pytest.raises(InputError, match="MTN_FMU_MAX_UNPACKED='lots': need a positive number"):
        max_unpacked()
    monkeypatch.setenv(MAX_UNPACKED_VARIABLE, "3G")
    assert max_unpacked() == 3 * 1024**3


# --------------------------------------------------------------------------------------
# ... and through the CLI
# --------------------------------------------------------------------------------------


def _cosim(controller: Path, plant: Path, *extra: str) -> int:
    return main(
        [
            "cosim",
            "--controller",
            str(controller),
            "--plant",
            str(plant),
            "--drive",
            "u->valve_cmd",
            "--feedback",
            "piston_pos->y",
            "--stop-time",
            "0.01",
            "--csv",
            "",
            "--plot",
            "",
            *extra,
        ]
    )


@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_validate_and_cosim_exit_2_on_a_hostile_fmu(
    kind, hostile_dir, built_fmus, tmpdir_watch, capsys
):
    path = hostile_dir / f"{kind}.fmu"
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"mtn-fmu validate: {path}: refused, its entry" in err and HOSTILE[kind][1] in err
    assert _cosim(built_fmus[0], path) == 2
    err = capsys.readouterr().err
    assert f"mtn-fmu cosim: {path}: refused" in err and "Traceback" not in err
    assert list(tmpdir_watch.iterdir()) == []  # the controller, extracted first, removed too


def test_the_cli_refuses_a_bomb_and_runs_the_real_plant(
    c_plant_fmu, built_fmus, tmp_path, tmpdir_watch, monkeypatch, capsys
):
    bomb = _bomb(c_plant_fmu, tmp_path / "bomb.fmu", 64 * MiB)
    monkeypatch.setenv(MAX_UNPACKED_VARIABLE, "16M")
    assert main(["validate", str(bomb)]) == 2
    assert _cosim(built_fmus[0], bomb) == 2
    err = capsys.readouterr().err
    assert err.count("over the limit of 16777216 bytes (16.0 MiB)") == 2
    assert list(tmpdir_watch.iterdir()) == []
    assert main(["validate", str(c_plant_fmu)]) == 0
    assert _cosim(built_fmus[0], c_plant_fmu) == 0
    out = capsys.readouterr().out
    assert "no problems found" in out and "RMSE" in out
    assert list(tmpdir_watch.iterdir()) == []


def test_cosim_says_did_you_mean_for_an_unknown_variable(c_plant_fmu, built_fmus, capsys):
    assert _cosim(built_fmus[0], c_plant_fmu, "--set-controller", "control.kk=1") == 2
    err = capsys.readouterr().err
    assert "no variable 'control.kk' (parameter override; did you mean 'control.k'?)" in err


# --------------------------------------------------------------------------------------
# parameters files
# --------------------------------------------------------------------------------------


def _write(path: Path, text: str) -> Path:
    path.write_text(text, "utf-8")
    return path


def test_a_deeply_nested_parameters_file_is_an_input_error(tmp_path):
    path = _write(tmp_path / "deep.toml", "[parameters]\nx = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(
        InputError, match=r"deep\.toml is not a parameters file: its TOML is nested"
    ):
        read_parameter_file(path)


def test_a_fifo_or_a_device_is_refused_at_once(tmp_path, no_hang):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/zero")):
        with pytest.raises(InputError, match=f"parameters file {path} is not a regular file"):
            read_parameter_file(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("\xff", None),  # written as bytes below
        ("[parameters\n", "is not a TOML file"),
        ("[parameter]\nx = 1\n", "unknown tables ['parameter'] (did you mean 'parameters'?)"),
        ("[structure]\nnn = 3\n[parameters]\nx = 1\n", "unknown key 'nn' (did you mean 'n'?)"),
    ],
)
def test_a_broken_parameters_file_is_an_input_error(text, message, tmp_path):
    path = tmp_path / "p.toml"
    if message is None:
        path.write_bytes(b"[parameters]\nx = '\xff'\n")
        message = "is not UTF-8 text"
    else:
        _write(path, text)
    with pytest.raises(InputError) as info:
        read_parameter_file(path)
    assert message in str(info.value) and str(path) in str(info.value)


TYPES = {"filter.theta": "Real", "filter.order": "Integer", "estimator.law": "Enumeration",
         "control.k": "Real", "flag": "Boolean", "label": "String"}  # fmt: skip


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (
            '"filter.theta" = "0.05"',
            "'filter.theta' is of type Real: it needs a number, not \"0.05\"",
        ),
        ('"filter.theta" = true', "'filter.theta' is of type Real: it needs a number, not true"),
        ('"filter.order" = "2"', "'filter.order' is of type Integer: it needs a number"),
        ("flag = 1", "'flag' is of type Boolean: it needs true or false, not 1"),
        ('"control.kk" = 1.0', "'control.kk' is not a parameter of the FMU (did you mean "),
    ],
)
def test_a_value_of_the_wrong_type_is_refused_naming_the_key(line, message, tmp_path):
    path = _write(tmp_path / "p.toml", f"[parameters]\n{line}\n")
    with pytest.raises(InputError) as info:
        check_parameter_types(read_parameter_file(path), TYPES, "the FMU")
    assert str(info.value).startswith(f"{path}: [parameters] ") and message in str(info.value)
    if "kk" in line:
        assert "'control.k'?" in str(info.value)


def test_values_of_their_types_pass(tmp_path):
    path = _write(
        tmp_path / "p.toml",
        '[parameters]\n"filter.theta" = 0.05\n"filter.order" = 2\n"estimator.law" = "sigma"\n'
        'flag = true\nlabel = "x"\n"control.k" = 2\n',
    )
    check_parameter_types(read_parameter_file(path), TYPES)  # raises nothing


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('"filter.theta" = "0.05"', "'filter.theta' is of type Real: it needs a number"),
        ('"control.kk" = 1.0', "(did you mean 'control.k'?)"),
    ],
)
def test_cosim_and_build_refuse_a_bad_parameters_file(
    text, message, built_fmus, c_plant_fmu, tmp_path, capsys
):
    path = _write(tmp_path / "p.toml", f"[parameters]\n{text}\n")
    assert _cosim(built_fmus[0], c_plant_fmu, "--parameters", str(path)) == 2
    assert main(["build", "--parameters", str(path), "--output-dir", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert err.count(f"{path}: [parameters] ") == 2 and err.count(message) == 2
    assert not (tmp_path / "b").exists() or not list((tmp_path / "b").iterdir())


# --------------------------------------------------------------------------------------
# sweep grids and Monte Carlo counts
# --------------------------------------------------------------------------------------


def _axes(n: int, length: int) -> tuple[SweepParameter, ...]:
    names = ["controller.control.k", "plant.m", "controller.filter.theta", "plant.b"]
    return tuple(SweepParameter(names[i], values=tuple(1.0 + j for j in range(length)))
                 for i in range(n))  # fmt: skip


def test_a_huge_grid_is_refused_before_expansion():
    start = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        SweepSpec("grid", _axes(4, 300))
    assert time.perf_counter() - start < 1.0
    assert "a 300x300x300x300 grid of 8100000000 runs is over the limit of 100000 runs" in str(
        info.value
    )
    assert "set run_limit = 8100000000 in the [sweep] table" in str(info.value)
    # the limit is the file's to raise; at the limit the grid is accepted
    assert SweepSpec("grid", _axes(4, 300), run_limit=300**4).run_limit == 300**4
    assert SweepSpec("grid", _axes(2, 316)).parameters[0].values[-1] == 316.0  # 99 856 runs
    with pytest.raises(ScenarioError, match="Monte Carlo study of 100001 runs is over"):
        SweepSpec("monte_carlo", _axes(1, 2), runs=MAX_SWEEP_RUNS + 1)


def test_the_sweep_cli_refuses_a_huge_grid_and_runs(tmp_path, capsys):
    values = ", ".join(str(1.0 + i / 1000) for i in range(300))
    base = (ROOT / "scenarios" / "paper_step.toml").as_posix()
    path = _write(
        tmp_path / "big.toml",
        f'extends = "{base}"\n[sweep]\nkind = "grid"\n[sweep.parameters]\n'
        f'"controller.control.k" = [{values}]\n"plant.m" = [{values}]\n'
        f'"controller.filter.theta" = [{values}]\n"plant.b" = [{values}]\n',
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--output-dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "sweep: a 300x300x300x300 grid of 8100000000 runs is over the limit" in err
    robust = ROOT / "scenarios" / "sweeps" / "plant_robustness.toml"
    assert main(["sweep", str(robust), "--runs", "200000", "--output-dir", str(out)]) == 2
    assert "Monte Carlo study of 200000 runs is over the limit" in capsys.readouterr().err
    assert not out.exists()
    # the scenario's own limit is read from its [sweep] table
    small = _write(
        tmp_path / "small.toml",
        f'extends = "{base}"\n[sweep]\nkind = "grid"\nrun_limit = 3\n[sweep.parameters]\n'
        '"plant.m" = [30.0, 38.0, 45.0, 50.0]\n',
    )
    with pytest.raises(ScenarioError, match="a 4 grid of 4 runs is over the limit of 3 runs"):
        load_scenario(small)


def test_the_sweep_cli_refuses_a_hostile_fmu_before_any_run(
    hostile_dir, built_fmus, tmp_path, tmpdir_watch, capsys
):
    plant = hostile_dir / "symlink.fmu"
    path = _write(
        tmp_path / "s.toml",
        f'[controller]\nfmu = "{Path(built_fmus[0]).as_posix()}"\n'
        f'[plant]\nfmu = "{plant.as_posix()}"\n[connections]\n'
        'plant_to_controller = { piston_pos = "y" }\ncontroller_to_plant = { u = "valve_cmd" }\n'
        '[reference]\nkind = "step"\nfinal = 1.0\n[run]\nstop_time = 0.01\nstep_size = 1e-4\n'
        '[sweep]\nkind = "grid"\n[sweep.parameters]\n"controller.control.k" = [1.0, 2.0]\n',
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--output-dir", str(out), "--workers", "1"]) == 2
    assert "'resources/link' is a symbolic link" in capsys.readouterr().err
    assert not out.exists() and list(tmpdir_watch.iterdir()) == []


def test_an_ssp_with_a_hostile_entry_or_fmu_is_refused(
    hostile_dir, built_fmus, c_plant_fmu, tmp_path, tmpdir_watch
):
    from mtn_fmu.cosim.libcosim import simulate_ssp_libcosim
    from mtn_fmu.cosim.ssp import write_ssp

    good = write_ssp(
        tmp_path / "loop.ssp",
        built_fmus[0],
        c_plant_fmu,
        plant_to_controller={"piston_pos": "y"},
        controller_to_plant={"u": "valve_cmd"},
        stop_time=0.01,
        step_size=1e-4,
        reference_value=1.0,
    )
    with zipfile.ZipFile(good) as z:
        inner = next(n for n in z.namelist() if n.endswith(f"{c_plant_fmu.stem}.fmu"))
    bad_entry = _copy_with(good, tmp_path / "entry.ssp", _entry("../evil.txt"))
    with pytest.raises(FmuLoadError, match=r"its entry '\.\./evil\.txt' points outside"):
        simulate_ssp_libcosim(bad_entry, 0.01, record=("plant.piston_pos",))
    bad_fmu = tmp_path / "inner.ssp"
    with zipfile.ZipFile(good) as a, zipfile.ZipFile(bad_fmu, "w") as b:
        for info in a.infolist():
            swap = info.filename == inner
            b.writestr(info, (hostile_dir / "symlink.fmu").read_bytes() if swap else a.read(info))
    with pytest.raises(FmuLoadError, match="'resources/link' is a symbolic link"):
        simulate_ssp_libcosim(bad_fmu, 0.01, record=("plant.piston_pos",))
    assert list(tmpdir_watch.iterdir()) == []
    result = simulate_ssp_libcosim(good, 0.01, record=("plant.piston_pos",))
    assert len(result) == 101 and 0.0 < result["plant.piston_pos"][-1] < 1.0
