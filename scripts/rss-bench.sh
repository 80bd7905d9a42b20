#!/usr/bin/env bash
# Memory through many valid requests: the server's peak RSS (VmHWM) through REQUESTS hover
# plans with random swarm ids (every request a new swarm, so the swarm store fills to its byte
# budget and evicts) and N log-uniform in 1..=1000.
#
#   [REQUESTS=1000000] [FIXED_N=1000] scripts/rss-bench.sh
#
# With FIXED_N every request has that many UAVs with 64-character ids (the store's worst case).
#
# Starts `skycover serve` (default limits) on a free 127.0.0.1 port and runs
# `examples/attack_bench.rs rss`, which prints the peak RSS every 100 000 requests and at the
# end, against the 256 MiB target. Loopback only; bounded by REQUESTS.
set -euo pipefail
cd "$(dirname "$0")/.."
REQUESTS="${REQUESTS:-1000000}"
# shellcheck source=scripts/bench-server.sh
source scripts/bench-server.sh
echo "machine load before: $(uptime)"
"$LOAD" rss --addr "127.0.0.1:$PORT" --requests "$REQUESTS" --pid "$PID" ${FIXED_N:+--fixed-n "$FIXED_N"}
curl -fsS "http://127.0.0.1:$PORT/metrics" | grep -E '^skycover_swarm(s_tracked|s_evicted_total|_store_bytes|_store_budget_bytes) '
echo "machine load after:  $(uptime)"
