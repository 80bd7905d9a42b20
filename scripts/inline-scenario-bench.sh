#!/usr/bin/env bash
# The cost of an inline scenario against the same scenario by name (docs/service.md, "Inline
# scenarios").
#
#   [N=500] [SIDE=5000] [ROUNDS=10] [PLANNER=hover] scripts/inline-scenario-bench.sh
#
# Writes a SIDE x SIDE m scenario for N UAVs (`new-scenario --paper-density` for its Gaussians,
# seed 7), starts `skycover serve --scenarios DIR` with it, and times at the client POST
# /v1/plan with the scenario inline (the first call, which prepares it, then ROUNDS more) and by
# name (ROUNDS calls), interleaved: inline, named, inline, named, ... The swarm stands on a
# lattice over the area. Prints each call's client time and `elapsed_ms`, the medians, and the
# median ratio inline / named from the second call on. Needs curl and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
N="${N:-500}"
SIDE="${SIDE:-5000}"
ROUNDS="${ROUNDS:-10}"
PLANNER="${PLANNER:-hover}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet --bin skycover
BIN="$CARGO_TARGET_DIR/release/skycover"
WORK="$(mktemp -d)"
PID=""
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null; wait 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT
mkdir "$WORK/scenarios"
"$BIN" new-scenario --name bench-inline --uavs "$N" --width "$SIDE" --height "$SIDE" \
  --bases $((10 * N / 20)) --seed 7 >"$WORK/scenarios/bench-inline.json"
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$BIN" serve --addr "127.0.0.1:$PORT" --scenarios "$WORK/scenarios" --max-request-work 1e12 \
  >"$WORK/serve.log" 2>&1 &
PID=$!
for _ in $(seq 400); do curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break; sleep 0.05; done
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$PORT" "$WORK/scenarios/bench-inline.json" "$N" "$SIDE" "$ROUNDS" "$PLANNER" <<'PY'
import json, math, statistics, sys, time, urllib.request
port, path, n, side, rounds, planner = sys.argv[1], sys.argv[2], *map(int, sys.argv[3:6]), sys.argv[6]
scenario = json.load(open(path))
k = math.ceil(math.sqrt(n))
uavs = [{"id": f"u{i}", "x": (i % k + 0.5) * side / k, "y": (i // k + 0.5) * side / k} for i in range(n)]

def call(spec):
    body = json.dumps({"scenario": spec, "planner": planner, "uavs": uavs}).encode()
    req = urllib.request.Request(f"http://127.0.0.1:{port}/v1/plan", body,
                                 {"content-type": "application/json"})
    t = time.perf_counter()
    with urllib.request.urlopen(req, timeout=120) as r:
        out = json.load(r)
    return (time.perf_counter() - t) * 1e3, out["elapsed_ms"]

first = call(scenario)
print(f"inline, first call: {first[0]:.1f} ms at the client, elapsed_ms {first[1]:.1f}")
inline, named = [], []
for i in range(rounds):
    inline.append(call(scenario))
    named.append(call("bench-inline"))
    print(f"round {i + 1}: inline {inline[-1][0]:7.1f} ms (elapsed_ms {inline[-1][1]:6.1f}), "
          f"named {named[-1][0]:7.1f} ms (elapsed_ms {named[-1][1]:6.1f})")
mi = statistics.median(c for c, _ in inline)
mn = statistics.median(c for c, _ in named)
ratios = [a[0] / b[0] for a, b in zip(inline, named)]
print(f"N = {n}, {side} m square, {planner}: median inline {mi:.1f} ms, named {mn:.1f} ms; "
      f"median per-round ratio inline / named {statistics.median(ratios):.3f} (goal <= 1.2)")
PY
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
