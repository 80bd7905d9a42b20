#!/usr/bin/env bash
# The held-out navigation evaluation in docs/navigation.md, regenerated: every
# bundled navigator, A* and the potential field (40 m and 12 m rays) on 500 random cities never
# trained on (seeds 1000000..1000499), into docs/nav-results (summary.md, summary.json,
# episodes.csv, plots/episode-K.svg), then the table is copied into docs/navigation.md between the
# nav-eval markers. Same binary, same table.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
"${CARGO_TARGET_DIR:-target}/release/skycover" nav-eval --episodes "${EPISODES:-500}" \
  --seed 1000000 --plots 4 --out docs/nav-results >/dev/null
python3 - <<'PY'
import re
table = open("docs/nav-results/summary.md").read().strip()
readme = open("docs/navigation.md").read()
begin, end = "<!-- nav-eval:begin -->", "<!-- nav-eval:end -->"
if begin not in readme or end not in readme:
    raise SystemExit("docs/navigation.md has no nav-eval markers")
head, rest = readme.split(begin, 1)
_, tail = rest.split(end, 1)
open("docs/navigation.md", "w").write(head + begin + "\n" + table + "\n" + end + tail)
PY
echo "wrote docs/nav-results and the table in docs/navigation.md"
