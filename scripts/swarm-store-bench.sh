#!/usr/bin/env bash
# Plan throughput with the Redis swarm store over the in-memory one (docs/swarm-store.md).
#
#   [ROUNDS=5] [DURATION=5s] [CONNECTIONS=16] [THREADS=1] [SWARMS=64] scripts/swarm-store-bench.sh
#
# Starts a private redis-server and two `skycover serve` on free loopback ports, one with the
# default in-memory store and one with `--swarm-store redis://...`, and in each of ROUNDS rounds
# drives each for DURATION with wrk at full speed (closed loop, CONNECTIONS connections; the
# order of the two alternates between rounds, and each server is idle while the other is
# measured): POST /v1/plan, hover at N = 20 (paper-n20, the swarm at its start), the swarm_id
# cycling over SWARMS ids so every call is recorded (one Redis read of the swarm's memory before
# planning and one write after). Prints each round's rates, then the median rate of each and the
# median of the per-round ratio redis / memory, and the CPU time each server (and redis-server)
# spent per plan (from /proc: unlike the rates, little affected by what else runs on the
# machine). Non-2xx answers are counted (a run with errors is not a valid rate). wrk, redis-server and both servers share the machine's cores.
# Needs wrk and redis-server (Debian packages `wrk`, `redis-server`), curl and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS="${ROUNDS:-5}"
DURATION="${DURATION:-5s}"
CONNECTIONS="${CONNECTIONS:-16}"
THREADS="${THREADS:-1}"
SWARMS="${SWARMS:-64}"
command -v wrk >/dev/null || { echo "wrk missing: apt-get install wrk" >&2; exit 2; }
command -v redis-server >/dev/null || { echo "redis-server missing: apt-get install redis-server" >&2; exit 2; }
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet --bin skycover
BIN="$CARGO_TARGET_DIR/release/skycover"
WORK="$(mktemp -d)"
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; rm -rf "$WORK"; }
trap cleanup EXIT

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
REDIS_PORT="$(free_port)"
redis-server --port "$REDIS_PORT" --bind 127.0.0.1 --save "" --appendonly no >"$WORK/redis.log" 2>&1 &
PIDS+=("$!")
REDIS_PID=$!
for _ in $(seq 100); do
  redis-cli -p "$REDIS_PORT" ping >/dev/null 2>&1 && break
  sleep 0.05
done
start() { # $1 port, $2 log, then serve's arguments
  local port="$1" log="$2"
  shift 2
  "$BIN" serve --addr "127.0.0.1:$port" "$@" >"$log" 2>&1 &
  PIDS+=("$!")
  for _ in $(seq 400); do
    curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null 2>&1 && return 0
    sleep 0.05
  done
  cat "$log"; echo "server on $port did not become ready" >&2; exit 1
}
declare -A PORTS SERVER_PID
PORTS[memory]="$(free_port)"
start "${PORTS[memory]}" "$WORK/memory.log"
SERVER_PID[memory]="${PIDS[-1]}"
PORTS[redis]="$(free_port)"
start "${PORTS[redis]}" "$WORK/redis-store.log" --swarm-store "redis://127.0.0.1:$REDIS_PORT/0"
SERVER_PID[redis]="${PIDS[-1]}"
grep -q "swarm store: redis (up)" "$WORK/redis-store.log" ||
  { cat "$WORK/redis-store.log"; echo "the redis-backed server does not reach Redis" >&2; exit 1; }

# The wrk script: the body with its swarm_id cycling over SWARMS ids; non-2xx answers counted.
"$BIN" scenario paper-n20 | python3 -c '
import json, sys
s = json.load(sys.stdin)
uavs = [{"id": f"u{i}", "x": p["x"], "y": p["y"]} for i, p in enumerate(s["start"]["positions"])]
body = json.dumps({"swarm_id": "SWARM", "scenario": "paper-n20", "planner": "hover", "uavs": uavs})
head, tail = body.split("\"SWARM\"")
print("wrk.method = \"POST\"")
print("wrk.headers[\"content-type\"] = \"application/json\"")
print("local head, tail = " + json.dumps(head) + ", " + json.dumps(tail))
print("local i = 0")
print("request = function() i = i % " + sys.argv[1] + " + 1; return wrk.format(nil, nil, nil, head .. \"\\\"bench-\" .. i .. \"\\\"\" .. tail) end")
' "$SWARMS" >"$WORK/plan.lua"

