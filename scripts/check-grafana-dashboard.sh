#!/usr/bin/env bash
# The Grafana dashboard (docker/grafana/dashboards/skycover.json) against a live service: starts
# `skycover serve` on a free port, sends the requests that make every metric family appear (plan
# calls with a swarm_id, one of them with a UAV missing and one clamped), reads /metrics, and
# fails when a panel's query names a metric, or groups or filters by a label, that the service
# does not export. Every query must also parse as PromQL (`promtool check rules`, Debian's
# prometheus package) and name the datasource docker/grafana/provisioning provisions.
# About 5 s once the release binary is built.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v promtool >/dev/null || { echo "check-grafana-dashboard: promtool is needed (apt-get install -y prometheus)" >&2; exit 1; }
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --locked --quiet --bin skycover
BIN="$CARGO_TARGET_DIR/release/skycover"
WORK="$(mktemp -d)"
PID=""
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null && wait "$PID" 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$BIN" serve --addr "127.0.0.1:$PORT" --log-level warn >"$WORK/server.log" 2>&1 &
PID=$!
for _ in $(seq 200); do
  curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break
  sleep 0.05
done
plan() { curl -fsS "http://127.0.0.1:$PORT/v1/plan" -H 'content-type: application/json' -d "$1" >/dev/null; }
plan '{"swarm_id": "grafana-check", "scenario": "paper-n20", "planner": "convex",
       "uavs": [{"id": "u0", "x": 500, "y": 500}, {"id": "u1", "x": 510, "y": 500}, {"id": "u2", "x": 495, "y": 508.66}]}'
plan '{"swarm_id": "grafana-check", "scenario": "paper-n20", "planner": "convex",
       "uavs": [{"id": "u0", "x": 500, "y": 500}, {"id": "u1", "x": 1010, "y": 500}]}'
curl -fsS "http://127.0.0.1:$PORT/metrics" >"$WORK/metrics.txt"

python3 - "$WORK" <<'PY'
import json, re, sys, pathlib
work = pathlib.Path(sys.argv[1])
dash = json.load(open("docker/grafana/dashboards/skycover.json"))
datasources = open("docker/grafana/provisioning/datasources/prometheus.yaml").read()
uid = re.search(r"^\s*uid:\s*(\S+)", datasources, re.M).group(1)

# What the service exports: metric name -> label names (histograms also as their base name).
exported = {}
for line in open(work / "metrics.txt"):
    if line.startswith("#") or not line.strip():
        continue
    m = re.match(r"([a-zA-Z_:][\w:]*)(?:\{([^}]*)\})?\s", line)
    labels = set(re.findall(r"(\w+)=\"", m.group(2) or ""))
    for name in {m.group(1), re.sub(r"_(bucket|sum|count)$", "", m.group(1))}:
        exported.setdefault(name, set()).update(labels)

problems, exprs = [], []
for panel in dash["panels"]:
    title = panel["title"]
    if not panel.get("targets"):
        problems.append(f"panel {title!r} has no query")
    for ds in [panel.get("datasource")] + [t.get("datasource") for t in panel.get("targets", [])]:
        if ds is None or ds.get("uid") != uid:
            problems.append(f"panel {title!r}: datasource {ds} is not the provisioned uid {uid!r}")
    for t in panel.get("targets", []):
        expr = t["expr"]
        exprs.append(expr)
        names = re.findall(r"\bskycover_\w+", expr)
        if not names:
            problems.append(f"panel {title!r}: {expr!r} reads no skycover metric")
        used_labels = set()
        for group in re.findall(r"\bby\s*\(([^)]*)\)", expr):
            used_labels.update(l.strip() for l in group.split(",") if l.strip())
        for matchers in re.findall(r"\{([^}]*)\}", expr):
            used_labels.update(re.findall(r"(\w+)\s*[=!~]", matchers))
        used_labels.update(re.findall(r"\{\{\s*(\w+)\s*\}\}", t.get("legendFormat", "")))
        used_labels.discard("le")
        for name in names:
            if name not in exported:
                problems.append(f"panel {title!r}: metric {name} is not exported by the service")
                continue
            missing = used_labels - exported[name] - {l for n in names for l in exported.get(n, set())}
            if missing:
                problems.append(f"panel {title!r}: {name} has no label {sorted(missing)}")

# Each query as a recording rule, so promtool parses it as PromQL.
rules = {"groups": [{"name": "dashboard", "rules": [
    {"record": f"dashboard:query{i}", "expr": e} for i, e in enumerate(exprs)]}]}
(work / "rules.json").write_text(json.dumps(rules))
for p in problems:
    print("check-grafana-dashboard:", p, file=sys.stderr)
if problems:
    sys.exit(1)
print(f"check-grafana-dashboard: {len(dash['panels'])} panels, {len(exprs)} queries, every metric and label exported")
PY
# promtool reads YAML; JSON is YAML.
cp "$WORK/rules.json" "$WORK/rules.yml"
promtool check rules "$WORK/rules.yml" >/dev/null
echo "check-grafana-dashboard: every query parses (promtool check rules)"
