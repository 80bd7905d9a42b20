#!/usr/bin/env bash
# Plans per second of each planner, as a ratio to GET /healthz measured in the same round.
#
#   [ROUNDS=3] [DURATION=5s] [CONNECTIONS=16] [THREADS=1] [COMPARE_BIN=path/to/skycover] \
#     scripts/plan-rate-bench.sh
#
# Absolute request rates are not comparable across these shared machines; ratios measured in one
# run, interleaved, are. The script starts `skycover serve` on a free loopback port and, in each
# of ROUNDS rounds, drives every target for DURATION with wrk at full speed (closed loop,
# CONNECTIONS connections): GET /healthz, then POST /v1/plan with hover, lloyd, ddpg (the
# general policy), ddpg:paper-n20 (the fixed-N policy) and convex at N = 20 (paper-n20, the swarm
# at its start) and hover, lloyd, ddpg and convex at N = 200 (large-n200). It prints each round's rates and, per target, the
# median rate and the median of its per-round ratio to /healthz. Non-2xx answers are counted and
# printed (a run with errors is not a valid rate). wrk shares the 2 cores with the server, as a
# client on the same machine would. With COMPARE_BIN (another build of skycover, e.g. an older
# commit's) a second server runs beside the first (each idle while the other is measured) and
# every target is measured on both in each round; the last column is then this build's rate
# over the other's. With PEER=1 the peer (scripts/peer/fastapi_peer.py: FastAPI + uvicorn +
# numpy, the service a user would otherwise write, `uvicorn --workers 2` for the 2 cores) runs
# beside them and is measured on the targets it serves (/healthz and hover); the table then has
# this build's rate over the peer's. Needs wrk (Debian package `wrk`), curl and python3 (and, for
# PEER=1, `pip install fastapi uvicorn numpy scipy`).
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS="${ROUNDS:-3}"
DURATION="${DURATION:-5s}"
CONNECTIONS="${CONNECTIONS:-16}"
THREADS="${THREADS:-1}"
command -v wrk >/dev/null || { echo "wrk missing: apt-get install wrk" >&2; exit 2; }
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet
BIN="$CARGO_TARGET_DIR/release/skycover"
WORK="$(mktemp -d)"

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
start() { # $1 binary, $2 port, $3 log
  "$1" serve --addr "127.0.0.1:$2" >"$3" 2>&1 &
  PIDS+=("$!")
  for _ in $(seq 400); do
    curl -fsS "http://127.0.0.1:$2/readyz" >/dev/null 2>&1 && return 0
    sleep 0.05
  done
  cat "$3"; echo "server $1 did not become ready" >&2; exit 1
}
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; rm -rf "$WORK"; }
trap cleanup EXIT
declare -A PORTS
PORTS[new]="$(free_port)"
start "$BIN" "${PORTS[new]}" "$WORK/server.log"
BUILDS=(new)
if [ -n "${COMPARE_BIN:-}" ]; then
  PORTS[other]="$(free_port)"
  start "$COMPARE_BIN" "${PORTS[other]}" "$WORK/other.log"
  BUILDS+=(other)
fi
if [ "${PEER:-0}" = 1 ]; then
  mkdir -p "$WORK/peer-scenarios"
  for sc in paper-n20 large-n200; do "$BIN" scenario "$sc" >"$WORK/peer-scenarios/$sc.json"; done
  PORTS[peer]="$(free_port)"
  SKYCOVER_PEER_SCENARIOS="$WORK/peer-scenarios" uvicorn --app-dir scripts/peer fastapi_peer:app \
    --host 127.0.0.1 --port "${PORTS[peer]}" --workers 2 --log-level warning >"$WORK/peer.log" 2>&1 &
  PIDS+=("$!")
  for _ in $(seq 400); do
    curl -fsS "http://127.0.0.1:${PORTS[peer]}/healthz" >/dev/null 2>&1 && break
    sleep 0.05
  done
  curl -fsS "http://127.0.0.1:${PORTS[peer]}/healthz" >/dev/null || { cat "$WORK/peer.log"; exit 1; }
  BUILDS+=(peer)
fi
# The targets the peer serves.
peer_serves() { case "$1" in healthz | hover/20 | hover/200) return 0 ;; *) return 1 ;; esac; }

