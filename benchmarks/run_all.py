"""Run every ``benchmarks/bench_*.py`` in its own process and print what each measured.

Each benchmark compares our code with the obvious alternative in the same run and prints
the ratio; absolute times on shared 2-core machines are noisy, ratios and medians less so.
Usage: ``python benchmarks/run_all.py [NAME ...]`` (e.g. ``spectrum``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path


def main(argv: list[str]) -> int:
    here = Path(__file__).parent
    scripts = sorted(here.glob("bench_*.py"))
    if argv:
        scripts = [s for s in scripts if any(name in s.stem for name in argv)]
    failed = []
    for script in scripts:
        print(f"=== {script.stem} ===", flush=True)
        start = time.perf_counter()
        rc = subprocess.call([sys.executable, str(script)])
        print(f"--- {script.stem}: exit {rc}, {time.perf_counter() - start:.1f} s wall\n",
              flush=True)
        if rc:
            failed.append(script.stem)
    if failed:
        print("failed:", ", ".join(failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
