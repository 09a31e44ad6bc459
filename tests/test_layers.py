"""The house: the layers import in one direction, the core runs without FMI, and no
module grows past 700 lines without saying why.

Layers, lowest first (the Layout table, ``docs/layout.md``):

0. the FMI-free core, the modules directly in ``mtn_fmu`` (the algorithm, its parameter
   records and presets, reference and shaping, metrics, the pure-Python loop, the
   parameters file, the figures);
1. the FMU plumbing: ``controller_fmu`` (the variable tables, the FMU writer, the Python
   slaves, the native build) and ``plant_models`` (the plants and their FMUs);
2. the tools that drive FMUs: ``mtn_fmu.cosim`` (loader, runner, masters),
   ``mtn_fmu.studies``, ``mtn_fmu.commissioning``, ``mtn_fmu.build`` (every FMU the project
   makes), ``mtn_fmu.fuzz`` (every native FMU's fuzzers);
3. the command line, ``mtn_fmu.cli``.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("mtn_fmu", "controller_fmu", "plant_models")

#: Longest module allowed without a reason in its docstring.
MAX_LINES = 700
#: The phrase a longer module's docstring carries, followed by its reason.
LONG_MODULE_REASON = "Longer than 700 lines because"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {
        _module_name(p): p
        for package in PACKAGES
        for p in (ROOT / package).rglob("*.py")
        if ".venv" not in p.parts
    }


def layer(module: str) -> int:
    """The layer of a project module (see the module docstring)."""
    if module.startswith("mtn_fmu.cli"):
        return 3
    if module.startswith(("mtn_fmu.cosim", "mtn_fmu.studies", "mtn_fmu.commissioning")):
        return 2
    if module in ("mtn_fmu.build", "mtn_fmu.fuzz"):
        return 2
    if module.startswith(("controller_fmu", "plant_models")):
        return 1
    assert module == "mtn_fmu" or module.count(".") == 1, module
    return 0


#: The core's modules (``mtn_fmu.<name>`` of layer 0, no subpackage) in a fresh interpreter.
CORE_MODULES = sorted(
    p.stem
    for p in (ROOT / "mtn_fmu").glob("*.py")
    if p.stem != "__init__" and layer(f"mtn_fmu.{p.stem}") == 0
)


def package(module: str) -> str:
    """The package a module belongs to for the cycle check: the core, each tools
    subpackage, ``controller_fmu``, ``controller_fmu.native``, ``plant_models``."""
    parts = module.split(".")
    if parts[0] == "mtn_fmu":
        if len(parts) > 1 and (ROOT / "mtn_fmu" / parts[1]).is_dir():
            return ".".join(parts[:2])
        return "mtn_fmu" if layer(module) == 0 else module
    if parts[0] == "controller_fmu" and len(parts) > 1 and parts[1] == "native":
        return "controller_fmu.native"
    return parts[0]


def imports(path: Path, module: str) -> set[str]:
    """Every project module ``path`` imports, at module level or inside a function."""
    found: set[str] = set()
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text("utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = module.split(".")
                base = base if is_package else base[:-1]
                base = base[: len(base) - node.level + 1]
                names = [".".join([*base, node.module] if node.module else base)]
            else:
                names = [node.module or ""]
            names += [f"{names[0]}.{a.name}" for a in node.names]
        else:
            continue
        found |= {n for n in names if n.split(".")[0] in PACKAGES}
    return found


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {
        m: {r for n in imports(p, m) if (r := _resolve(n, modules)) and r != m}
        for m, p in modules.items()
    }


def test_every_import_goes_down_or_across_the_layers():
    upward = [
        f"{m} (layer {layer(m)}) imports {d} (layer {layer(d)})"
        for m, deps in _graph().items()
        for d in deps
        if layer(d) > layer(m)
    ]
    assert not upward, "\n".join(upward)


def test_no_import_cycle_between_packages():
    edges: dict[str, set[str]] = {}
    for m, deps in _graph().items():
        for d in deps:
            if package(d) != package(m):
                edges.setdefault(package(m), set()).add(package(d))
    # depth-first search for a back edge
    state: dict[str, int] = {}
    cycles: list[str] = []

    def visit(node: str, trail: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join([*trail[trail.index(nxt) :], nxt]))
            elif nxt not in state:
                visit(nxt, [*trail, nxt])
        state[node] = 2

    for start in sorted(edges):
        if start not in state:
            visit(start, [start])
    assert not cycles, "\n".join(cycles)


def test_the_core_imports_neither_fmpy_nor_the_fmu_plumbing():
    # a fresh interpreter: this session has loaded everything already
    code = (
        "import sys\n"
        f"for name in {CORE_MODULES!r}:\n"
        "    __import__('mtn_fmu.' + name)\n"
        "import mtn_fmu\n"
        "loaded = sorted({m.split('.')[0] for m in sys.modules}"
        " & {'fmpy', 'controller_fmu', 'plant_models', 'pythonfmu'})\n"
        "print(','.join(loaded))\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert run.stdout.strip() == "", f"the core loaded {run.stdout.strip()}"
    assert "controller" in CORE_MODULES and "simulation" in CORE_MODULES


@pytest.mark.parametrize("module", sorted(_modules()))
def test_a_long_module_says_why(module):
    path = _modules()[module]
    lines = len(path.read_text("utf-8").splitlines())
    if lines > MAX_LINES:
        doc = ast.get_docstring(ast.parse(path.read_text("utf-8"))) or ""
        assert LONG_MODULE_REASON in doc.replace("\n", " "), (
            f"{module} has {lines} lines; split it, or say in its docstring "
            f"'{LONG_MODULE_REASON} ...'"
        )


def test_the_layer_rules_catch_an_upward_import(tmp_path):
    # the check itself: a core module importing the runner is found
    fake = tmp_path / "mtn_fmu" / "bad.py"
    fake.parent.mkdir()
    fake.write_text("def f():\n    from mtn_fmu.cosim import cosimulate\n")
    found = imports(fake, "mtn_fmu.bad")
    assert "mtn_fmu.cosim" in found
    assert layer("mtn_fmu.bad") == 0 < layer("mtn_fmu.cosim")


def _layout_section() -> str:
    """``docs/layout.md``, the page the README's Layout section links (its whole table)."""
    page = (ROOT / "docs" / "layout.md").read_text("utf-8")
    assert page.startswith("# Layout\n")
    readme = (ROOT / "README.md").read_text("utf-8")
    assert "## Layout\n" in readme and "(docs/layout.md)" in readme
    return page


