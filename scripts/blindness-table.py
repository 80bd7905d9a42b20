#!/usr/bin/env python3
"""The blindness table of one or more batch runs of `skycover run --field-knowledge known,sensed`.

For every scenario run in both modes and every planner, it compares the blind run (the planner
flew on what the swarm sensed) with the clairvoyant ones, all scored on the true field:

- ratio, 200 periods: mean coverage_interest of the blind run over the clairvoyant convex run's
  (the reference the project's goals use), episode by episode, then the median (and worst) over
  scenarios and episodes;
- own ratio: the same against the same planner's clairvoyant run;
- last 50: the ratio over the last 50 periods;
- sustained from: the first period from which a 10-period moving ratio stays >= 0.9;
- min connected: the lowest connected_fraction of any blind period;
- NRMSE at 100: the belief's error at period 100 (batch/mod.rs, StepBelief).

Usage: scripts/blindness-table.py DIR [DIR ...] > table.md
"""

import json
import statistics
import sys
from collections import defaultdict


def load(dirs):
    runs = []
    for d in dirs:
        with open(f"{d}/results.json") as f:
            runs.extend(json.load(f))
    return runs


def split(name):
    for mode in ("known", "sensed", "prior"):
        if name.endswith("-" + mode):
            return name[: -len(mode) - 1], mode
    return name, "known"


def cov(run):
    return [s["values"]["coverage_interest"] for s in run["steps"]]


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def sustained_from(blind, ref, window=10, level=0.9):
    ratios = []
    for t in range(len(blind)):
        lo = max(0, t - window + 1)
        r = mean(ref[lo : t + 1])
        ratios.append(mean(blind[lo : t + 1]) / r if r > 0 else 1.0)
    for t in range(len(ratios)):
        if all(r >= level for r in ratios[t:]):
            return t + 1
    return None


def main():
    runs = load(sys.argv[1:])
    by = defaultdict(dict)  # (base, episode) -> {(mode, planner): run}
    for r in runs:
        base, mode = split(r["scenario"])
        # A noisy batch labels runs "name [noise level]": each level is compared with itself.
        planner, _, level = r["planner"].partition(" [")
        by[(base, r["episode"], level.rstrip("]"))][(mode, planner)] = r
    rows = defaultdict(lambda: defaultdict(list))
    for (base, ep, level), got in sorted(by.items()):
        ref = got.get(("known", "convex"))
        if ref is None:
            continue
        ref_c = cov(ref)
        for (mode, planner), run in got.items():
            if mode == "known":
                continue
            c = cov(run)
            own = got.get(("known", planner))
            row = rows[(level, mode, planner)]
            row["ratio"].append(mean(c) / mean(ref_c))
            row["last50"].append(mean(c[-50:]) / mean(ref_c[-50:]))
            if own is not None:
                row["own"].append(mean(c) / mean(cov(own)))
            s = sustained_from(c, ref_c)
            row["sustained"].append(s if s is not None else float("inf"))
            row["minconn"].append(min(st["values"]["connected_fraction"] for st in run["steps"]))
            beliefs = [st.get("belief") for st in run["steps"]]
            if len(beliefs) >= 100 and beliefs[99]:
                row["nrmse"].append(beliefs[99]["nrmse"])
            row["cases"].append(f"{base}#{ep}")
    print("| noise | mode | planner | cases | ratio to clairvoyant convex, median [worst] | last 50, median [worst] | own clairvoyant ratio, median | sustained >= 0.9x from period, median | min connected | NRMSE at 100, median [worst] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    fmt = lambda xs: f"{statistics.median(xs):.3f} [{min(xs):.3f}]" if xs else "-"
    for (level, mode, planner), row in sorted(rows.items()):
        sus = statistics.median(row["sustained"]) if row["sustained"] else float("inf")
        sus = "never" if sus == float("inf") else f"{sus:.0f}"
        nr = f"{statistics.median(row['nrmse']):.3f} [{max(row['nrmse']):.3f}]" if row["nrmse"] else "-"
        own = f"{statistics.median(row['own']):.3f}" if row["own"] else "-"
        print(
            f"| {level or 'none'} | {mode} | {planner} | {len(row['cases'])} | {fmt(row['ratio'])} | {fmt(row['last50'])} | {own} | {sus} | {min(row['minconn']):.3f} | {nr} |"
        )


if __name__ == "__main__":
    main()