# One wrk Lua script per plan target: POST its body, count non-2xx answers.
plan_script() { # $1 scenario, $2 planner -> script path
  local f="$WORK/$1-$2.lua"
  "$BIN" scenario "$1" | python3 -c '
import json, sys
s = json.load(sys.stdin)
uavs = [{"id": f"u{i}", "x": p["x"], "y": p["y"]} for i, p in enumerate(s["start"]["positions"])]
body = json.dumps({"scenario": sys.argv[1], "planner": sys.argv[2], "uavs": uavs})
print("wrk.method = \"POST\"")
print("wrk.headers[\"content-type\"] = \"application/json\"")
print("wrk.body = " + json.dumps(body))' "$1" "$2" >"$f"
  echo "$f"
}

TARGETS=("healthz")
declare -A SCRIPT
for p in hover lloyd ddpg ddpg:paper-n20 convex; do TARGETS+=("$p/20"); SCRIPT["$p/20"]="$(plan_script paper-n20 "$p")"; done
for p in hover lloyd ddpg convex; do TARGETS+=("$p/200"); SCRIPT["$p/200"]="$(plan_script large-n200 "$p")"; done

run() { # $1 target, $2 port -> "rate non2xx"
  local url="http://127.0.0.1:$2/v1/plan" args=()
  if [ "$1" = healthz ]; then url="http://127.0.0.1:$2/healthz"; else args=(-s "${SCRIPT[$1]}"); fi
  wrk -t "$THREADS" -c "$CONNECTIONS" -d "$DURATION" "${args[@]}" "$url" 2>&1 | python3 -c '
import re, sys
out = sys.stdin.read()
rate = re.search(r"Requests/sec:\s+([0-9.]+)", out)
bad = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
errs = re.search(r"Socket errors:.*", out)
print(rate.group(1) if rate else "0", bad.group(1) if bad else "0", "socket-errors" if errs else "")'
}

echo "machine: $(nproc) cores, load before: $(cut -d' ' -f1-3 /proc/loadavg); wrk -t $THREADS -c $CONNECTIONS -d $DURATION per target, $ROUNDS rounds"
RESULTS="$WORK/results.txt"
for r in $(seq "$ROUNDS"); do
  for t in "${TARGETS[@]}"; do
    for b in "${BUILDS[@]}"; do
      if [ "$b" = peer ] && ! peer_serves "$t"; then continue; fi
      read -r rate bad errs < <(run "$t" "${PORTS[$b]}")
      echo "$r $t $b $rate $bad $errs" >>"$RESULTS"
      printf 'round %s  %-11s %-5s %10.1f /s  non-2xx %s %s\n' "$r" "$t" "$b" "$rate" "$bad" "$errs"
    done
  done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$RESULTS" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
by = {}
for r in rows:
    by.setdefault(r[2], {}).setdefault(r[1], {})[r[0]] = (float(r[3]), int(r[4]))
def table(build):
    runs_by_target = by[build]
    health = runs_by_target["healthz"]
    out = {}
    for t, runs in runs_by_target.items():
        ratios = [runs[k][0] / health[k][0] for k in runs if health.get(k, (0,))[0] > 0]
        out[t] = (statistics.median(v[0] for v in runs.values()), statistics.median(ratios),
                  sum(v[1] for v in runs.values()), runs)
    return out
new = table("new")
others = [b for b in ("other", "peer") if b in by]
tables = {b: table(b) for b in others}
head = f"\n{'target':<12} {'median rate':>12} {'ratio to /healthz':>18} {'non-2xx':>8}"
for b in others:
    head += f" {b + ': ratio':>13} {'this / ' + b:>13}"
print(head)
for t, (rate, ratio, bad, runs) in new.items():
    line = f"{t:<12} {rate:>10.1f}/s {ratio:>18.3f} {bad:>8}"
    for b in others:
        o = tables[b].get(t)
        if o is None:
            line += f" {'-':>13} {'-':>13}"
            continue
        per_round = [runs[k][0] / o[3][k][0] for k in runs if o[3].get(k, (0,))[0] > 0]
        line += f" {o[1]:>13.3f} {statistics.median(per_round):>12.2f}x"
    print(line)
PY
