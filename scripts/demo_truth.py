"""Print `randlidar range --json` distances next to the simulator's truth.json.

Usage: randlidar range ... --json | python scripts/demo_truth.py sample_data/X/truth.json
"""

import json
import sys


def main() -> int:
    truth = json.load(open(sys.argv[1]))
    true = {f"S{c['channel']}": c["distance_m"] for c in truth["channels"]}
    worst = 0.0
    for line in sys.stdin:
        result = json.loads(line)
        label = result["signal"].rsplit(":", 1)[-1]
        measured = result["distance_m"]
        expected = true.get(label)
        if measured is None:        # not detected: no distance
            print(f"  {label}: not detected (mean PSL {result['mean_psl_db']:.1f} dB)")
            worst = max(worst, float("inf")) if expected is not None else worst
            continue
        if expected is None:
            print(f"  {label}: {measured * 100:8.3f} cm (no truth for this label)")
            continue
        error = measured - expected
        worst = max(worst, abs(error))
        print(f"  {label}: measured {measured * 100:8.3f} cm   true {expected * 100:8.3f} cm"
              f"   error {error * 1000:+7.3f} mm   PSL {result['mean_psl_db']:.1f} dB")
    return 0 if worst < 2e-3 else 1


if __name__ == "__main__":
    sys.exit(main())
