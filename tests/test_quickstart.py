"""The README's Quickstart runs as it is written (issue 23).

The block under ``## Quickstart`` is taken from README.md and run by bash, verbatim,
in a temporary folder that holds only a link to ``sample_data/`` (as the repository's
folder does), with the virtual environment's ``bin`` first on ``PATH``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]

#: What the quickstart must show a new user, by command.
COVERED = ("simulate", "info", "range", "spectrum", "autocorr", "image", "results",
           "report")


def quickstart() -> str:
    """The first ```bash block after the README's ``## Quickstart`` heading."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Quickstart\n", 1)[1].split("\n## ", 1)[0]
    match = re.search(r"```bash\n(.*?)```", section, re.S)
    assert match, "no ```bash block under ## Quickstart"
    return match.group(1)


def commands(block: str) -> list[str]:
    lines = [line.split("#", 1)[0].strip() for line in block.splitlines()]
    return [line for line in lines if line]


def test_quickstart_is_short_and_covers_the_commands():
    lines = commands(quickstart())
    assert len(lines) <= 10
    assert all(line.startswith("randlidar ") for line in lines)
    used = {line.split()[1] for line in lines}
    assert set(COVERED) <= used, set(COVERED) - used
    # only files it makes or sample_data/: no placeholder inputs
    assert "--window" in next(line for line in lines if line.split()[1] == "range")


def test_quickstart_runs_as_written(tmp_path):
    (tmp_path / "sample_data").symlink_to(ROOT / "sample_data")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}"
                                 f"{os.environ.get('PATH', '')}"}
    env.pop("COLUMNS", None)
    run = subprocess.run(["bash", "-euo", "pipefail", "-c", quickstart()], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Traceback" not in run.stderr and "warning" not in run.stderr, run.stderr
    stored = subprocess.run([Path(sys.executable).parent / "randlidar", "results",
                             "results.h5", "--json"], cwd=tmp_path, env=env,
                            capture_output=True, text=True, check=True).stdout
    kinds = [json.loads(line)["kind"] for line in stored.splitlines()]
    assert kinds == ["range", "spectrum", "autocorr", "image"]
    rng = json.loads(stored.splitlines()[0])["summary"]
    assert rng["signal"] == "run1/single.bin:S1" and rng["detected"] is True
    assert abs(rng["distance_m"] - 0.30) < 3 * rng["precision_m"] + 1e-4   # truth: 30 cm
    # range and image write a precision alike: two digits, no exponent ('801.4 µm' in
    # image beside '8e+02 µm' in range, for the same quantity)
    from randlidar_cli.report.numbers import quantity_text

    image = json.loads(stored.splitlines()[3])["summary"]
    line = next(x for x in run.stdout.splitlines() if "median precision" in x)
    assert line.split()[-2:] == quantity_text(image["median_precision_m"], "m",
                                              digits=2).split()
    assert quantity_text(rng["precision_m"], "m", digits=2) in run.stdout
    for made in ("report.html", "depth.png", "run1/truth.json", "scene/layout.csv"):
        assert (tmp_path / made).stat().st_size > 0, made
