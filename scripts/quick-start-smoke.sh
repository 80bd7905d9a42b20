#!/usr/bin/env bash
# The README's quick start, top to bottom, as a smoke test: `cargo run --release -- serve` (on a
# free port through PORT, which serve reads), the README's own curl example (read from
# README.md, so the two cannot drift apart; localhost:8080 rewritten to that port), its loop over
# an inline scenario of one's own (100 periods, prepared once), the API
# documentation page and its document, the dashboard, `cargo install --path . --locked` (into a
# temporary root, reusing the release build) and the installed binary answering `plan` and
# `--help`. The README's second command, `cargo test --release --locked`, is what .ci/run runs
# just before this. About 10 s once the release build exists.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
WORK="$(mktemp -d)"
PID=""
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null && wait "$PID" 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT
fail() { echo "quick-start-smoke: FAIL: $*" >&2; [ -f "$WORK/serve.log" ] && tail -20 "$WORK/serve.log" >&2; exit 1; }

PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
export PORT
# The README's first command.
grep -qxF 'cargo run --release -- serve' README.md || fail "README.md no longer starts the service with 'cargo run --release -- serve'"
cargo build --release --locked --quiet
cargo run --release --locked --quiet -- serve >"$WORK/serve.log" 2>&1 &
PID=$!
for _ in $(seq 600); do
  curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break
  kill -0 "$PID" 2>/dev/null || fail "serve exited"
  sleep 0.1
done
curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null || fail "not ready on port $PORT"
grep -q "skycover ready on http://127.0.0.1:$PORT" "$WORK/serve.log" || fail "serve did not say where it listens"

# The README's curl example, exactly as written but for the port.
python3 - "$PORT" "$WORK" <<'PY'
import re, sys
readme = open("README.md").read()
after = readme.split("Ask the running service for a plan", 1)[1]
block = re.search(r"```sh\n(.*?)```", after, re.S).group(1)
open(sys.argv[2] + "/curl.sh", "w").write(block.replace("localhost:8080", f"localhost:{sys.argv[1]}"))
# Its body, for the installed `skycover plan` below.
open(sys.argv[2] + "/body.json", "w").write(re.search(r"-d '(.*?)'", block, re.S).group(1))
PY
grep -q 'curl' "$WORK/curl.sh" || fail "no curl example after 'Ask the running service for a plan'"
bash "$WORK/curl.sh" >"$WORK/plan.json" || fail "the README's curl example failed"
python3 - "$WORK/plan.json" <<'PY' || fail "the README's curl example got an unexpected answer"
import json, math, sys
r = json.load(open(sys.argv[1]))
assert [c["id"] for c in r["commands"]] == ["u0", "u1", "u2"], r
assert r["planner"] == "convex", r
for c in r["commands"]:
    assert 0 <= c["speed"] <= 20 and 0 <= c["heading"] < 2 * math.pi, c
PY

# The README's own-field loop, exactly as written but for the port: 100 periods of an inline
# scenario over HTTP, prepared once.
python3 - "$PORT" "$WORK" <<'PY' || fail "the README's own-field loop failed"
import re, sys
readme = open("README.md").read()
after = readme.split("## Your own field, over HTTP", 1)[1]
block = re.search(r"```python\n(.*?)```", after, re.S).group(1)
open(sys.argv[2] + "/own_field.py", "w").write(block.replace("localhost:8080", f"localhost:{sys.argv[1]}"))
PY
python3 "$WORK/own_field.py" >"$WORK/own_field.out" || fail "the README's own-field loop failed"
grep -q 'coverage of the interest after 100 periods' "$WORK/own_field.out" || fail "the own-field loop printed nothing"
curl -fsS "http://127.0.0.1:$PORT/metrics" | grep -q 'skycover_inline_scenarios_total{outcome="prepared"} 199' \
  || fail "the own-field loop's scenario was not prepared once (199 of its 200 calls should find it ready)"
curl -fsS "http://127.0.0.1:$PORT/v1/swarms/my-field/metrics" | python3 -c 'import json, sys; assert json.load(sys.stdin)["calls"] == 100' \
  || fail "the dashboard does not show the own-field swarm's 100 calls"

# The pages the README points at.
page() { curl -fsS "http://127.0.0.1:$PORT$1" -o "$WORK/page" || fail "GET $1"; }
page /docs && grep -q '/docs/redoc.standalone.js' "$WORK/page" || fail "/docs does not load its script"
page /docs/redoc.standalone.js
page /openapi.json && python3 -c 'import json, sys; assert json.load(open(sys.argv[1]))["paths"]' "$WORK/page" || fail "/openapi.json"
page / && grep -qi '<html' "$WORK/page" || fail "the dashboard"

# Install, and the installed binary on its own (run from an empty folder).
cargo install --path . --locked --quiet --root "$WORK/install" || fail "cargo install --path . --locked"
SKY="$WORK/install/bin/skycover"
"$SKY" --help | grep -q 'serve' || fail "skycover --help"
mkdir "$WORK/elsewhere"
(cd "$WORK/elsewhere" && "$SKY" plan --input ../body.json >plan.json) || fail "the installed skycover plan"
python3 -c 'import json, sys; assert len(json.load(open(sys.argv[1]))["commands"]) == 3' "$WORK/elsewhere/plan.json" || fail "skycover plan's answer"
echo "quick-start-smoke: ok (serve on port $PORT, the README's curl example, its own-field loop, /docs, /openapi.json, /, cargo install, skycover plan)"
