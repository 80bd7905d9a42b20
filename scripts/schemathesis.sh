#!/usr/bin/env bash
# Fuzz the running service from its OpenAPI document with schemathesis.
#
#   [SEED=1] scripts/schemathesis.sh [MAX_EXAMPLES]      (default 50 examples per operation)
#
# Builds the release binary, starts `skycover serve` on a free 127.0.0.1 port with a tokens file
# holding one fresh `admin` token, runs `schemathesis run api/openapi.yaml` against it with that
# token and a bounded number of examples (its `ignored_auth` check also sends requests without
# the token and expects 401), stops the server, and exits with schemathesis's status. Needs
# `pip install schemathesis`.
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
WORK="$(mktemp -d)"
LOG="$WORK/serve.log"
TOKEN="$(python3 -c 'import secrets; print(secrets.token_hex(32))')"
(umask 077 && echo "schemathesis $TOKEN admin" >"$WORK/tokens")
"$BIN" serve --addr "127.0.0.1:$PORT" --tokens "$WORK/tokens" >"$LOG" 2>&1 &
PID=$!
trap 'kill "$PID" 2>/dev/null; wait "$PID" 2>/dev/null; rm -rf "$WORK"' EXIT
for _ in $(seq 100); do
  curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break
  sleep 0.1
done
curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null || { cat "$LOG"; echo "server did not become ready" >&2; exit 1; }
set +e
schemathesis run api/openapi.yaml \
  --url "http://127.0.0.1:$PORT" \
  --header "Authorization: Bearer $TOKEN" \
  --max-examples "$MAX_EXAMPLES" \
  --checks all \
  --exclude-checks positive_data_acceptance \
  --request-timeout 15 \
  --seed "$SEED" \
  --no-color
STATUS=$?
set -e
exit "$STATUS"
