#!/usr/bin/env bash
# The Redis swarm store under many large swarms (docs/swarm-store.md, "Memory").
#
#   [SWARMS=1100] [N=1000] [CALLS=2] [MIB=64] scripts/swarm-store-budget.sh
#
# Starts a private redis-server (no maxmemory: the service's own budget is what is measured)
# and `skycover serve --swarm-store redis://... --swarm-store-mib MIB`, then records CALLS hover
# plans for each of SWARMS swarms of N UAVs (large-n200's area, ids of 64 characters, the last
# 16 of them multi-byte) and prints: Redis's used_memory before and after, the service's byte
# estimate and budget, the swarms held and evicted, and the write failures counted. Then the
# measured bytes per swarm at N = 20 (5, 50 and 520 calls), 200 and 1000 (5 calls) by
# `MEMORY USAGE`, for the formula in the docs, and Redis's CPU time per write.
# Needs redis-server and redis-cli (Debian package `redis-server`), curl and python3.
set -euo pipefail
cd "$(dirname "$0")/.."
SWARMS="${SWARMS:-1100}"
N="${N:-1000}"
CALLS="${CALLS:-2}"
MIB="${MIB:-64}"
command -v redis-server >/dev/null || { echo "redis-server missing: apt-get update && apt-get install -y --no-install-recommends redis-server" >&2; exit 2; }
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
for _ in $(seq 100); do redis-cli -p "$REDIS_PORT" ping >/dev/null 2>&1 && break; sleep 0.05; done
PORT="$(free_port)"
"$BIN" serve --addr "127.0.0.1:$PORT" --swarm-store "redis://127.0.0.1:$REDIS_PORT/0" \
  --swarm-store-mib "$MIB" --max-in-flight 256 >"$WORK/serve.log" 2>&1 &
PIDS+=("$!")
for _ in $(seq 400); do curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break; sleep 0.05; done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$PORT" "$REDIS_PORT" "$SWARMS" "$N" "$CALLS" "$MIB" <<'PY'
import json, random, subprocess, sys, urllib.request
port, rport, swarms, n, calls, mib = sys.argv[1], sys.argv[2], *map(int, sys.argv[3:])
base = f"http://127.0.0.1:{port}"

def redis(*args):
    return subprocess.run(["redis-cli", "-p", rport, *map(str, args)], capture_output=True,
                          text=True, check=True).stdout.strip()

def used():
    info = redis("INFO", "memory")
    return int(next(l.split(":")[1] for l in info.splitlines() if l.startswith("used_memory:")))

def uavs(k, seed):
    rng = random.Random(seed)
    return [{"id": f"u{i}", "x": rng.uniform(0, 2000), "y": rng.uniform(0, 2000)} for i in range(k)]

def plan(swarm, fleet):
    body = json.dumps({"swarm_id": swarm, "scenario": "large-n200", "planner": "hover",
                       "uavs": fleet}).encode()
    req = urllib.request.Request(base + "/v1/plan", body, {"content-type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        assert r.status == 200, r.status

def metric(name):
    text = urllib.request.urlopen(base + "/metrics", timeout=10).read().decode()
    for l in text.splitlines():
        if l.split(" ")[0] == name:
            return float(l.split(" ")[1])
    return None

before = used()
fleet = uavs(n, 1)
for s in range(swarms):
    sid = f"{s:048d}" + "\u00e9\u00e8" * 8  # 64 characters, 80 bytes
    for _ in range(calls):
        plan(sid, fleet)
    if (s + 1) % 100 == 0:
        print(f"  {s + 1} swarms, Redis used_memory {used() / 2**20:.1f} MiB", file=sys.stderr)
after = used()
print(f"{swarms} swarms x N = {n}, {calls} calls each, budget {mib} MiB")
print(f"Redis used_memory: {before / 2**20:.1f} MiB before, {after / 2**20:.1f} MiB after "
      f"({(after - before) / 2**20:.1f} MiB for the swarms)")
print(f"service estimate: {metric('skycover_swarm_store_bytes') / 2**20:.1f} MiB of "
      f"{metric('skycover_swarm_store_budget_bytes') / 2**20:.1f} MiB")
print(f"swarms held {metric('skycover_swarms_tracked'):.0f} (index {redis('ZCARD', 'skycover:swarms')}), "
      f"evicted {metric('skycover_swarms_evicted_total'):.0f}, "
      f"write failures {metric('skycover_swarm_store_write_failures_total'):.0f}, "
      f"degraded {metric('skycover_swarm_store_degraded'):.0f}")

stats = redis("INFO", "commandstats")
for l in stats.splitlines():
    if l.startswith(("cmdstat_evalsha:", "cmdstat_eval:")):
        print("Redis CPU per write script call:", l.split(":", 1)[0][8:], l.split(":", 1)[1])
print("bytes per swarm (MEMORY USAGE of hash + history, and the service's estimate):")
for k, c in ((20, 5), (20, 50), (20, 520), (200, 5), (1000, 5)):
    sid = f"measure-{k}-{c}"
    for _ in range(c):
        plan(sid, uavs(k, 2))
    mem = sum(int(redis("MEMORY", "USAGE", key, "SAMPLES", "0") or 0)
              for key in (f"skycover:swarm:{sid}", f"skycover:history:{sid}"))
    est = int(redis("HGET", "skycover:sizes", sid))
    print(f"  N = {k:4}, {c:3} calls: {mem:8} B in Redis, {est:8} B estimated")
PY
