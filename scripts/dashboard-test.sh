#!/usr/bin/env bash
# Check the dashboard in a real headless browser.
#
# Needs: bash, curl, Chromium at /usr/bin/chromium (CI: `apt-get install -y chromium`), and a
# Rust toolchain. Installs nothing itself.
#
# Builds the release binary, starts `skycover serve --demo` on a free local port, waits for
# /readyz and for the demo swarm to have a few plan calls, then runs Chromium headless against
# `/`: once with --dump-dom, asserting on the status the page's script writes into
# <body data-rendered="swarm=demo uavs=N links=L disconnected=D cells=C field=F tracks=T charts=4 points=P">
# (N UAVs drawn, the field heat map drew its cells, 4 charts with more than one point each),
# and once with --screenshot, saved to target/dashboard.png; then /docs, asserting that Redoc drew
# the API document's operations and examples; then a second server whose demo swarm is not told
# its field, asserting that the map draws the swarm's belief (field=belief). The server is
# stopped on exit.
#
# Environment: CARGO_TARGET_DIR (default ./target), CHROMIUM (default /usr/bin/chromium),
# DEMO_SCENARIO (default paper-n20, N = 20), DEMO_PLANNER (default convex).
set -euo pipefail

cd "$(dirname "$0")/.."
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
TARGET=${CARGO_TARGET_DIR:-target}
SCENARIO=${DEMO_SCENARIO:-paper-n20}
PLANNER=${DEMO_PLANNER:-convex}
SHOT="$TARGET/dashboard.png"

fail() {
	echo "dashboard-test: FAIL: $*" >&2
	exit 1
}

[ -x "$CHROMIUM" ] || fail "Chromium not found at $CHROMIUM; install it first (Debian/Ubuntu: apt-get install -y chromium) or set CHROMIUM=/path/to/chromium"
command -v curl >/dev/null || fail "curl is needed"

echo "dashboard-test: building"
cargo build --release --quiet
BIN="$TARGET/release/skycover"
[ -x "$BIN" ] || fail "no binary at $BIN"

# A free port: bind port 0 and read what the kernel gave (python3 when present, else a scan).
free_port() {
	if command -v python3 >/dev/null; then
		python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()'
		return
	fi
	local p
	for p in $(seq 18080 18180); do
		if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
			echo "$p"
			return
		fi
	done
	fail "no free port in 18080-18180"
}

PORT=$(free_port)
URL="http://127.0.0.1:$PORT"
WORK=$(mktemp -d)
LOG="$WORK/server.log"
SERVER_PID=""
cleanup() {
	if [ -n "$SERVER_PID" ] && kill -0 "$SERVER_PID" 2>/dev/null; then
		kill "$SERVER_PID" 2>/dev/null || true
		wait "$SERVER_PID" 2>/dev/null || true
	fi
	rm -rf "$WORK"
}
trap cleanup EXIT

# Wait until the demo swarm of the server at $URL has 3 plan calls (CALLS), or fail naming $1.
wait_for_demo_calls() {
	for _ in $(seq 1 100); do
		CALLS=$(curl -fsS "$URL/v1/swarms/demo/metrics" 2>/dev/null | grep -o '"calls":[0-9]*' | head -1 | grep -o '[0-9]*$' || true)
		[ "${CALLS:-0}" -ge 3 ] && return
		sleep 0.3
	done
	cat "$LOG" >&2
	fail "the $1 has ${CALLS:-0} plan calls after 30 s"
}

"$BIN" serve --demo --demo-scenario "$SCENARIO" --demo-planner "$PLANNER" --addr "127.0.0.1:$PORT" >"$LOG" 2>&1 &
SERVER_PID=$!

echo "dashboard-test: waiting for $URL/readyz"
for _ in $(seq 1 150); do
	curl -fsS "$URL/readyz" >/dev/null 2>&1 && break
	kill -0 "$SERVER_PID" 2>/dev/null || {
		cat "$LOG" >&2
		fail "the server exited"
	}
	sleep 0.2
done
curl -fsS "$URL/readyz" >/dev/null || {
	cat "$LOG" >&2
	fail "not ready after 30 s"
}
grep -q "dashboard: $URL/" "$LOG" || fail "the server did not print the dashboard URL"

# The demo must have flown a few periods so the charts have points to draw.
N=$(curl -fsS "$URL/v1/scenarios" | grep -o "\"name\":\"$SCENARIO\",\"n\":[0-9]*" | grep -o '[0-9]*$') ||
	fail "scenario $SCENARIO not listed"
wait_for_demo_calls "demo swarm"
echo "dashboard-test: demo swarm has $CALLS calls (N = $N)"

