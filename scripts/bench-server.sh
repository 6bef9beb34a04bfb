#!/usr/bin/env bash
# Load-tests a server already listening on 127.0.0.1:$PORT against an nginx baseline serving a
# small static file, with wrk; prints req/s and latency p99 of each and their ratio. Builds nothing.
#
# Usage: scripts/bench-server.sh [URL_PATH]        (default /api/v1/health)
# Environment (defaults):
#   PORT=8080          the server under test (must already be listening)
#   SERVER_PID=        if set, that process (all threads) is pinned to SERVER_CPU as nginx is
#   NGINX_PORT=18080   the baseline nginx (started and stopped here, as a non-daemon, temp dir)
#   SERVER_CPU=1 WRK_CPU=0 DURATION=10s CONNECTIONS=50 WRK_THREADS=1
#   NGINX_ONLY=1       skip the server under test (to check the baseline alone)
#   PROBE_PATH=        if set, a read's latency under each load: scripts/latency-probe.mjs reads
#                      PROBE_PATH on the server under test (nginx: its static file) at PROBE_RATE=200/s
#                      over one keep-alive connection, from 1 s into the load to 1 s
#                      before its end (PROBE_HEADER="Authorization: Bearer ..." is sent with it)
# Needs /usr/sbin/nginx (nginx-light), /usr/bin/wrk and taskset; works as root or not, no systemd.
set -euo pipefail

path="${1:-/api/v1/health}"
port="${PORT:-8080}"
nginx_port="${NGINX_PORT:-18080}"
server_cpu="${SERVER_CPU:-1}"
wrk_cpu="${WRK_CPU:-0}"
duration="${DURATION:-10s}"
connections="${CONNECTIONS:-50}"
wrk_threads="${WRK_THREADS:-1}"
nginx_bin="${NGINX:-/usr/sbin/nginx}"
wrk_bin="${WRK:-/usr/bin/wrk}"

for tool in "$nginx_bin" "$wrk_bin" taskset; do
  command -v "$tool" >/dev/null || { echo "bench-server: $tool not found" >&2; exit 1; }
done

listening() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

if [[ "${NGINX_ONLY:-0}" != 1 ]] && ! listening "$port"; then
  echo "bench-server: nothing listens on 127.0.0.1:$port (start the server, or set PORT / NGINX_ONLY=1)" >&2
  exit 1
fi
if listening "$nginx_port"; then
  echo "bench-server: 127.0.0.1:$nginx_port is taken; set NGINX_PORT" >&2
  exit 1
fi

