"""Imports between the library's modules point one way: no import circles, and down the
documented layer order (``randlidar_cli/__init__.py``, README Layout)::

    cli -> batch -> api -> results/plotting -> analysis/simulator -> io
        -> waveform/units/errors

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


#: The layers, top first: a module imports from its own layer and those below it only.
#: The last is the vocabulary every layer shares (the data object, quantities, errors,
#: atomic files, the JSON encoder, the task executor).
LAYERS = (
    {"cli", "__main__", "fuzzing", "testing"},  # click commands; the fuzzer, the emulator
    {"batch", "watching"},                  # many captures: a call per command; as they come
    {"api", "report", "instrument"},        # one analysis -> a result; a results file ->
                                            # a report; a live oscilloscope -> captures
    {"results", "plotting"},
    {"analysis", "simulator"},
    {"io", "capture_info"},
    {"waveform", "units", "errors", "atomic", "jsonio", "campaign",
     "report.numbers"},                     # the one number formatter (imports units only)
)

#: Modules placed apart from their package (the rest of ``report`` renders results files).
APART = ("report.numbers",)

#: Below ``batch``/``api``, ``cli`` may use only the shared vocabulary (exit statuses,
#: quantities, --json, the cluster options' checks): no analysis, reader, results file or
#: figure but through the public calls.
CLI_MAY_IMPORT = set().union(*LAYERS[:3], LAYERS[-1])

#: Imports against the order that are known and being removed (watch hashes a capture
#: with results.sha256); each must still exist, so the list only shrinks.
KNOWN = {("cli/watch.py", "results")}


def _top(module: str, root: Path) -> str | None:
    """The top-level part of ``randlidar_cli.X...`` (None for the package's own names:
    ``randlidar_cli``, ``__version__``, the lazily exported public names)."""
    parts = module.split(".")
    if len(parts) < 2 or not (root / parts[1]).is_dir() and not (
            root / f"{parts[1]}.py").is_file():
        return None
    for apart in APART:
        if ".".join(parts[1:]).startswith(apart):
            return apart
    return parts[1]


def _layer_of(name: str) -> int:
    for i, layer in enumerate(LAYERS):
        if name in layer:
            return i
    raise AssertionError(f"randlidar_cli.{name} is in no layer of tests/test_import_layers."
                         "LAYERS: place it (and say so in randlidar_cli/__init__.py)")


def _upward(root: Path = PACKAGE) -> dict[tuple[str, str], int]:
    """``{(file, imported top-level module): line count}`` for every import that points up
    the layer order (or from cli to a layer it may not use)."""
    found: dict[tuple[str, str], int] = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        here = rel.parts[0].removesuffix(".py")
        dotted = ".".join(rel.with_suffix("").parts)
        here = next((apart for apart in APART if dotted.startswith(apart)), here)
        if here == "__init__":
            continue  # the package's lazy facade imports nothing itself
        package = ".".join(["randlidar_cli", *rel.parts[:-1]])
        for module in _imports(path, package):
            there = _top(module, root)
            if there is None or there == here:
                continue
            wrong = _layer_of(there) < _layer_of(here) or (
                here == "cli" and there not in CLI_MAY_IMPORT)
            if wrong:
                key = (rel.as_posix(), there)
                found[key] = found.get(key, 0) + 1
    return found


def test_every_module_is_in_a_layer():
    names = {p.name.removesuffix(".py") for p in PACKAGE.iterdir()
             if p.suffix == ".py" or (p / "__init__.py").is_file()} - {"__init__"}
    for name in sorted(names):
        _layer_of(name)


def test_imports_point_down_the_layer_order():
    upward = _upward()
    assert set(upward) - KNOWN == set(), sorted(set(upward) - KNOWN)
    assert KNOWN <= set(upward), f"no longer imported, drop from KNOWN: {KNOWN - set(upward)}"


def test_layer_check_finds_planted_violations(tmp_path):
    """A reader importing an analysis, and a click command importing a reader (down the
    order, but past the public calls), are both found; a command using batch is not."""
    for name in ("io", "analysis", "cli", "batch"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("")
    (tmp_path / "io" / "reader.py").write_text("from randlidar_cli.analysis import peaks\n")
    (tmp_path / "cli" / "cmd.py").write_text(
        "def f():\n    from randlidar_cli.io import read\n"
        "    from randlidar_cli.batch import range\n")
    found = _upward(tmp_path)
    assert set(found) == {("io/reader.py", "analysis"), ("cli/cmd.py", "io")}
