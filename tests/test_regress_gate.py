"""``mtn-fmu regress`` never passes falsely (issue 27): a golden file that cannot judge a run
(a NaN or inf, a missing column, a short series, times out of order, unparsable text, a
FIFO or ``/dev/zero``) is refused with exit 2 before anything runs; a band never holds on a
NaN; stale reports are removed first, a full disk is exit 1 with nothing truncated left; a
run that raises fails with its cause while the others run; bad scenario files (nested too
deeply, too large, not regular) are exit 2 naming the file.

Most tests refuse their input before any co-simulation (milliseconds); the runs are the
0.02 s variant of ``scenarios/ci/paper_step_ci.toml`` (about a second with its FMU build)
and, once, the 0.5 s CI scenario itself.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from mtn_fmu import outputs
from mtn_fmu.cli import main
from mtn_fmu.outputs import OutputLock
from mtn_fmu.studies import regress
from mtn_fmu.studies.golden import check_golden, golden_columns, read_golden
from mtn_fmu.studies.scenario import ScenarioError, load_scenario, read_signal_csv

ROOT = Path(__file__).resolve().parents[1]
CI_STEP = ROOT / "scenarios" / "ci" / "paper_step_ci.toml"
SHIPPED_GOLDEN = ROOT / "scenarios" / "golden" / "paper_step_ci.csv"
LOOSE = "[thresholds]\nRMSE = 1.0\nMAE = 1.0\nMAPE = 100.0\nfinal_error = 1.0\n"
#: The user's scenario of issue 27: the controller gain changed from 2.0 to 3.0.
K3 = '[controller.parameters]\n"control.k" = 3.0\n'


def _regress(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["regress", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def _scenario(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{CI_STEP.as_posix()}"\n{body}', "utf-8")
    return path


def _corrupted(tmp_path: Path, edit: Callable[[list[str]], list[str]]) -> Path:
    """A scenario with ``control.k = 3.0`` against a copy of the shipped golden file
    edited by ``edit`` (on its lines, the header first)."""
    lines = SHIPPED_GOLDEN.read_text("utf-8").splitlines()
    golden = tmp_path / "golden.csv"
    golden.write_text("\n".join(edit(lines)) + "\n", "utf-8")
    return _scenario(tmp_path, "k3", f'{K3}[golden]\nfile = "{golden.as_posix()}"\n')


def _set(line: str, column: int, value: str) -> str:
    cells = line.split(",")
    cells[column] = value
    return ",".join(cells)


def _all_nan(lines: list[str]) -> list[str]:
    return lines[:1] + [",".join([x.split(",")[0], *["nan"] * 4]) for x in lines[1:]]


def _column(name: str) -> int:
    return SHIPPED_GOLDEN.read_text("utf-8").splitlines()[0].split(",").index(name)


#: name: (edit of the golden file's lines, what the message must say)
BAD_GOLDEN = {
    "all_nan": (_all_nan, "column 'y', row 1 (line 2): nan is not a finite number"),
    "one_inf": (
        lambda ls: [*ls[:57], _set(ls[57], _column("u"), "inf"), *ls[58:]],
        "column 'u', row 57 (line 58): inf is not a finite number (1 of its 1401",
    ),
    "one_minus_inf_time": (
        lambda ls: [*ls[:900], _set(ls[900], 0, "-inf"), *ls[901:]],
        "column 'time', row 900 (line 901): -inf is not a finite number",
    ),
    "missing_column": (
        lambda ls: [",".join(x.split(",")[:-1]) for x in ls],
        "no column 'u' (it has 'time', 'y', 'w_norm', 'inv_b_hat')",
    ),
    "short_series": (lambda ls: ls[:701], "a short series: 700 rows from t = 0 to 0.0699 s"),
    "gap": (lambda ls: [*ls[:300], *ls[301:]], "t = 0.0299 s is missing (1 points are)"),
    "header_only": (lambda ls: ls[:1], "a header and no rows"),
    "duplicated_time": (
        lambda ls: [*ls[:11], ls[10], *ls[11:]],
        "column 'time', row 11 (line 12): 0.0009 repeats the time of the row before",
    ),
    "swapped_rows": (
        lambda ls: [*ls[:20], ls[21], ls[20], *ls[22:]],
        "column 'time', row 21 (line 22): 0.0019 goes back from the row before",
    ),
    "not_a_number": (
        lambda ls: [*ls[:3], _set(ls[3], 1, "0.12abc"), *ls[4:]],
        "column 'y', row 3 (line 4): '0.12abc' is not a number",
    ),
    "empty_cell": (
        lambda ls: [*ls[:5], _set(ls[5], 2, ""), *ls[6:]],
        "column 'w_norm', row 5 (line 6): '' is not a number",
    ),
    "ragged_row": (
        lambda ls: [*ls[:8], ls[8] + ",1.0", *ls[9:]],
        "row 8 (line 9) has 6 values, the header 5 columns",
    ),
    "empty": (lambda ls: [], "empty, no header row"),
    "duplicate_header": (
        lambda ls: [ls[0].replace("w_norm", "y"), *ls[1:]],
        "column 'y' appears twice in the header",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_GOLDEN))
def test_unusable_golden_exits_2_before_running(tmp_path, capsys, monkeypatch, case):
    """Each file is refused naming file, column and row; nothing is co-simulated."""
    edit, expected = BAD_GOLDEN[case]
    path = _corrupted(tmp_path, edit)
    ran = []
    monkeypatch.setattr(regress, "run_in_worker", lambda *a: ran.append(a))
    report = tmp_path / "r"
    code, out, err = _regress(capsys, str(path), "--report-dir", str(report))
    assert code == 2, out + err
    assert "PASSED" not in out + err and not ran
    assert f"golden file {tmp_path / 'golden.csv'}" in err and expected in err, err
    case_el = ET.parse(report / "junit.xml").getroot().find("testsuite/testcase")
    assert case_el is not None and case_el.find("error") is not None
    assert expected in case_el.find("error").get("message", "")


def test_the_users_case_fails_against_the_real_golden(tmp_path, capsys):
    """Issue 27 as reported: ``control.k = 3.0`` passed against an all-NaN golden; against
    the shipped golden it fails through the band (and the NaN copy is refused, above)."""
    path = _scenario(tmp_path, "k3", K3)
    code, out, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 1, out + err
    assert "FAILED k3" in err and "outside the band" in err
    (tmp_path / "nan").mkdir()
    nan = _corrupted(tmp_path / "nan", _all_nan)
    code, out, err = _regress(capsys, str(nan), "--report-dir", str(tmp_path / "r"))
    assert code == 2 and "PASSED" not in out + err


def _synthetic(stop_time: float = 0.01):
    """A scenario (no FMU runs) and a result of it: smooth made-up signals on its grid."""
    scenario = load_scenario(CI_STEP).with_changes(stop_time=stop_time)
    t = scenario.run.times()
    names = ("time", *scenario.golden.names)
    data = np.zeros(t.size, dtype=[(n, float) for n in names])
    data["time"] = t
    for j, n in enumerate(scenario.golden.names, start=1):
        data[n] = np.sin(j * 50 * t) + j
    return scenario, data


def test_band_never_holds_on_nan():
    """``not (d <= allowed)``: a NaN or inf in the result is outside the band, and a
    golden column holding one is refused by the check itself."""
    scenario, data = _synthetic()
    golden = golden_columns(scenario, data)
    assert all(c.passed and c.outside == 0 for c in check_golden(scenario, data, golden))
    k = int(np.flatnonzero(np.isin(data["time"], golden["time"]))[7])
    data["y"][k] = np.nan
    data["u"][k] = np.inf
    by_signal = {c.signal: c for c in check_golden(scenario, data, golden)}
    for s in ("y", "u"):
        assert not by_signal[s].passed and by_signal[s].outside == 1
        assert by_signal[s].worst_time == data["time"][k]
        assert by_signal[s].max_deviation == np.inf
    assert by_signal["w_norm"].passed
    golden["w_norm"][3] = np.nan
    with pytest.raises(ValueError, match=r"column 'w_norm', row 4 \(line 5\): nan"):
        check_golden(scenario, data, golden)


def test_golden_points_beyond_the_spec_are_compared_too():
    """A golden file with every communication point (FMPy's) fits, and is compared at
    each; one cut short by its last point does not."""
    scenario, data = _synthetic(stop_time=0.2)
    assert scenario.golden.indices(scenario.run).size == 1101 < data.size == 2001
    full = {n: np.asarray(data[n], dtype=float) for n in ("time", *scenario.golden.names)}
    assert all(c.points == 2001 and c.passed for c in check_golden(scenario, data, full))
    cut = {n: v[:-1] for n, v in full.items()}
    with pytest.raises(ValueError, match=r"a short series: 2000 rows .* t = 0.2 s is missing"):
        check_golden(scenario, data, cut)


@pytest.fixture(scope="module")
def short_golden(tmp_path_factory):
    """The 0.02 s variant of the CI step and its golden file, written by --update-golden."""
    tmp = tmp_path_factory.mktemp("golden")
    body = f'[run]\nstop_time = 0.02\n[golden]\nfile = "short.csv"\n{LOOSE}'
    path = _scenario(tmp, "short", body)
    assert main(["regress", str(path), "--report-dir", str(tmp / "r"), "--update-golden"]) == 0
    return path


def _variant(tmp_path: Path, short_golden: Path, name: str, parameters: str = "") -> Path:
    """A scenario of the 0.02 s variant against its golden, with controller parameters."""
    golden = (short_golden.parent / "short.csv").as_posix()
    body = f'[run]\nstop_time = 0.02\n[golden]\nfile = "{golden}"\n{LOOSE}'
    return _scenario(tmp_path, name, body + f"[controller.parameters]\n{parameters}")


def test_a_run_that_raises_fails_with_its_cause_and_the_others_run(
    tmp_path, capsys, monkeypatch, short_golden
):
    """An unexpected exception in one scenario's run: that scenario FAILED with the
    exception's type and message (junit type, traceback), the next one still runs and
    passes, exit 1; the stale reports of an earlier all-passed run are gone first."""
    report = tmp_path / "r"
    report.mkdir()
    (report / "junit.xml").write_text('<testsuites failures="0"/>')
    (report / "boom.png").write_bytes(b"stale")
    real = regress.run_scenario

    def run(scenario, *fmus):
        if scenario.name == "boom":
            raise ZeroDivisionError("injected in the test")
        return real(scenario, *fmus)

    monkeypatch.setattr(regress, "run_scenario", run)
    boom = _variant(tmp_path, short_golden, "boom")
    fine = _variant(tmp_path, short_golden, "fine")
    code, out, err = _regress(capsys, str(boom), str(fine), "--report-dir", str(report))
    assert code == 1, out + err
    assert "FAILED boom" in err and "the run raised ZeroDivisionError: injected in the test" in err
    assert "PASSED fine" in out and "1 passed, 1 failed, 0 errors" in out
    assert not (report / "boom.png").exists()
    suite = ET.parse(report / "junit.xml").getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures")) == ("2", "1")
    failure = suite.find("testcase[@name='boom']/failure")
    assert failure is not None and failure.get("type") == "ZeroDivisionError"
    assert "Traceback" in failure.text and "injected in the test" in failure.text


def test_full_disk_exits_1_and_leaves_no_report(tmp_path, capsys, monkeypatch, short_golden):
    """ENOSPC on every write (``os.fsync``, as in tests/test_outputs.py) after a run that
    fails: exit 1 with the OutputError's message, the verdict printed, the stale junit.xml
    of an earlier run gone and nothing truncated under any name."""
    report = tmp_path / "r"
    report.mkdir()
    (report / "junit.xml").write_text('<testsuites failures="0"/>')
    (report / "summary.md").write_text("# mtn-fmu regress: 1 passed\n")
    changed = _variant(tmp_path, short_golden, "changed", '"control.k" = 2.1\n')

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(outputs.os, "fsync", full)
    code, out, err = _regress(capsys, str(changed), "--report-dir", str(report))
    assert code == 1, out + err
    assert "FAILED changed" in err and "outside the band" in err
    assert f"could not write {report / 'summary.md'}: the disk is full" in err
    assert "record not kept: OutputError" in err and "no reports written" in err
    assert sorted(p.name for p in report.iterdir()) == [OutputLock.NAME]


def test_an_unwritable_or_busy_report_dir_exits_2_before_running(
    tmp_path, capsys, monkeypatch, short_golden
):
    ran = []
    monkeypatch.setattr(regress, "run_in_worker", lambda *a: ran.append(a))
    path = _variant(tmp_path, short_golden, "v")
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, _, err = _regress(capsys, str(path), "--report-dir", str(blocker / "r"))
    assert code == 2 and "is not writable" in err
    with OutputLock(tmp_path / "busy"):
        code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "busy"))
    assert code == 2 and f"in use by another mtn-fmu run (pid {os.getpid()})" in err
    assert not ran


def test_a_record_never_overwrites_the_golden(tmp_path, capsys, monkeypatch):
    """The golden file in the report directory under the scenario's name: a failed run
    would replace it with its own result, so it is refused and the golden stays."""
    ran = []
    monkeypatch.setattr(regress, "run_in_worker", lambda *a: ran.append(a))
    report = tmp_path / "r"
    report.mkdir()
    golden = report / "k3.csv"
    golden.write_bytes(SHIPPED_GOLDEN.read_bytes())
    path = _scenario(tmp_path, "k3", f'{K3}[golden]\nfile = "{golden.as_posix()}"\n')
    code, _, err = _regress(capsys, str(path), "--report-dir", str(report))
    assert code == 2 and "an input file; choose another --report-dir" in err
    assert golden.read_bytes() == SHIPPED_GOLDEN.read_bytes() and not ran


def test_an_empty_directory_is_not_a_pass(tmp_path, capsys):
    (tmp_path / "none").mkdir()
    code, out, err = _regress(capsys, str(tmp_path / "none"), "--report-dir", str(tmp_path))
    assert code == 2 and "holds no scenario file" in err and "passed" not in out


def test_fifo_and_dev_zero_are_refused_at_once(tmp_path):
    """As scenario and as golden files, in one batch: four errors, exit 2, in a
    subprocess that a hang or an endless read would run into its timeout."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    golden_fifo = _scenario(tmp_path, "golden_fifo", f'[golden]\nfile = "{fifo}"\n')
    golden_zero = _scenario(tmp_path, "golden_zero", '[golden]\nfile = "/dev/zero"\n')
    args = [str(fifo), "/dev/zero", str(golden_fifo), str(golden_zero)]
    code = "import sys; from mtn_fmu.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-c", code, "regress", *args, "--report-dir", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"{fifo}: scenario file is not a regular file" in proc.stderr
    assert "/dev/zero: scenario file is not a regular file" in proc.stderr
    assert f"golden file {fifo} is not a regular file" in proc.stderr
    assert "golden file /dev/zero is not a regular file" in proc.stderr
    assert "0 passed, 0 failed, 4 errors" in proc.stdout


def test_golden_reader_refuses_special_and_huge_files(tmp_path, monkeypatch):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    scenario = load_scenario(_scenario(tmp_path, "f", f'[golden]\nfile = "{fifo}"\n'))
    with pytest.raises(ValueError, match="is not a regular file"):
        read_golden(scenario)
    big = tmp_path / "big.csv"
    with big.open("wb") as f:
        f.truncate(2000)
    monkeypatch.setattr("mtn_fmu.studies.golden.GOLDEN_FILE_LIMIT", 1000)
    scenario = load_scenario(_scenario(tmp_path, "b", f'[golden]\nfile = "{big}"\n'))
    with pytest.raises(ValueError, match="2000 bytes, over the limit of 1000 bytes"):
        read_golden(scenario)


BAD_TOML = {
    "deep_arrays": ("x = " + "[" * 5000 + "]" * 5000 + "\n", "not valid TOML: nested too deeply"),
    "deep_inline": ("x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "nested too deeply"),
    "deep_tables": ("[" + ".".join(["a"] * 3000) + "]\n", "nested deeper than 16"),
    "binary": ("\udcff[run]\n", "scenario file is not UTF-8 text"),
    "huge": ("# " + "x" * (1024 * 1024) + "\n", "over the limit of 1048576 bytes"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_scenario_file_exits_2_naming_it(tmp_path, capsys, case):
    text, expected = BAD_TOML[case]
    path = tmp_path / f"{case}.toml"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    code, _, err = _regress(capsys, str(path), "--report-dir", str(tmp_path / "r"))
    assert code == 2
    assert f"{path}: " in err and expected in err, err
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.path == path


def test_a_long_extends_chain_is_refused(tmp_path):
    (tmp_path / "f0.toml").write_text("[run]\nstop_time = 1\n")
    for i in range(1, 40):
        (tmp_path / f"f{i}.toml").write_text(f'extends = "f{i - 1}.toml"\n')
    with pytest.raises(ScenarioError, match="more than 16 files extend one another"):
        load_scenario(tmp_path / "f39.toml")


def test_a_plant_that_turns_nan_fails_and_writes_no_golden(tmp_path, capsys):
    """The fault-injection plant's NaN outputs from t = 0.01 s (a real C FMU): the run
    fails (the controller refuses the NaN), its partial record is kept whole, and
    ``--update-golden`` writes no golden file from it."""
    from fmus.build_fault_plant import FAULT_MODES, build_fault_plant_fmu

    fmu = build_fault_plant_fmu(tmp_path / "fmu")
    path = tmp_path / "nan.toml"
    path.write_text(
        f"""[controller]
build = {{ n = 3, t = 1, approximator = "mtn" }}
[plant]
fmu = "{fmu.as_posix()}"
[plant.parameters]
fault_mode = {float(FAULT_MODES["nan"])}
fault_time = 0.01
[connections]
plant_to_controller = {{ piston_pos = "y" }}
controller_to_plant = {{ u = "valve_cmd" }}
[reference]
kind = "step"
final = 0.01
[run]
stop_time = 0.02
[golden]
file = "nan.csv"
[golden.signals]
piston_pos = {{ atol = 1e-9 }}
""",
        "utf-8",
    )
    report = tmp_path / "r"
    code, out, err = _regress(capsys, str(path), "--report-dir", str(report), "--update-golden")
    assert code == 1, out + err
    assert "FAILED nan" in err and "co-simulation stopped at t = 0.0101 s" in err
    assert not (tmp_path / "nan.csv").exists()
    partial = read_signal_csv(report / "nan.partial.csv")
    assert partial["time"][-1] == pytest.approx(0.0101)
    assert sorted(p.name for p in report.iterdir()) == [
        OutputLock.NAME,
        "junit.xml",
        "nan.partial.csv",
        "summary.md",
    ]


def test_an_interrupted_run_leaves_no_stale_report(tmp_path, capsys, monkeypatch, short_golden):
    """Ctrl-C in the middle of a batch: the earlier run's junit.xml (all passed) and
    summary.md are replaced by this run's, marked incomplete, the scenario skipped; exit
    130 with one line."""
    report = tmp_path / "r"
    report.mkdir()
    (report / "junit.xml").write_text('<testsuites failures="0"/>')
    (report / "summary.md").write_text("# mtn-fmu regress: 1 passed\n")

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(regress, "run_in_worker", interrupted)
    path = _variant(tmp_path, short_golden, "v")
    code, out, err = _regress(capsys, str(path), "--report-dir", str(report))
    assert code == 130 and out == "", out + err
    assert err == (
        "mtn-fmu regress: interrupted (SIGINT): 0 of 1 scenarios run; "
        "summary.md and junit.xml written for them\n"
    )
    assert sorted(p.name for p in report.iterdir()) == [
        OutputLock.NAME,
        "junit.xml",
        "summary.md",
    ]
    suite = ET.parse(report / "junit.xml").getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("skipped")) == ("1", "1")
    assert suite.find("properties/property[@name='incomplete']").get("value") == (
        "interrupted by SIGINT"
    )
    assert "INCOMPLETE: interrupted by SIGINT" in (report / "summary.md").read_text()
