#!/usr/bin/env bash
# The lab server's benchmark (issue 5): starts `notereach serve` (one I/O thread, pinned to CPU 1),
# then in the same run
#   1. requests/s on GET /api/v1/health with wrk pinned to CPU 0, next to nginx serving a small
#      static file under the same pinning (scripts/bench-server.sh);
#      and, during each load, the latency of a read at 200/s, open loop (scripts/latency-probe.mjs):
#      GET /api/v1/sessions/{id} (authorised) on notereach, the static file on nginx;
#   2. the same session read closed loop (wrk -c1) while wrk keeps 50 connections busy on
#      /api/v1/health (its tail is mostly CPU 0's scheduling: the two wrk share it);
#   3. GET /api/v1/health at 50/s while 8 teaching clients demonstrate and explore on a layout of
#      long keys (10 s, 5 s, 2.5 s) as the teaching page does (scripts/lab-clients.mjs): p50, p99,
#      max (issue 14's bar: p99 ≤ 50 ms), against a second `notereach serve` as it runs by
#      default (2 I/O threads, not pinned).
# Usage: scripts/bench-lab-server.sh [BINARY]   (default build/release/server/notereach)
# Environment: DURATION (10s), CONNECTIONS (50), PORT (18600; section 3 uses PORT+1),
#   SECTIONS ("1 2 3"), CLIENTS (8), ROUNDS (40: the clients' 250 ms read rounds while exploring).
set -euo pipefail
cd "$(dirname "$0")/.."
binary="${1:-build/release/server/notereach}"
port="${PORT:-18600}"
duration="${DURATION:-10s}"
connections="${CONNECTIONS:-50}"
sections="${SECTIONS:-1 2 3}"
tmp="$(mktemp -d /tmp/notereach-labbench.XXXXXX)"
server_pid=""
cleanup() {
  [[ -n "$server_pid" ]] && kill -TERM "$server_pid" 2>/dev/null && wait "$server_pid" 2>/dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT
wait_port() { for _ in $(seq 100); do (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null && return 0; sleep 0.1; done; return 1; }
# Waits until the session has no job (demonstrations and jobs answer 202 and run on its worker).
wait_idle() {
  for _ in $(seq 600); do
    curl -sf "$1/sessions/$2" -H "Authorization: Bearer $3" | grep -q '"job":null' && return 0
    sleep 0.1
  done
  echo "bench-lab-server: session $2 still busy after 60 s" >&2
  return 1
}

if [[ " $sections " == *" 1 "* || " $sections " == *" 2 "* ]]; then

taskset -c 1 "$binary" serve --port "$port" --db "$tmp/bench.db" --threads 1 --rate-per-s 1e9 --rate-burst 1e9 \
  2>"$tmp/serve.log" &
server_pid=$!
wait_port "$port"
api="http://127.0.0.1:$port/api/v1"
session="$(curl -sf -XPOST "$api/sessions" -H 'Content-Type: application/json' -d '{"seed":1,"realtime":false}')"
id="$(sed -E 's/.*"id":"([^"]+)".*/\1/' <<<"$session")"
token="$(sed -E 's/.*"token":"([^"]+)".*/\1/' <<<"$session")"
curl -sf -XPOST "$api/sessions/$id/demonstration" -H "Authorization: Bearer $token" -H 'Content-Type: application/json' \
  -d '{"sequence":"C:0.5 F:0.5 D:0.5 E:1"}' >/dev/null
wait_idle "$api" "$id" "$token"
curl -sf -XPOST "$api/sessions/$id/explore" -H "Authorization: Bearer $token" -H 'Content-Type: application/json' \
  -d '{"samples":20,"candidates":50}' >/dev/null
wait_idle "$api" "$id" "$token"

fi

if [[ " $sections " == *" 1 "* ]]; then
echo "== 1. GET /api/v1/health: notereach (1 I/O thread, CPU 1) vs nginx (1 worker, CPU 1), wrk on CPU 0;"
echo "      a session read (GET /api/v1/sessions/{id}, authorised) under that load (nginx: its static file)"
PORT="$port" SERVER_PID="$server_pid" DURATION="$duration" CONNECTIONS="$connections" \
  PROBE_PATH="/api/v1/sessions/$id" PROBE_HEADER="Authorization: Bearer $token" bash scripts/bench-server.sh /api/v1/health

fi

if [[ " $sections " == *" 2 "* ]]; then
echo "== 2. the same read, closed loop (wrk -c1 as fast as it can, sharing CPU 0 with the load)"
taskset -c 0 wrk -t1 -c"$connections" -d"$duration" "http://127.0.0.1:$port/api/v1/health" >"$tmp/load.txt" &
load=$!
sleep 1
taskset -c 0 wrk -t1 -c1 -d"$(( ${duration%s} - 2 ))s" --latency -H "Authorization: Bearer $token" \
  "http://127.0.0.1:$port/api/v1/sessions/$id" | tee "$tmp/read.txt" | grep -E 'Latency|50%|90%|99%|Requests/sec|Non-2xx'
wait "$load"
grep -E 'Requests/sec' "$tmp/load.txt" | sed 's/^/background health load: /'
fi

if [[ " $sections " == *" 3 "* ]]; then
  if [[ -n "$server_pid" ]]; then
    kill -TERM "$server_pid" 2>/dev/null && wait "$server_pid" 2>/dev/null || true
    server_pid=""
  fi
  echo "== 3. GET /api/v1/health at 50/s while ${CLIENTS:-8} clients demonstrate and explore (long notes);"
  echo "      notereach serve as by default (2 I/O threads, not pinned)"
  "$binary" serve --port "$((port + 1))" --db "$tmp/clients.db" --rate-per-s 1e9 --rate-burst 1e9 2>"$tmp/serve-clients.log" &
  server_pid=$!
  wait_port "$((port + 1))"
  node scripts/lab-clients.mjs "http://127.0.0.1:$((port + 1))" "${CLIENTS:-8}" "${ROUNDS:-40}"
fi
