#!/usr/bin/env python3
"""The generalisation table from the batch directories of scripts/generalisation-report.sh.

Usage: generalisation-table.py EXPERT LABEL=DIR [LABEL=DIR ...]

Each DIR is one batch (one kind of start, named LABEL: `ring`, `jitter 20 m`) over the held-out
scenarios `heldout-<paper|km>-n<N>-<k>`. Per area, N, start and planner: the mean over the
fields of the episode-mean coverage_interest, its ratio to EXPERT's and to Lloyd's on the same
fields (mean over fields of the per-field ratio, and the worst field), on how many fields it is
at or above Lloyd, the smallest connected_fraction of any period of any field, the energy
ratio to EXPERT's (mean over fields), the UAV-periods spent inside a no-fly zone (summed over
fields and periods) and the median planning time. Every setting is printed."""
import csv
import re
import statistics
import sys
from collections import defaultdict
from pathlib import Path

expert = sys.argv[1]
batches = [a.split("=", 1) for a in sys.argv[2:]]
name = re.compile(r"heldout-(paper|km)-n(\d+)-(\d+)")
# (area, N, start) -> planner -> scenario -> row
episodes = defaultdict(lambda: defaultdict(dict))
min_conn = defaultdict(lambda: 1.0)
plan_ms = defaultdict(list)
planners = []
for label, d in batches:
    for r in csv.DictReader(open(Path(d) / "episodes.csv")):
        area, n, _ = name.match(r["scenario"]).groups()
        episodes[(area, int(n), label)][r["planner"]][r["scenario"]] = r
        if r["planner"] not in planners:
            planners.append(r["planner"])
    for r in csv.DictReader(open(Path(d) / "steps.csv")):
        area, n, _ = name.match(r["scenario"]).groups()
        key = (area, int(n), label, r["planner"])
        min_conn[key] = min(min_conn[key], float(r["connected_fraction"]))
        plan_ms[key].append(float(r["plan_ms"]))

cov = lambda r: float(r["mean_coverage_interest"])


def ratios(rows, ref):
    return [cov(r) / cov(ref[s]) for s, r in rows.items() if s in ref and cov(ref[s]) > 0]


print(
    f"| area | N | start | planner | fields | coverage_interest | x {expert} (mean, worst) "
    "| x lloyd (mean, worst) | fields >= lloyd | min connected_fraction "
    f"| energy x {expert} | UAV-periods in zones | plan ms (median) |"
)
print("|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
labels = [label for label, _ in batches]
for key in sorted(episodes, key=lambda k: (k[0] != "paper", k[1], labels.index(k[2]))):
    area, n, label = key
    by = episodes[key]
    ref, lloyd = by.get(expert, {}), by.get("lloyd", {})
    for p in planners:
        rows = by.get(p)
        if not rows:
            continue
        r_e, r_l = ratios(rows, ref), ratios(rows, lloyd)
        wins = sum(cov(r) >= cov(lloyd[s]) for s, r in rows.items() if s in lloyd)
        energy = [
            float(r["mean_energy_j"]) / float(ref[s]["mean_energy_j"])
            for s, r in rows.items()
            if s in ref and float(ref[s]["mean_energy_j"]) > 0
        ]
        inside = sum(float(r["mean_collisions"]) * int(r["periods"]) for r in rows.values())
        fmt = lambda xs: f"{statistics.mean(xs):.3f} ({min(xs):.3f})" if xs else "-"
        print(
            f"| {'paper density' if area == 'paper' else '1 km square'} | {n} | {label} | {p} "
            f"| {len(rows)} | {statistics.mean(cov(r) for r in rows.values()):.3f} | {fmt(r_e)} "
            f"| {fmt(r_l)} | {wins}/{len(rows)} | {min_conn[key + (p,)]:.3f} "
            f"| {statistics.mean(energy):.2f} | {inside:.0f} "
            f"| {statistics.median(plan_ms[key + (p,)]):.2f} |"
            if energy
            else f"| {area} | {n} | {label} | {p} | {len(rows)} | - | - | - | - | - | - | {inside:.0f} | - |"
        )

# One line per planner over every setting: the mean of the per-setting mean ratios and the
# worst setting.
print()
print(f"| planner | settings | x {expert}: mean of settings (worst setting) | x lloyd: mean of settings (worst setting) | fields >= lloyd | min connected_fraction | energy x {expert} (worst setting) | UAV-periods in zones |")
print("|---|---:|---:|---:|---:|---:|---:|---:|")
for p in planners:
    se, sl, en, wins, total, conn, inside = [], [], [], 0, 0, 1.0, 0.0
    for key, by in episodes.items():
        rows = by.get(p)
        if not rows:
            continue
        ref, lloyd = by.get(expert, {}), by.get("lloyd", {})
        if ratios(rows, ref):
            se.append(statistics.mean(ratios(rows, ref)))
            en.append(statistics.mean(float(r["mean_energy_j"]) / float(ref[s]["mean_energy_j"]) for s, r in rows.items() if s in ref))
        if ratios(rows, lloyd):
            sl.append(statistics.mean(ratios(rows, lloyd)))
        wins += sum(cov(r) >= cov(lloyd[s]) for s, r in rows.items() if s in lloyd)
        total += len(rows)
        conn = min(conn, min_conn[key + (p,)])
        inside += sum(float(r["mean_collisions"]) * int(r["periods"]) for r in rows.values())
    fmt = lambda xs, worst: f"{statistics.mean(xs):.3f} ({worst(xs):.3f})" if xs else "-"
    print(f"| {p} | {len(se) or len(sl)} | {fmt(se, min)} | {fmt(sl, min)} | {wins}/{total} | {conn:.3f} | {fmt(en, max)} | {inside:.0f} |")
