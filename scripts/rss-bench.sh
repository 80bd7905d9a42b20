#!/usr/bin/env bash
# Memory through many valid requests: the server's peak RSS (VmHWM) through REQUESTS hover
# plans with random swarm ids (every request a new swarm, so the swarm store fills to its byte
# budget and evicts) and N log-uniform in 1..=1000.
#
#   [REQUESTS=1000000] scripts/rss-bench.sh
#
# Starts `skycover serve` (default limits) on a free 127.0.0.1 port and runs
# `examples/attack_bench.rs rss`, which prints the peak RSS every 100 000 requests and at the
# end, against the 256 MiB target. Loopback only; bounded by REQUESTS.
set -euo pipefail
cd "$(dirname "$0")/.."
REQUESTS="${REQUESTS:-1000000}"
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
"$LOAD" rss --addr "127.0.0.1:$PORT" --requests "$REQUESTS" --pid "$PID"
curl -fsS "http://127.0.0.1:$PORT/metrics" | grep -E '^skycover_swarm(s_tracked|s_evicted_total|_store_bytes|_store_budget_bytes) '
echo "machine load after:  $(uptime)"