# CPU time (user + system, clock ticks) a process has used so far.
ticks() { awk '{print $14 + $15}' "/proc/$1/stat"; }
run() { # $1 store -> "rate non2xx server-cpu-us-per-plan redis-cpu-us-per-plan"
  local s0 r0 s1 r1
  s0="$(ticks "${SERVER_PID[$1]}")"; r0="$(ticks "$REDIS_PID")"
  wrk -t "$THREADS" -c "$CONNECTIONS" -d "$DURATION" -s "$WORK/plan.lua" "http://127.0.0.1:${PORTS[$1]}/v1/plan" >"$WORK/wrk.out" 2>&1
  s1="$(ticks "${SERVER_PID[$1]}")"; r1="$(ticks "$REDIS_PID")"
  python3 - "$WORK/wrk.out" "$((s1 - s0))" "$((r1 - r0))" "$(getconf CLK_TCK)" <<'PY'
import re, sys
out = open(sys.argv[1]).read()
rate = re.search(r"Requests/sec:\s+([0-9.]+)", out)
bad = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
n = re.search(r"(\d+) requests in", out)
n = int(n.group(1)) if n else 0
us = lambda t: 1e6 * int(t) / int(sys.argv[4]) / n if n else 0.0
print(rate.group(1) if rate else "0", bad.group(1) if bad else "0", f"{us(sys.argv[2]):.0f}", f"{us(sys.argv[3]):.0f}")
PY
}

echo "machine: $(nproc) cores, load before: $(cut -d' ' -f1-3 /proc/loadavg); hover N=20, $SWARMS swarm ids; wrk -t $THREADS -c $CONNECTIONS -d $DURATION per run, $ROUNDS rounds"
RESULTS="$WORK/results.txt"
for r in $(seq "$ROUNDS"); do
  order=(memory redis)
  [ $((r % 2)) -eq 0 ] && order=(redis memory)
  for store in "${order[@]}"; do
    read -r rate bad cpu rcpu < <(run "$store")
    echo "$r $store $rate $bad $cpu $rcpu" >>"$RESULTS"
    printf 'round %s  %-6s %10.1f plans/s  non-2xx %s  CPU per plan: server %s us, redis-server %s us\n' \
      "$r" "$store" "$rate" "$bad" "$cpu" "$rcpu"
  done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
failures="$(curl -fsS "http://127.0.0.1:${PORTS[redis]}/metrics" | awk '$1 == "skycover_swarm_store_write_failures_total" {print $2}')"
echo "redis store: failed writes during the run: ${failures:-unknown}; swarms recorded: $(curl -fsS "http://127.0.0.1:${PORTS[redis]}/v1/swarms" | python3 -c 'import json,sys; print(len(json.load(sys.stdin)["swarms"]))')"
python3 - "$RESULTS" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
by = {}
for r, store, rate, bad, cpu, rcpu in rows:
    by.setdefault(store, {})[r] = (float(rate), int(bad), float(cpu), float(rcpu))
ratios = [by["redis"][r][0] / by["memory"][r][0] for r in by["memory"] if by["memory"][r][0] > 0]
for store in ("memory", "redis"):
    runs = by[store].values()
    print(f"{store:<7} median {statistics.median(v[0] for v in runs):10.1f} plans/s  non-2xx {sum(v[1] for v in runs)}"
          f"  median CPU per plan: server {statistics.median(v[2] for v in runs):.0f} us, redis-server {statistics.median(v[3] for v in runs):.0f} us")
print(f"redis / memory: median of per-round ratios {statistics.median(ratios):.3f} "
      f"(rounds: {', '.join(f'{x:.3f}' for x in ratios)}); goal >= 0.8")
PY
