"""mtn_fmu.outputs: atomic writes, writability, the output lock, input files within limits."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from mtn_fmu.errors import InputError
from mtn_fmu.outputs import (
    OutputError,
    OutputLock,
    atomic_write,
    atomic_write_text,
    check_writable,
    markdown_cell,
    read_input_file,
    remove_outputs,
)


def test_atomic_write_replaces_only_on_success(tmp_path):
    target = tmp_path / "a.csv"
    target.write_text("old\n")
    with pytest.raises(KeyboardInterrupt), atomic_write(target) as f:
        f.write("new, half")
        raise KeyboardInterrupt
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]  # no temporary left
    atomic_write_text(target, "new\n")
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]


def test_a_full_disk_is_an_output_error_and_leaves_nothing(tmp_path, monkeypatch):
    import errno

    import mtn_fmu.outputs as outputs

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = tmp_path / "big.csv"
    target.write_text("previous\n")
    monkeypatch.setattr(outputs.os, "fsync", full)
    with pytest.raises(OutputError, match="disk is full"):
        atomic_write_text(target, "x" * 100_000)
    monkeypatch.undo()
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.csv"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_a_read_only_directory_is_refused_before_the_run(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(InputError, match="not writable"):
            check_writable(ro)
    finally:
        ro.chmod(0o700)


def test_a_file_in_place_of_the_directory_is_refused(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(InputError, match="not writable"):
        check_writable(tmp_path / "f" / "out")


def test_remove_outputs_takes_away_the_previous_report(tmp_path):
    (tmp_path / "junit.xml").write_text("<testsuite failures='0'/>")
    remove_outputs(tmp_path / "junit.xml", tmp_path / "summary.md")
    assert not (tmp_path / "junit.xml").exists()


def test_a_second_run_into_a_locked_directory_is_refused_naming_the_first(tmp_path):
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from mtn_fmu.outputs import OutputLock; "
            f"l = OutputLock({str(tmp_path)!r}).acquire(); print('locked', flush=True); "
            "sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(InputError, match=f"pid {holder.pid}"):
            OutputLock(tmp_path).acquire()
    finally:
        holder.stdin.close()
        holder.wait(10)
    # the lock died with its process: the directory is free again
    with OutputLock(tmp_path):
        pass


def test_input_files_are_regular_and_bounded(tmp_path):
    good = tmp_path / "p.toml"
    good.write_text("a = 1\n")
    assert read_input_file(good, "parameters file") == "a = 1\n"
    with pytest.raises(InputError, match="does not exist"):
        read_input_file(tmp_path / "missing.toml", "parameters file")
    with pytest.raises(InputError, match="not a regular file"):
        read_input_file(tmp_path, "parameters file")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):  # no hang
        read_input_file(fifo, "golden file")
    if os.path.exists("/dev/zero"):
        with pytest.raises(InputError, match="not a regular file"):
            read_input_file("/dev/zero", "golden file")
    with pytest.raises(InputError, match="over the limit of 3 bytes"):
        read_input_file(good, "parameters file", limit=3)
    (tmp_path / "bin").write_bytes(b"\xff\xfe")
    with pytest.raises(InputError, match="not UTF-8"):
        read_input_file(tmp_path / "bin", "scenario file")


def test_markdown_cells_never_split_a_row():
    assert markdown_cell("|u| <= 0.5") == "\\|u\\| <= 0.5"
    row = "| " + " | ".join(markdown_cell(c) for c in ("|W_hat|", "a\nb", 3)) + " |"
    assert row.replace("\\|", "").count("|") == 4
