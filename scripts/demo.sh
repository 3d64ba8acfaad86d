#!/usr/bin/env bash
# `make demo`: the lab's main path on the bundled sample_data/ (run with .venv on PATH).
set -euo pipefail
cd "$(dirname "$0")/.."
shopt -s nullglob
captures=(sample_data/*/*.bin sample_data/*/*.h5)
if [ ${#captures[@]} -eq 0 ]; then
    echo "sample_data/ holds no captures" >&2
    exit 1
fi
echo "== randlidar info on the bundled captures" >&2
randlidar info "${captures[@]}"
