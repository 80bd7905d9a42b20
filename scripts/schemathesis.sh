#!/usr/bin/env bash
# Fuzz the running service from its OpenAPI document with schemathesis.
#
#   [SEED=1] scripts/schemathesis.sh [MAX_EXAMPLES]      (default 50 examples per operation)
#
# Builds the release binary, starts `skycover serve` on a free 127.0.0.1 port, runs
# `schemathesis run api/openapi.yaml` against it with a bounded number of examples, stops the
# server, and exits with schemathesis's status. Needs `pip install schemathesis`.
#
# One check is excluded: `positive_data_acceptance` expects every schema-valid body to get a
# 2xx, but part of the contract cannot be written as a schema: scenario and planner names are
# whatever the server loaded, positions must lie inside the chosen scenario's area, ids must be
# unique and match between `uavs` and `commands`. Such bodies correctly get 422 with the reason.
set -euo pipefail
cd "$(dirname "$0")/.."
MAX_EXAMPLES="${1:-50}"
SEED="${SEED:-1}"
command -v schemathesis >/dev/null || { echo "schemathesis missing: pip install schemathesis" >&2; exit 2; }
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet
BIN="$CARGO_TARGET_DIR/release/skycover"
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
LOG="$(mktemp)"
"$BIN" serve --addr "127.0.0.1:$PORT" >"$LOG" 2>&1 &
PID=$!
trap 'kill "$PID" 2>/dev/null; wait "$PID" 2>/dev/null; rm -f "$LOG"' EXIT
for _ in $(seq 100); do
  curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break
  sleep 0.1
done
curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null || { cat "$LOG"; echo "server did not become ready" >&2; exit 1; }
set +e
schemathesis run api/openapi.yaml \
  --url "http://127.0.0.1:$PORT" \
  --max-examples "$MAX_EXAMPLES" \
  --checks all \
  --exclude-checks positive_data_acceptance \
  --request-timeout 15 \
  --seed "$SEED" \
  --no-color
STATUS=$?
set -e
exit "$STATUS"
