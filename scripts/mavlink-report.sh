#!/usr/bin/env bash
# The MAVLink bridge report (docs/mavlink.md): `skycover mavlink` flying a simulated fleet on
# real MAVLink (scripts/mavlink-fleet.py, pymavlink) for 200 periods of 0.2 s under several
# conditions, each scored on the simulator's true positions and set beside the same planner's
# closed-loop batch run (`skycover run`, the service's planning path) on the same scenario.
# About 5 minutes on 2 cores; needs `python3 -m pip install pymavlink`.
#
# Usage: scripts/mavlink-report.sh [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-target/mavlink-report}"
mkdir -p "$OUT"
echo "load: $(cut -d" " -f1-3 /proc/loadavg)" >&2
cargo build --release --locked --quiet
# A copy, so a build during the report cannot change the binary half-way.
cp target/release/skycover "$OUT/skycover"
BIN="$OUT/skycover"
ORIGIN=47.3977,8.5456,488
"$BIN" scenario paper-n20 > "$OUT/paper-n20.json"
PERIOD=0.2
PERIODS=200

# label planner fleet-args... (the bridge's own extra arguments in BRIDGE_EXTRA; VEHICLES
# simulated vehicles, 19 with the ground station as the sink)
BRIDGE_EXTRA=()
VEHICLES=19
fly() {
  local label=$1 planner=$2; shift 2
  local base=$((24000 + RANDOM % 20000))
  rm -f "$OUT/$label.jsonl"
  python3 scripts/mavlink-fleet.py --scenario "$OUT/paper-n20.json" --origin "$ORIGIN" \
    --base-port "$base" --period-s "$PERIOD" --duration-s 120 "$@" > "$OUT/$label.fleet.json" &
  local fleet=$!
  sleep 1
  local eps=()
  for i in $(seq 0 $((VEHICLES - 1))); do eps+=(--connect "udpout:127.0.0.1:$((base + i))"); done
  "$BIN" mavlink paper-n20 --planner "$planner" --origin "$ORIGIN" --period-s "$PERIOD" \
    --periods "$PERIODS" --wait-s 1 --log "$OUT/$label.jsonl" --force "${eps[@]}" "${BRIDGE_EXTRA[@]}" \
    > "$OUT/$label.summary.json" 2> "$OUT/$label.stderr"
  kill -TERM "$fleet"; wait "$fleet" || true
  echo "$label $planner" >> "$OUT/runs.txt"
}
rm -f "$OUT/runs.txt"
fly clean convex
fly noisy-3m-drop10 convex --noise-m 3 --drop 0.1 --seed 1
fly events convex --drop 0.05 --leave-offboard 5:70 --dropout 7:130 --seed 3
fly ardupilot convex --autopilot ardupilot --seed 4
fly clean-lloyd lloyd
fly clean-ddpg ddpg:general
# All 20 UAVs flown: vehicle 1 is the sink (it hovers, as paper-n20's sink does).
VEHICLES=20
BRIDGE_EXTRA=(--sink-vehicle v1)
fly vehicle-sink convex --include-sink --drop 0.05 --seed 5
VEHICLES=19
BRIDGE_EXTRA=()
# Planned by a running service instead of in the bridge (the fleet is its swarm "fleet").
PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$BIN" serve --addr "127.0.0.1:$PORT" 2> "$OUT/serve.stderr" &
SERVE=$!
for _ in $(seq 100); do "$BIN" healthcheck --url "http://127.0.0.1:$PORT/healthz" 2>/dev/null && break; sleep 0.1; done
BRIDGE_EXTRA=(--service "http://127.0.0.1:$PORT" --swarm-id fleet)
fly service-noisy-3m convex --noise-m 3 --drop 0.05 --seed 6
BRIDGE_EXTRA=()
kill -TERM "$SERVE"; wait "$SERVE" || true

for p in convex lloyd ddpg:general; do
  "$BIN" run paper-n20 --planners "$p" --episodes 1 --out "$OUT/batch-${p/:/-}" > /dev/null
done

python3 - "$OUT" <<'EOF'
import csv, json, math, sys
out = sys.argv[1]
R_C = 160.0

def disconnected(pos):
    seen, stack = {0}, [0]
    while stack:
        i = stack.pop()
        for j in range(len(pos)):
            if j not in seen and math.dist(pos[i], pos[j]) <= R_C:
                seen.add(j)
                stack.append(j)
    return [k for k in range(len(pos)) if k not in seen]

def batch(planner):
    rows = list(csv.DictReader(open(f"{out}/batch-{planner.replace(':', '-')}/steps.csv")))
    return [float(r["coverage_interest"]) for r in rows]

print("| run | planner | periods | true coverage, mean | batch coverage, mean | ratio | min true connected (all) | periods with a commanded vehicle cut off | set-points sent | to vehicles not commandable | late periods | lost reported after (periods) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for line in open(f"{out}/runs.txt"):
    label, planner = line.split()
    log = [json.loads(l) for l in open(f"{out}/{label}.jsonl")]
    summ = json.load(open(f"{out}/{label}.summary.json"))
    truth = [r["truth"]["coverage_interest"] for r in log if r["truth"]]
    b = batch(planner)
    conn = min(r["truth"]["connected_fraction"] for r in log if r["truth"])
    cut = 0
    for r in log:
        if not r["truth_positions"]:
            continue
        # Commanded: in the period's plan and taking set-points (not lost, not out of offboard).
        commanded = set(r["ids"][1:]) - set(r["not_commanded"])
        if any(r["truth_ids"][k] in commanded for k in disconnected(r["truth_positions"])):
            cut += 1
    delays = []
    for r in log:
        for e in r["events"]:
            if e["event"] == "lost":
                last = max(q["period"] for q in log if q["period"] < r["period"] and e["uav_id"] in q["ids"])
                delays.append(str(r["period"] - last))
    lost = ", ".join(delays) or "-"
    mt, mb = sum(truth) / len(truth), sum(b) / len(b)
    print(f"| {label} | {planner} | {len(log)} | {mt:.4f} | {mb:.4f} | {mt / mb:.3f} | {conn:.3f} | {cut} | "
          f"{summ['setpoints_sent']} | {summ['setpoints_to_uncommandable']} | {summ['late_periods']} | {lost} |")
EOF
