#!/usr/bin/env python3
"""The generalisation table from a batch directory (episodes.csv and steps.csv of
scripts/generalisation-report.sh): per N and planner, the mean and sample standard deviation
over the held-out scenarios of the episode-mean coverage_interest and coverage_connected, the
smallest connected_fraction of any period of any scenario, the mean energy a period, the median
planning time, and the coverage relative to convex's on the same scenarios."""
import csv
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

batch = Path(sys.argv[1])
n_of = lambda scenario: int(re.match(r"heldout-n(\d+)-", scenario).group(1))
episodes = defaultdict(dict)  # (N, planner) -> scenario -> row
for r in csv.DictReader(open(batch / "episodes.csv")):
    episodes[(n_of(r["scenario"]), r["planner"])][r["scenario"]] = r
min_conn = defaultdict(lambda: 1.0)
plan_ms = defaultdict(list)
for r in csv.DictReader(open(batch / "steps.csv")):
    key = (n_of(r["scenario"]), r["planner"])
    min_conn[key] = min(min_conn[key], float(r["connected_fraction"]))
    plan_ms[key].append(float(r["plan_ms"]))


def mean_sd(xs):
    return statistics.mean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


sizes = sorted({n for n, _ in episodes})
planners = ["ddpg:general", "convex", "lloyd"]
print("| N | planner | fields | coverage_interest | x convex | coverage_connected | min connected_fraction | energy J/period | plan ms (median) |")
print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
for n in sizes:
    expert = episodes.get((n, "convex"), {})
    for p in planners:
        rows = episodes.get((n, p))
        if not rows:
            continue
        cov = [float(r["mean_coverage_interest"]) for r in rows.values()]
        con = [float(r["mean_coverage_connected"]) for r in rows.values()]
        energy = [float(r["mean_energy_j"]) for r in rows.values()]
        ratio = [
            float(r["mean_coverage_interest"]) / float(expert[s]["mean_coverage_interest"])
            for s, r in rows.items()
            if s in expert and float(expert[s]["mean_coverage_interest"]) > 0
        ]
        (c, cs), (k, ks) = mean_sd(cov), mean_sd(con)
        rm, rs = mean_sd(ratio) if ratio else (float("nan"), 0.0)
        print(
            f"| {n} | {p} | {len(rows)} | {c:.3f} ± {cs:.3f} | {rm:.3f} ± {rs:.3f} | {k:.3f} ± {ks:.3f} "
            f"| {min_conn[(n, p)]:.3f} | {statistics.mean(energy):.1f} | {statistics.median(plan_ms[(n, p)]):.2f} |"
        )
