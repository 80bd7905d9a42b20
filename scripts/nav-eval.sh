#!/usr/bin/env bash
# The held-out navigation evaluation in docs/navigation.md, regenerated: every bundled
# navigator, A* and the potential field (40 m and 12 m rays) on 500 random cities never trained
# on (seeds 1000000..1000499) at each density (the default cities, about 22 obstacles, and cities
# of 20, 40 and 60 obstacles), in three settings:
#   docs/nav-results/turn-rate      flown as arcs at the airframe's 30 degrees/s, through the ray
#                                   shield (the served setting; trajectory plots);
#   docs/nav-results/turn-then-fly  turn on the spot, then fly, through the shield;
#   docs/nav-results/unshielded     arcs at 30 degrees/s, the navigators' own commands;
# and A* from a start heading pointing at the goal (docs/nav-results/astar-goal-heading).
# Each directory holds summary.md, summary.json and episodes.csv; the tables are copied into
# docs/navigation.md between the nav-eval markers. Same binary, same tables.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked
bin="${CARGO_TARGET_DIR:-target}/release/skycover"
eval_args=(--episodes "${EPISODES:-500}" --seed 1000000 --obstacles default,20,40,60)
$bin nav-eval "${eval_args[@]}" --turn-rate-deg 30 --plots 4 \
  --out docs/nav-results/turn-rate >/dev/null
$bin nav-eval "${eval_args[@]}" --plots 0 --out docs/nav-results/turn-then-fly >/dev/null
$bin nav-eval "${eval_args[@]}" --turn-rate-deg 30 --no-shield --plots 0 \
  --out docs/nav-results/unshielded >/dev/null
$bin nav-eval "${eval_args[@]}" --turn-rate-deg 30 --navigators astar --start-heading goal \
  --plots 0 --out docs/nav-results/astar-goal-heading >/dev/null
python3 - <<'PY'
parts = [
    ("Flown as arcs at 30 degrees/s through the ray shield (the served setting)", "turn-rate"),
    ("Turn-then-fly through the ray shield", "turn-then-fly"),
    ("Arcs at 30 degrees/s, the navigators' own commands (no shield)", "unshielded"),
    ("A* from a start heading pointing at the goal, arcs at 30 degrees/s", "astar-goal-heading"),
]
table = "\n\n".join(
    f"### {title}\n\n" + open(f"docs/nav-results/{d}/summary.md").read().strip()
    for title, d in parts
)
doc = open("docs/navigation.md").read()
begin, end = "<!-- nav-eval:begin -->", "<!-- nav-eval:end -->"
if begin not in doc or end not in doc:
    raise SystemExit("docs/navigation.md has no nav-eval markers")
head, rest = doc.split(begin, 1)
_, tail = rest.split(end, 1)
open("docs/navigation.md", "w").write(head + begin + "\n" + table + "\n" + end + tail)
PY
echo "wrote docs/nav-results and the tables in docs/navigation.md"
