#!/usr/bin/env bash
# `make demo`: the lab's main path on the bundled sample_data/ (run with .venv on PATH):
# info on the captures, ranging on the single- and two-channel captures in 200 ns windows
# (distances next to the simulator's truth, with their precision and detection
# probability), cavity diagnostics, a depth image of a simulated 300-channel
# scene (demo_output/depth.png, points.las), all into one results file, then a report.
set -euo pipefail
cd "$(dirname "$0")/.."
out=demo_output
mkdir -p "$out"
results="$out/results.h5"
rm -f "$results"   # the demo's own output from a previous run, nothing of the user's

step() { printf '\n== %s\n' "$*" >&2; }

step "randlidar info: the bundled captures"
randlidar info sample_data/*/*.bin

step "randlidar range: single channel at 30 cm (sample_data/single)"
randlidar range sample_data/single/single.bin --window 200ns -o "$results" --json \
    | python scripts/demo_truth.py sample_data/single/truth.json

step "randlidar range: two parallel channels at 16 and 53 cm (sample_data/parallel)"
randlidar range sample_data/parallel/parallel.bin --window 200ns -o "$results" --json \
    | python scripts/demo_truth.py sample_data/parallel/truth.json

step "randlidar crosstalk: the two parallel channels"
randlidar crosstalk sample_data/parallel/parallel.bin -o "$results"

# (one command a line, no loop: tests/test_report_browser.py runs these lines as written)
step "randlidar spectrum and autocorr: degenerate cavity"
randlidar spectrum sample_data/degenerate/degenerate.bin --rbw 10MHz -o "$results"
randlidar autocorr sample_data/degenerate/degenerate.bin -o "$results"

step "randlidar spectrum and autocorr: detuned cavity"
randlidar spectrum sample_data/detuned/detuned.bin --rbw 10MHz -o "$results"
randlidar autocorr sample_data/detuned/detuned.bin -o "$results"

step "randlidar simulate image + randlidar image: a sphere before a wall, 300 channels"
randlidar simulate image -o "$out/image" --force --duration 400ns --sample-rate 40GS/s \
    --snr 3dB
randlidar image "$out/image/image.bin" --layout "$out/image/layout.csv" --window 100ns \
    -o "$results" --depth "$out/depth.png" --cloud "$out/points.las" --force

step "randlidar results: what the results file holds"
randlidar results "$results"

step "randlidar report"
randlidar report "$results" -o "$out/report.html" --force