def test_the_layout_page_names_every_module_and_package():
    """The Layout table (``docs/layout.md``) and the house agree: every module of the core
    and every package of the tools is in it, in its layer's rows, and every path it names
    exists."""
    layout = _layout_section()
    rows = [line for line in layout.splitlines() if line.startswith("| ")]
    text_of_layer: dict[str, str] = {}
    current = ""
    for row in rows[1:]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        current = cells[0] or current
        text_of_layer[current] = text_of_layer.get(current, "") + " " + cells[1]
    core = text_of_layer["0 core"]
    for name in CORE_MODULES:
        assert f"`{name}.py`" in core or f"`mtn_fmu/{name}.py`" in core, name
    tools = text_of_layer["2 tools"]
    for package in ("cosim", "studies", "commissioning"):
        assert f"`mtn_fmu/{package}/`" in tools, package
    for module in ("build", "fuzz"):
        assert f"`{module}.py`" in tools or f"`mtn_fmu/{module}.py`" in tools, module
    assert "`mtn_fmu/cli/`" in text_of_layer["3 CLI"]
    for package in ("controller_fmu/", "controller_fmu/native/", "plant_models/"):
        assert f"`{package}`" in text_of_layer["1 FMU plumbing"], package
    # every path from the repository's top (a relative one, `c/`, is its row's package's)
    tops = {p.name for p in ROOT.iterdir()}
    paths = {
        path
        for path in re.findall(r"`([\w./-]+/(?:[\w.-]+\.(?:py|md))?)`", layout)
        if path.split("/")[0] in tops
    }
    assert len(paths) > 20
    missing = [path for path in sorted(paths) if not (ROOT / path).exists()]
    assert not missing, missing
