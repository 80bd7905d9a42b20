#!/usr/bin/env bash
# Load benchmark of POST /v1/plan at fixed request rates, with latency correction (oha).
#
#   [RATES_N20="200 1000"] [RATES_N200="10 25"] [DURATION=10s] [SATURATE_RATE=5000] \
#     scripts/load-bench.sh
#
# Starts `skycover serve` on a free 127.0.0.1 port (loopback only), builds each request body from
# a scenario's start positions (`skycover scenario NAME`), and for every loaded planner that can
# plan the swarm prints throughput, p50 and p99 latency and the status codes at N = 20
# (paper-n20) and N = 200 (large-n200), at each rate in RATES_N20 / RATES_N200. Then one run far past saturation
# against a server with a small in-flight limit, to show that excess load is shed with 503
# instead of queueing (p99 of the answered requests stays bounded). Needs oha
# (`cargo install oha`). Every run is bounded by DURATION.
set -euo pipefail
cd "$(dirname "$0")/.."
RATES_N20="${RATES_N20:-200 1000}"
RATES_N200="${RATES_N200:-10 25}"
DURATION="${DURATION:-10s}"
SATURATE_RATE="${SATURATE_RATE:-5000}"
SATURATE_IN_FLIGHT="${SATURATE_IN_FLIGHT:-8}"
command -v oha >/dev/null || { echo "oha missing: cargo install oha" >&2; exit 2; }
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet
BIN="$CARGO_TARGET_DIR/release/skycover"
WORK="$(mktemp -d)"
PID=""
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null && wait "$PID" 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

start_server() { # $@: extra serve flags
  PORT="$(free_port)"
  "$BIN" serve --addr "127.0.0.1:$PORT" "$@" >"$WORK/server.log" 2>&1 &
  PID=$!
  for _ in $(seq 200); do
    curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && return 0
    sleep 0.05
  done
  cat "$WORK/server.log"; echo "server did not become ready" >&2; exit 1
}

stop_server() { kill "$PID"; wait "$PID" 2>/dev/null || true; PID=""; }

body() { # $1 scenario, $2 planner -> file
  local f="$WORK/$1-$2.json"
  "$BIN" scenario "$1" | python3 -c '
import json, sys
s = json.load(sys.stdin)
uavs = [{"id": f"u{i}", "x": p["x"], "y": p["y"]} for i, p in enumerate(s["start"]["positions"])]
print(json.dumps({"scenario": sys.argv[1], "planner": sys.argv[2], "uavs": uavs}))' "$1" "$2" >"$f"
  echo "$f"
}

report() { # $1 label, $2 oha json
  python3 - "$1" "$2" <<'PY'
import json, sys
label, path = sys.argv[1], sys.argv[2]
d = json.load(open(path))
s = d["summary"]
lat = d.get("latencyPercentiles", {})
codes = d.get("statusCodeDistribution", {})
errs = d.get("errorDistribution", {})
ms = lambda v: "-" if v is None else f"{v * 1000:8.2f}"
print(f"{label:42s} {s.get('requestsPerSec', 0):9.1f} req/s  p50 {ms(lat.get('p50'))} ms  p99 {ms(lat.get('p99'))} ms  "
      f"status {dict(sorted(codes.items()))}" + (f"  errors {errs}" if errs else ""))
PY
}

run_oha() { # $1 label, $2 rate, $3 body file, $4 connections
  local out="$WORK/oha.json"
  oha -z "$DURATION" -q "$2" --latency-correction -c "$4" --no-tui --output-format json \
    -m POST -H 'content-type: application/json' -D "$3" \
    "http://127.0.0.1:$PORT/v1/plan" >"$out"
  report "$1" "$out"
}

start_server
PLANNERS="$(curl -fsS "http://127.0.0.1:$PORT/v1/planners")"
echo "machine: $(nproc) cores; server and oha share them. duration $DURATION per run."
printf '%-42s %s\n' "planner scenario(N) @ offered rate" "throughput, latency (corrected), status counts"
for scenario in paper-n20 large-n200; do
  if [ "$scenario" = paper-n20 ]; then n=20; rates="$RATES_N20"; else n=200; rates="$RATES_N200"; fi
  for planner in $(echo "$PLANNERS" | python3 -c "
import json, sys
for p in json.load(sys.stdin)['planners']:
    if p.get('n') in (None, $n): print(p['name'])"); do
    f="$(body "$scenario" "$planner")"
    for rate in $rates; do
      run_oha "$planner $scenario(N=$n) @ $rate/s" "$rate" "$f" 64
    done
  done
done
stop_server

echo
echo "past saturation: hover large-n200 offered $SATURATE_RATE/s with 256 connections, --max-in-flight $SATURATE_IN_FLIGHT"
start_server --max-in-flight "$SATURATE_IN_FLIGHT"
run_oha "hover large-n200(N=200) @ $SATURATE_RATE/s" "$SATURATE_RATE" "$(body large-n200 hover)" 256
curl -fsS "http://127.0.0.1:$PORT/metrics" | grep -E '^skycover_http_requests_total\{method="POST",path="/v1/plan"' || true
stop_server
