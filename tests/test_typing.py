"""The public API's type hints are ones mypy accepts, and a notebook's type checker sees
them through the lazy ``rl.*`` names (``py.typed`` ships with the package)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PUBLIC = ["randlidar_cli/__init__.py", "randlidar_cli/api", "randlidar_cli/errors.py",
          "randlidar_cli/units.py"]

pytest.importorskip("mypy")


def _mypy(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mypy", "--config-file",
                           str(ROOT / "pyproject.toml"), "--no-error-summary", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=900)


def test_the_public_modules_type_check():
    run = _mypy(*PUBLIC)
    assert run.returncode == 0, run.stdout + run.stderr


def test_a_notebook_sees_the_types_of_the_lazy_names(tmp_path):
    """Through ``import randlidar_cli as rl`` the calls are typed, not ``Any``: a wrong
    use is reported (the one error planted on the last line), the right ones are not."""
    script = tmp_path / "notebook.py"
    script.write_text(
        "import randlidar_cli as rl\n"
        "cap: rl.Capture = rl.read('x.bin')\n"
        "w: rl.Waveform = cap['S1']\n"
        "res: rl.AnalysisResult = rl.range_pair(w, w, rl.RangingOptions(window=2e-7))\n"
        "cal: rl.Calibration = rl.calibrate(w, w, at=1.0)\n"
        "summary: dict = res.summary()\n"
        "wrong: int = rl.range_pair(w, w)\n")
    run = _mypy(str(script), cwd=ROOT)
    errors = [line for line in run.stdout.splitlines() if ": error:" in line]
    assert len(errors) == 1 and "notebook.py:7:" in errors[0], run.stdout


def test_the_type_checking_names_are_the_public_names():
    """The block mypy reads lists exactly the names ``__getattr__`` serves, from the same
    places (a module served whole is ``import randlidar_cli.x as x`` there)."""
    import randlidar_cli

    tree = ast.parse((ROOT / "randlidar_cli" / "__init__.py").read_text())
    seen: dict[str, tuple[str, str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            for imp in node.body:
                for alias in imp.names:
                    if isinstance(imp, ast.ImportFrom):
                        seen[alias.asname or alias.name] = (imp.module or "", alias.name)
                    else:
                        seen[alias.asname or alias.name] = (alias.name, "")
    public = {n: (m, a) for n, (m, a) in randlidar_cli._PUBLIC.items()}
    assert seen == public, ("every _PUBLIC name belongs in the TYPE_CHECKING block of "
                            "randlidar_cli/__init__.py, and nothing else")