tmp="$(mktemp -d /tmp/notereach-bench.XXXXXX)"
nginx_pid=""
cleanup() {
  if [[ -n "$nginx_pid" ]] && kill -0 "$nginx_pid" 2>/dev/null; then
    kill -QUIT "$nginx_pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$nginx_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$nginx_pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT

# nginx's workers run as "nobody" when started by root: everything they read must be world-readable.
mkdir -p "$tmp/www" "$tmp/logs" "$tmp/temp"
chmod 755 "$tmp" "$tmp/www"
printf '{"status":"ok","version":"0.1.0"}' >"$tmp/www/health.json"
chmod 644 "$tmp/www/health.json"
cat >"$tmp/nginx.conf" <<CONF
daemon off;
worker_processes 1;
pid $tmp/nginx.pid;
error_log $tmp/logs/error.log warn;
events { worker_connections 1024; }
http {
  access_log off;
  client_body_temp_path $tmp/temp/body;
  proxy_temp_path $tmp/temp/proxy;
  fastcgi_temp_path $tmp/temp/fastcgi;
  uwsgi_temp_path $tmp/temp/uwsgi;
  scgi_temp_path $tmp/temp/scgi;
  keepalive_requests 1000000;
  server {
    listen 127.0.0.1:$nginx_port;
    root $tmp/www;
    default_type application/json;
    location / { try_files /health.json =404; }
  }
}
CONF

taskset -c "$server_cpu" "$nginx_bin" -p "$tmp" -c "$tmp/nginx.conf" -e "$tmp/logs/error.log" &
nginx_pid=$!
for _ in $(seq 50); do listening "$nginx_port" && break; sleep 0.1; done
if ! listening "$nginx_port"; then
  echo "bench-server: nginx did not start:" >&2
  cat "$tmp/logs/error.log" >&2 || true
  exit 1
fi

if [[ -n "${SERVER_PID:-}" ]]; then
  taskset -acp "$server_cpu" "$SERVER_PID" >/dev/null
fi

# run_wrk NAME URL [PROBE_URL] → prints "NAME req_per_s p99_ms non2xx errors"; with PROBE_URL the
# probe's line goes to $tmp/probe-NAME.txt
run_wrk() {
  local name="$1" url="$2" probe_url="${3:-}" out probe_pid=""
  if [[ -n "$probe_url" ]]; then
    local seconds="${duration%s}"
    (sleep 1; taskset -c "$wrk_cpu" node "$(dirname "$0")/latency-probe.mjs" "$probe_url" "$((seconds - 2))" \
      "${PROBE_RATE:-200}" ${PROBE_HEADER:+"$PROBE_HEADER"} >"$tmp/probe-$name.txt" 2>&1) &
    probe_pid=$!
  fi
  out="$(taskset -c "$wrk_cpu" "$wrk_bin" -t "$wrk_threads" -c "$connections" -d "$duration" --latency "$url")"
  [[ -n "$probe_pid" ]] && { wait "$probe_pid" || true; }
  printf '%s\n' "$out" >"$tmp/wrk-$name.txt"
  awk -v name="$name" '
    function ms(v) {
      if (v ~ /us$/) { sub(/us$/, "", v); return v / 1000 }
      if (v ~ /ms$/) { sub(/ms$/, "", v); return v + 0 }
      if (v ~ /s$/)  { sub(/s$/, "", v);  return v * 1000 }
      return v + 0
    }
    /Requests\/sec:/ { rps = $2 }
    /^ +99%/ { p99 = ms($2) }
    /Non-2xx or 3xx responses:/ { non2xx = $NF }
    /Socket errors:/ { errors = $0; sub(/.*Socket errors: */, "", errors); gsub(/ /, "", errors) }
    END { printf "%s %.0f %.3f %d %s\n", name, rps, p99, non2xx, (errors == "" ? "none" : errors) }
  ' <<<"$out"
}

echo "bench-server: wrk -t$wrk_threads -c$connections -d$duration (CPU $wrk_cpu) vs servers on CPU $server_cpu" >&2
results=()
if [[ "${NGINX_ONLY:-0}" != 1 ]]; then
  results+=("$(run_wrk notereach "http://127.0.0.1:$port$path" "${PROBE_PATH:+http://127.0.0.1:$port$PROBE_PATH}")")
fi
results+=("$(run_wrk nginx "http://127.0.0.1:$nginx_port$path" "${PROBE_PATH:+http://127.0.0.1:$nginx_port/health.json}")")

printf '%-10s %12s %10s %8s  %s\n' target "req/s" "p99_ms" "non2xx" "socket_errors"
for line in "${results[@]}"; do
  read -r name rps p99 non2xx errors <<<"$line"
  printf '%-10s %12s %10s %8s  %s\n' "$name" "$rps" "$p99" "$non2xx" "$errors"
done
if [[ ${#results[@]} == 2 ]]; then
  read -r _ ours _ <<<"${results[0]}"
  read -r _ theirs _ <<<"${results[1]}"
  awk -v a="$ours" -v b="$theirs" 'BEGIN { if (b > 0) printf "ratio notereach/nginx req/s: %.2f\n", a / b }'
fi
if [[ -n "${PROBE_PATH:-}" ]]; then
  echo "reads under that load (open loop, ${PROBE_RATE:-200}/s, one keep-alive connection, on CPU $wrk_cpu next to wrk):"
  for name in notereach nginx; do
    [[ -f "$tmp/probe-$name.txt" ]] && printf '%-10s %s\n' "$name" "$(cat "$tmp/probe-$name.txt")"
  done
fi
