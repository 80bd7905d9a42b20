#!/usr/bin/env bash
# Admission under attack: a stream of cheap hover plans (N = 20) keeps its latency and gets no
# errors while a few clients try to shut everyone out.
#
#   [SECONDS_PER_RUN=10] [RATE=200] scripts/attack-bench.sh
#
# Starts `skycover serve` (default limits) on a free 127.0.0.1 port and runs
# `examples/attack_bench.rs attacks`: the hover stream at RATE requests/s (open loop, latency
# from each request's scheduled time) alone, then under 64 slow-body sockets, under 2 clients
# sending maximal-cost requests back to back, and under convex plans at N = 200 offered at 3x
# the capacity measured first. Prints p50/p99/max latency, errors and statuses per run, and the
# machine load. Loopback only; every run is bounded by SECONDS_PER_RUN.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_RUN="${SECONDS_PER_RUN:-10}"
RATE="${RATE:-200}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet --bin skycover --example attack_bench
BIN="$CARGO_TARGET_DIR/release/skycover"
LOAD="$CARGO_TARGET_DIR/release/examples/attack_bench"
WORK="$(mktemp -d)"
PID=""
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null && wait "$PID" 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$BIN" serve --addr "127.0.0.1:$PORT" >"$WORK/server.log" 2>&1 &
PID=$!
for _ in $(seq 200); do
  curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break
  sleep 0.05
done
echo "machine load before: $(uptime)"
"$LOAD" attacks --addr "127.0.0.1:$PORT" --seconds "$SECONDS_PER_RUN" --rate "$RATE"
echo "machine load after:  $(uptime)"
