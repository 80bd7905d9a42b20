#!/usr/bin/env bash
# docs/landing.md (the landing evaluation), regenerated: the paper-style evaluation of the
# bundled landing policy against the PD baseline (150 trials per condition: slow 0.4 m/s, fast
# 1.2 m/s, random and circular trajectories; no noise, and sigma = 1 in physical and in
# normalised units) into docs/landing-results (summary.md, stats.json, trials.csv,
# trajectories.svg), and the table spliced into docs/landing.md between the landing-results markers.
# Deterministic: the same binary and policy give byte-identical files. About 30 s.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
"${CARGO_TARGET_DIR:-target}/release/skycover" land-eval --trials 150 --out docs/landing-results >/dev/null
python3 - <<'PY'
import re
readme = open("docs/landing.md").read()
table = open("docs/landing-results/summary.md").read().strip()
begin, end = "<!-- landing-results:begin -->", "<!-- landing-results:end -->"
if begin not in readme or end not in readme:
    raise SystemExit("docs/landing.md lacks the landing-results markers")
head, rest = readme.split(begin, 1)
_, tail = rest.split(end, 1)
open("docs/landing.md", "w").write(head + begin + "\n" + table + "\n" + end + tail)
PY
echo "wrote docs/landing-results/ and the table in docs/landing.md"
