#!/usr/bin/env python3
"""docs/noise-robustness.md's table from a noise batch's episodes.csv (scripts/noise-robustness.sh).

One row per scenario variant and planner; per noise level the true figures averaged over the
episodes: connected_fraction, the longest run of periods a UAV stayed cut off (worst episode),
coverage_interest and energy as ratios to the same planner's noise-free run, and for lost
reports the connected share of the UAVs that reported. Usage: noise-table.py EPISODES_CSV
"""
import csv
import sys
from collections import defaultdict

LEVELS = [  # (label, position_noise_m, sensed_noise, telemetry_loss)
    ("1 m", 1.0, 0.1, 0.0),
    ("5 m", 5.0, 0.1, 0.0),
    ("20 m", 20.0, 0.1, 0.0),
]
LOSS = ("5% lost", 0.0, 0.1, 0.05)


def main(path):
    runs = defaultdict(list)
    order = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            planner = row["planner"].split(" [")[0]
            level = (float(row["position_noise_m"]), float(row["sensed_noise"]), float(row["telemetry_loss"]))
            key = (row["scenario"], planner)
            if key not in order:
                order.append(key)
            runs[key + level].append(row)

    def mean(rows, col):
        return sum(float(r[col]) for r in rows) / len(rows)

    head = ["scenario", "planner"]
    for label, *_ in LEVELS:
        head += [f"{label}: connected", "longest loss", "coverage", "energy"]
    head += [f"{LOSS[0]}: connected (reporting)", "longest loss"]
    print("| " + " | ".join(head) + " |")
    print("|---|---|" + "---:|" * (len(head) - 2))
    for key in order:
        clean = runs[key + (0.0, 0.0, 0.0)]
        cells = [key[0], key[1]]
        for _, p, s, l in LEVELS:
            rows = runs[key + (p, s, l)]
            cells += [
                f"{mean(rows, 'mean_connected_fraction'):.4f}",
                f"{max(int(r['longest_lost']) for r in rows)}",
                f"{mean(rows, 'mean_coverage_interest') / mean(clean, 'mean_coverage_interest'):.3f}",
                f"{mean(rows, 'mean_energy_j') / mean(clean, 'mean_energy_j'):.2f}x",
            ]
        rows = runs[key + LOSS[1:]]
        cells += [f"{mean(rows, 'present_connected_fraction'):.4f}", f"{max(int(r['longest_lost']) for r in rows)}"]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
