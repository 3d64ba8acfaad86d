#!/usr/bin/env bash
# Regenerate the bundled sample captures in sample_data/ with `randlidar simulate`.
# Every file below is made by exactly the command printed beside it (also written to
# sample_data/README.md); each directory holds a truth.json with every parameter, the
# seed and the true delay and distance of every channel.  Total: about 6 MB.  Detection
# noise is the default --noise-band detector (shaped by the detector response, then the
# scope), so the SNRs below act on the correlation as in the paper's Fig. 5.
#
#   sample_data/single/single.bin          Fig. 4: R1, S1; target at 30 cm (2.001 ns),
#                                          2 us at 128 GS/s, 1.5 GHz detector, 10 dB SNR
#   sample_data/parallel/parallel.bin      Fig. 6: R1, S1, R2, S2; targets at 16 and 53 cm,
#                                          1 us at 128 GS/s, 1.5 GHz detectors, 10 dB SNR
#   sample_data/degenerate/degenerate.bin  Fig. 1(b,c): nearly degenerate cavity (spread
#                                          0.02 FSR), 10 us at 20 GS/s, 30 dB SNR
#   sample_data/detuned/detuned.bin        Fig. 1(d,e): detuned cavity, same settings
#
# Usage: scripts/make_sample_data.sh   (from the repository; uses .venv when present)
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -x .venv/bin/randlidar ]]; then RL=(.venv/bin/randlidar)
elif [[ -x .venv/bin/python ]]; then RL=(.venv/bin/python -m randlidar_cli)
else RL=(randlidar); fi

COMMANDS=(
  "simulate single -o sample_data/single --distance 30cm --duration 2us --snr 10dB --seed 1 --force"
  "simulate parallel -o sample_data/parallel --distance 16cm --distance 53cm --duration 1us --snr 10dB --seed 2 --force"
  "simulate degenerate -o sample_data/degenerate --sample-rate 20GS/s --duration 10us --snr 30dB --seed 3 --force"
  "simulate detuned -o sample_data/detuned --sample-rate 20GS/s --duration 10us --snr 30dB --seed 3 --force"
)

{
  echo "# Sample captures"
  echo
  echo "Made by \`scripts/make_sample_data.sh\` with \`randlidar simulate\`; each directory's"
  echo "\`truth.json\` holds every parameter, the seed and the true delays and distances."
  echo
  echo "| file | command |"
  echo "| --- | --- |"
} > sample_data/README.md.part

for cmd in "${COMMANDS[@]}"; do
  echo "+ randlidar $cmd" >&2
  # shellcheck disable=SC2086
  files=$("${RL[@]}" $cmd)
  for f in $files; do
    echo "| \`${f#sample_data/}\` | \`randlidar $cmd\` |" >> sample_data/README.md.part
  done
done
mv sample_data/README.md.part sample_data/README.md
du -sh sample_data >&2
