#!/usr/bin/env bash
# The lab server's benchmark (issue 5): starts `notereach serve` (one I/O thread, pinned to CPU 1),
# then in the same run
#   1. requests/s on GET /api/v1/health with wrk pinned to CPU 0, next to nginx serving a small
#      static file under the same pinning (scripts/bench-server.sh);
#      and, during each load, the latency of a read at 200/s, open loop (scripts/latency-probe.mjs):
#      GET /api/v1/sessions/{id} (authorised) on notereach, the static file on nginx;
#   2. the same session read closed loop (wrk -c1) while wrk keeps 50 connections busy on
#      /api/v1/health (its tail is mostly CPU 0's scheduling: the two wrk share it).
# Usage: scripts/bench-lab-server.sh [BINARY]   (default build/release/server/notereach)
# Environment: DURATION (10s), CONNECTIONS (50), PORT (18600).
set -euo pipefail
cd "$(dirname "$0")/.."
binary="${1:-build/release/server/notereach}"
port="${PORT:-18600}"
duration="${DURATION:-10s}"
connections="${CONNECTIONS:-50}"
tmp="$(mktemp -d /tmp/notereach-labbench.XXXXXX)"
server_pid=""
cleanup() {
  [[ -n "$server_pid" ]] && kill -TERM "$server_pid" 2>/dev/null && wait "$server_pid" 2>/dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT

taskset -c 1 "$binary" serve --port "$port" --db "$tmp/bench.db" --threads 1 --rate-per-s 1e9 --rate-burst 1e9 \
  2>"$tmp/serve.log" &
server_pid=$!
for _ in $(seq 100); do (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break; sleep 0.1; done
api="http://127.0.0.1:$port/api/v1"
session="$(curl -sf -XPOST "$api/sessions" -H 'Content-Type: application/json' -d '{"seed":1,"realtime":false}')"
id="$(sed -E 's/.*"id":"([^"]+)".*/\1/' <<<"$session")"
token="$(sed -E 's/.*"token":"([^"]+)".*/\1/' <<<"$session")"
curl -sf -XPOST "$api/sessions/$id/demonstration" -H "Authorization: Bearer $token" -H 'Content-Type: application/json' \
  -d '{"sequence":"C:0.5 F:0.5 D:0.5 E:1"}' >/dev/null
curl -sf -XPOST "$api/sessions/$id/explore" -H "Authorization: Bearer $token" -H 'Content-Type: application/json' \
  -d '{"samples":20,"candidates":50}' >/dev/null
for _ in $(seq 200); do
  curl -sf "$api/sessions/$id" -H "Authorization: Bearer $token" | grep -q '"job":null' && break
  sleep 0.1
done

echo "== 1. GET /api/v1/health: notereach (1 I/O thread, CPU 1) vs nginx (1 worker, CPU 1), wrk on CPU 0;"
echo "      a session read (GET /api/v1/sessions/{id}, authorised) under that load (nginx: its static file)"
PORT="$port" SERVER_PID="$server_pid" DURATION="$duration" CONNECTIONS="$connections" \
  PROBE_PATH="/api/v1/sessions/$id" PROBE_HEADER="Authorization: Bearer $token" bash scripts/bench-server.sh /api/v1/health

echo "== 2. the same read, closed loop (wrk -c1 as fast as it can, sharing CPU 0 with the load)"
taskset -c 0 wrk -t1 -c"$connections" -d"$duration" "http://127.0.0.1:$port/api/v1/health" >"$tmp/load.txt" &
load=$!
sleep 1
taskset -c 0 wrk -t1 -c1 -d"$(( ${duration%s} - 2 ))s" --latency -H "Authorization: Bearer $token" \
  "http://127.0.0.1:$port/api/v1/sessions/$id" | tee "$tmp/read.txt" | grep -E 'Latency|50%|90%|99%|Requests/sec|Non-2xx'
wait "$load"
grep -E 'Requests/sec' "$tmp/load.txt" | sed 's/^/background health load: /'
