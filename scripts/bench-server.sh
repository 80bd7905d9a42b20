# Sourced by the benchmark scripts: build the service and the load generator, start
# `skycover serve` (default limits, plus any arguments) on a free 127.0.0.1 port, wait until it
# is ready, and stop it on exit. Sets BIN, LOAD, PORT, PID and WORK.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
cargo build --release --quiet --bin skycover --example attack_bench
BIN="$CARGO_TARGET_DIR/release/skycover"
LOAD="$CARGO_TARGET_DIR/release/examples/attack_bench"
WORK="$(mktemp -d)"
PID=""
cleanup() { [ -n "$PID" ] && kill "$PID" 2>/dev/null && wait "$PID" 2>/dev/null; rm -rf "$WORK"; }
trap cleanup EXIT
PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
"$BIN" serve --addr "127.0.0.1:$PORT" "$@" >"$WORK/server.log" 2>&1 &
PID=$!
for _ in $(seq 200); do
  curl -fsS "http://127.0.0.1:$PORT/readyz" >/dev/null 2>&1 && break
  sleep 0.05
done
