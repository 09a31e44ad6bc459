"""The README a newcomer reads first: short, the two commands on top, a table of contents
whose links land on headings, relative links (README, CHANGELOG, ``docs/*.md``) that resolve,
and (``slow``) its quick start run as written on an example plant."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: The longest README allowed (issue 29: a page a newcomer reads in five minutes).
MAX_README_LINES = 320
#: The quick start's section, whose first ``bash`` block is run as written.
QUICK_START = "## Quick start: your own plant FMU"
#: The pages whose links are checked: the README, the changelog and the docs pages.
LINKED_PAGES = (README, ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md")))

_FENCE = re.compile(r"^[ \t]*```.*?^[ \t]*```[ \t]*$", re.S | re.M)
_LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)\)")


def _text(path: Path) -> str:
    return path.read_text("utf-8")


def _prose(text: str) -> str:
    """The text without its fenced code blocks (a link or a heading there is not one)."""
    return _FENCE.sub("", text)


def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = heading.strip().lower().replace("`", "")
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(text: str) -> set[str]:
    """Every heading's anchor of a Markdown page (a repeated one numbered as GitHub does)."""
    seen: dict[str, int] = {}
    found = set()
    for line in _prose(text).splitlines():
        match = re.match(r"^(#{1,6}) (.+)$", line)
        if not match:
            continue
        base = _anchor(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    return found


def _section(text: str, heading: str) -> str:
    start = text.index(heading + "\n")
    end = text.find("\n## ", start + len(heading))
    return text[start : end if end >= 0 else len(text)]


def _code_blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", text, re.S | re.M)


def quick_start_commands(text: str | None = None) -> list[str]:
    """The quick start's commands as a user types them: its first ``bash`` block, continued
    lines joined, comments and blank lines left out."""
    block = _code_blocks(_section(text or _text(README), QUICK_START), "bash")[0]
    commands, current = [], ""
    for line in block.splitlines():
        current += line.rstrip()
        if current.endswith("\\"):
            current = current[:-1] + " "
            continue
        command = current.split(" #")[0].strip() if not current.startswith("#") else ""
        if command:
            commands.append(" ".join(command.split()))
        current = ""
    return commands


def test_the_readme_is_short():
    lines = _text(README).splitlines()
    assert len(lines) <= MAX_README_LINES, len(lines)


def test_the_readme_starts_with_the_two_commands():
    """Under the title, first of all, one ``bash`` block of two commands: the first sets up
    and runs the main job, the second sets up and runs the tests as ``.ci/run`` does."""
    lines = _text(README).splitlines()
    assert lines[0] == "# mtn-fmu" and lines[1] == ""
    assert lines[2] == "```bash" and lines[5] == "```", lines[:6]
    main, tests = lines[3], lines[4]
    setup = "python3 -m venv .venv && . .venv/bin/activate && "
    assert main == setup + "pip install -e . && mtn-fmu build && mtn-fmu cosim"
    assert tests == setup + 'pip install -e ".[test]" && python -m pytest -q'
    ci = _text(ROOT / ".ci" / "run")
    assert "python -m pytest -q" in ci  # the README's test command is the one CI runs


def test_the_prerequisites_come_before_the_quick_start():
    """Python's version as ``pyproject.toml`` requires it, and the C compiler, before the
    first section that needs them."""
    text = _text(README)
    requires = re.search(r'requires-python = ">=([\d.]+)"', _text(ROOT / "pyproject.toml"))
    assert requires
    prerequisites = _section(text, "## Prerequisites")
    assert f"Python >= {requires.group(1)}" in prerequisites
    assert "C compiler" in prerequisites and "MinGW-w64" in prerequisites
    assert text.index("## Prerequisites") < text.index(QUICK_START)


def test_the_contents_link_every_section_and_land_on_headings():
    text = _text(README)
    contents = _section(text, "## Contents")
    targets = re.findall(r"^- \[[^\]]+\]\(#([^)]+)\)$", contents, re.M)
    anchors = _anchors(text)
    assert targets, contents
    missing = [t for t in targets if t not in anchors]
    assert not missing, missing
    # every section after the contents is in them, in order
    after = text[text.index("## Contents") :].split("\n", 1)[1]
    sections = [_anchor(h) for h in re.findall(r"^## (.+)$", _prose(after), re.M)]
    assert targets == sections, (targets, sections)


@pytest.mark.parametrize("page", LINKED_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    """Each relative link names a file that exists (from the page's directory), and an
    anchor names a heading of its page."""
    broken = []
    for target in _LINK.findall(_prose(_text(page))):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(target)
        elif anchor and file.suffix == ".md" and anchor not in _anchors(_text(file)):
            broken.append(target)
    assert not broken, broken


def test_the_quick_start_parses_into_its_steps():
    """The block the slow test runs: after building an example plant, its variables, tune,
    cosim with the file, the margins study, the tuned FMU built and run with nothing set."""
    commands = quick_start_commands()
    tools = [shlex.split(c)[:2] for c in commands]
    assert tools[0] == ["mtn-fmu", "build"] and "--example-plants" in commands[0]
    steps = [t[1] for t in tools[1:]]
    assert steps == ["info", "tune", "cosim", "margins", "build", "cosim"], tools
    assert "--parameters tuned.toml" in commands[3] and "--quick" in commands[4]
    assert "--parameters tuned.toml --output-dir dist-tuned" in commands[5]
    assert "--parameters" not in commands[6] and "dist-tuned/" in commands[6]


#: What each quick-start command exits with, measured on the motor-driven link: the margins
#: study exits 1 (24 of its 64 runs miss a target, none diverges), the rest 0.
QUICK_START_EXIT_CODES = (0, 0, 0, 0, 1, 0, 0)


@pytest.mark.slow
@pytest.mark.studies
def test_the_quick_start_runs_as_written(tmp_path):
    """The quick start's commands, as the README writes them, in a fresh directory: each
    exits as measured, and the co-simulation prints the metrics the README shows."""
    commands = quick_start_commands()
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    outputs = []
    for command in commands:
        done = subprocess.run(
            command,
            shell=True,
            executable="/bin/bash",
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=900,
        )
        outputs.append(done.stdout)
        assert done.returncode == QUICK_START_EXIT_CODES[len(outputs) - 1], (
            command,
            done.returncode,
            done.stdout[-2000:],
            done.stderr[-2000:],
        )
    shown = _section(_text(README), QUICK_START)
    # both co-simulations (with the file; the tuned FMU with nothing set) print the metrics
    # the README shows, and the margins study the count of runs it shows
    for index in (3, 6):
        metrics = [line for line in outputs[index].splitlines() if line.startswith("RMSE")]
        assert len(metrics) == 1 and metrics[0] in shown, (commands[index], metrics)
    counts = re.search(r"(\d+) runs in .*: (\d+) run\(s\) miss a target", outputs[4])
    assert counts and counts.group(0).split(": ")[1] in shown, outputs[4][-500:]
    assert f"{counts.group(1)} runs" in shown
    assert (tmp_path / "tuned.toml").is_file() and (tmp_path / "dist-tuned").is_dir()


@pytest.mark.fmu
def test_the_tanks_input_gain_over_the_move_and_its_range():
    """The README and docs/commissioning.md: the conical tank's input gain falls 2.2 times
    over the study's move (0.25 to 0.85 m: its start plus ``--y-step 0.6``) and 2.7 times over
    its range (to 1.05 m), from the plant's own linearisation."""
    from plant_models.c_plants import linearisation

    gain = {h: linearisation("conical_tank", h).input_gain for h in (0.25, 0.85, 1.05)}
    assert gain[0.25] / gain[0.85] == pytest.approx(2.19, abs=0.005)
    assert gain[0.25] / gain[1.05] == pytest.approx(2.69, abs=0.005)
    readme = " ".join(_text(README).split())
    assert "conical tank whose input gain falls 2.2 times over the move" in readme
    page = " ".join(_text(ROOT / "docs" / "commissioning.md").split())
    assert "falls 2.2 times over the move (0.25 to 0.85 m; 2.7 times over its range" in page
