"""Imports between the library's modules point one way (no import circles).

The graph is read from the source with :mod:`ast` (every ``import``, also those inside
functions), so a circle is caught even when a lazy import would hide it at run time.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import randlidar_cli

PACKAGE = Path(randlidar_cli.__file__).parent


def _imports(path: Path, package: str) -> set[str]:
    """Dotted names of the ``randlidar_cli`` modules a file imports (anywhere in it)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the file's package
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)  # `from pkg import module`
    return {m for m in out if m.startswith("randlidar_cli")}


def _graph(subpackage: str) -> dict[str, set[str]]:
    """Import edges among the modules of a sub-package, its ``__init__`` included (as the
    package's own name: ``from randlidar_cli.simulator import X`` is an edge to it)."""
    root = PACKAGE / subpackage
    package = f"randlidar_cli.{subpackage}"
    return _edges({package if p.stem == "__init__" else f"{package}.{p.stem}": p
                   for p in root.glob("*.py")}, package)


def _edges(names: dict[str, Path], package: str) -> dict[str, set[str]]:
    """``{module: the modules of names it imports}`` (a module's name for itself, as in
    an ``__init__``'s ``from package import module``, is no edge)."""
    return {name: (_imports(path, package) & set(names)) - {name}
            for name, path in names.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as a list of modules, or ``None``."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_cycle_finder_finds_a_planted_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycle(graph) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_import_reader_sees_lazy_and_relative_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("from . import noise\n"
                   "def f():\n    from randlidar_cli.simulator.scan import scan_jobs\n")
    found = _imports(src, "randlidar_cli.simulator")
    assert "randlidar_cli.simulator.noise" in found
    assert "randlidar_cli.simulator.scan" in found


def test_simulate_modules_import_one_way():
    graph = _graph("simulator")
    # the circles issue 13 removed, by name, so the graph is known to be read
    assert "randlidar_cli.simulator.detection" in graph["randlidar_cli.simulator.noise"]
    assert "randlidar_cli.simulator.scan" in graph["randlidar_cli.simulator.scenes"]
    assert "randlidar_cli.simulator.render" in graph["randlidar_cli.simulator.scenes"]
    assert "randlidar_cli.simulator.run" in graph["randlidar_cli.simulator"]
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_graph_sees_a_module_importing_its_own_package(tmp_path):
    """The loop issue 13 left: the package's __init__ imports a module (lazily) that
    imports a name from the package; the graph holds both edges, so it is a circle."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("def f():\n    from randlidar_cli.pkg import scenes\n")
    (pkg / "scenes.py").write_text("from randlidar_cli.pkg import TraceSpec\n")
    names = {"randlidar_cli.pkg": pkg / "__init__.py",
             "randlidar_cli.pkg.scenes": pkg / "scenes.py"}
    graph = _edges(names, "randlidar_cli.pkg")
    assert _cycle(graph) == ["randlidar_cli.pkg", "randlidar_cli.pkg.scenes",
                             "randlidar_cli.pkg"]


def test_no_simulate_module_imports_its_package():
    """Modules import each other by their own names (``.render``, ``.scenes``), never the
    package: its ``__init__`` only re-exports, so importing it runs no circle."""
    graph = _graph("simulator")
    assert sorted(m for m, edges in graph.items() if "randlidar_cli.simulator" in edges) == []


@pytest.mark.parametrize("module", sorted(p.stem for p in (PACKAGE / "simulator").glob("*.py")
                                          if p.stem != "__init__"))
def test_each_simulate_module_imports_alone(module):
    """Imported first, in a fresh interpreter (a circle through top-level names fails)."""
    run = subprocess.run([sys.executable, "-c", f"import randlidar_cli.simulator.{module}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr


def test_analysis_does_not_import_the_simulator():
    """Analyses take arrays; the simulator is apart (its fields are passed in)."""
    offenders = {p.name: sorted(m for m in _imports(p, "randlidar_cli.analysis")
                                if m.startswith("randlidar_cli.simulator"))
                 for p in (PACKAGE / "analysis").glob("*.py")}
    assert {k: v for k, v in offenders.items() if v} == {}


def _third_party(path: Path) -> set[str]:
    """Top-level names of every module a file imports (anywhere in it)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out


def test_click_commands_do_no_numerics():
    """cli/ parses, calls the library and renders: no module of it imports numpy, scipy,
    h5py or matplotlib (arithmetic on data, files and figures are the library's)."""
    heavy = {"numpy", "scipy", "h5py", "matplotlib"}
    offenders = {p.name: sorted(_third_party(p) & heavy)
                 for p in (PACKAGE / "cli").glob("*.py")}
    assert {k: v for k, v in offenders.items() if v} == {}
    assert "numpy" in _third_party(PACKAGE / "analysis" / "ranging.py")  # the reader works