chromium_run() {
	# No network beyond the local server; a fresh profile each run.
	timeout 120 "$CHROMIUM" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
		--disable-background-networking --disable-component-update --disable-sync \
		--user-data-dir="$(mktemp -d "$WORK/profile.XXXX")" --virtual-time-budget=8000 "$@" 2>>"$WORK/chromium.log"
}

chromium_run --dump-dom "$URL/#swarm=demo" >"$WORK/dom.html" || {
	tail -20 "$WORK/chromium.log" >&2
	fail "chromium --dump-dom failed"
}
STATUS=$(grep -o '<body[^>]*data-rendered="[^"]*"' "$WORK/dom.html" | head -1 | sed 's/.*data-rendered="//; s/"$//')
echo "dashboard-test: data-rendered=\"$STATUS\""
[ -n "$STATUS" ] && [ "$STATUS" != pending ] || fail "the page did not report a drawing (data-rendered=\"$STATUS\")"
field() { echo "$STATUS" | tr ' ' '\n' | sed -n "s/^$1=//p"; }
[ "$(field swarm)" = demo ] || fail "the page drew swarm '$(field swarm)', not demo"
[ "$(field uavs)" = "$N" ] || fail "the map drew $(field uavs) UAVs, expected N = $N"
[ "$(field links)" -ge 1 ] || fail "the map drew no radio links"
[ "$(field cells)" -ge 100 ] || fail "the field heat map drew $(field cells) cells"
[ "$(field tracks)" = "$N" ] || fail "the map drew $(field tracks) position tracks, expected N = $N"
[ "$(field field)" = scenario ] || fail "the map of a swarm that knows its field drew '$(field field)', not the scenario's field"
[ "$(field charts)" = 4 ] || fail "$(field charts) of 4 charts drew data"
[ "$(field points)" -gt 1 ] || fail "the charts have $(field points) points, expected > 1"

mkdir -p "$(dirname "$SHOT")"
rm -f "$SHOT"
chromium_run --screenshot="$SHOT" --window-size=1280,900 "$URL/#swarm=demo" >/dev/null || {
	tail -20 "$WORK/chromium.log" >&2
	fail "chromium --screenshot failed"
}
[ -s "$SHOT" ] || fail "no screenshot at $SHOT"
echo "dashboard-test: screenshot $SHOT"

# The API documentation page renders from what the service serves: Redoc draws the document's
# operations (their summaries) and examples into the DOM.
chromium_run --dump-dom "$URL/docs" >"$WORK/docs.html" || {
	tail -20 "$WORK/chromium.log" >&2
	fail "chromium --dump-dom /docs failed"
}
for text in "Commands for the next control period" "Velocity references for a UAV landing" "Three UAVs of paper-n20"; do
	grep -q "$text" "$WORK/docs.html" || fail "/docs did not render \"$text\""
done
echo "dashboard-test: /docs rendered the API document"

# A swarm that is not told its field: the map draws its belief (GET /v1/swarms/{id}/field), not
# the scenario's field. A second server whose demo flies paper-n20 with "field_knowledge": "sensed".
kill "$SERVER_PID" 2>/dev/null || true
wait "$SERVER_PID" 2>/dev/null || true
mkdir -p "$WORK/scenarios"
"$BIN" scenario paper-n20 | python3 -c 'import json, sys; s = json.load(sys.stdin); s["name"] = "blind-n20"; s["field_knowledge"] = "sensed"; print(json.dumps(s))' >"$WORK/scenarios/blind-n20.json"
PORT=$(free_port)
URL="http://127.0.0.1:$PORT"
"$BIN" serve --demo --demo-scenario blind-n20 --demo-planner "$PLANNER" --scenarios "$WORK/scenarios" \
	--addr "127.0.0.1:$PORT" >"$LOG" 2>&1 &
SERVER_PID=$!
wait_for_demo_calls "blind demo swarm"
chromium_run --dump-dom "$URL/#swarm=demo" >"$WORK/dom-blind.html" || {
	tail -20 "$WORK/chromium.log" >&2
	fail "chromium --dump-dom (blind) failed"
}
STATUS=$(grep -o '<body[^>]*data-rendered="[^"]*"' "$WORK/dom-blind.html" | head -1 | sed 's/.*data-rendered="//; s/"$//')
echo "dashboard-test: blind swarm: data-rendered=\"$STATUS\""
[ "$(field field)" = belief ] || fail "the map of a blind swarm drew '$(field field)', not its belief"
[ "$(field uavs)" = "$N" ] || fail "the blind map drew $(field uavs) UAVs, expected N = $N"
[ "$(field cells)" -ge 100 ] || fail "the belief heat map drew $(field cells) cells"
grep -q "unexplored" "$WORK/dom-blind.html" || fail "the summary does not say how much is unexplored"
echo "dashboard-test: OK"
