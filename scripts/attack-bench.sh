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
# shellcheck source=scripts/bench-server.sh
source scripts/bench-server.sh
echo "machine load before: $(uptime)"
"$LOAD" attacks --addr "127.0.0.1:$PORT" --seconds "$SECONDS_PER_RUN" --rate "$RATE"
echo "machine load after:  $(uptime)"
