#!/usr/bin/env bash
# Installs what is missing, builds what serving needs (the release binary and the web UI; not the
# tests) and starts the lab server on http://localhost:8080 with the embedded sqlite database
# notereach.db (the README's first quick-start command). Says when the page is ready.
# Extra arguments go to `notereach serve` and replace the defaults they name, e.g.
#   bash scripts/start.sh --port 9000 --db /tmp/lab.db
set -euo pipefail
cd "$(dirname "$0")/.."
start=$SECONDS
bash scripts/install-deps.sh --serve
echo "== building the server (release: about 2 minutes on 2 cores the first time)" >&2
# Without GoogleTest (a machine that only serves) the tests are not configured at all.
if ! dpkg-query -W -f='${Status}' libgtest-dev 2>/dev/null | grep -q 'install ok installed'; then
  export NOTEREACH_BUILD_TESTS=OFF
fi
bash scripts/build.sh release notereach
bash scripts/build-web.sh

# Defaults, unless the arguments give them.
args=("$@")
has() { local a; for a in "${args[@]}"; do [[ "$a" == "$1" || "$a" == "$1="* ]] && return 0; done; return 1; }
port=8080
for ((i = 0; i < ${#args[@]}; ++i)); do
  case "${args[i]}" in
    --port) port="${args[i + 1]:-$port}" ;;
    --port=*) port="${args[i]#--port=}" ;;
  esac
done
defaults=()
has --port || defaults+=(--port 8080)
has --db || defaults+=(--db notereach.db)
has --web || defaults+=(--web web/dist)

./build/release/server/notereach serve "${defaults[@]}" "${args[@]}" &
server=$!
trap 'kill -TERM "$server" 2>/dev/null; wait "$server"; exit $?' INT TERM
for _ in $(seq 1 300); do
  if ! kill -0 "$server" 2>/dev/null; then wait "$server"; exit $?; fi
  if ./build/release/server/notereach healthcheck --port "$port" >/dev/null 2>&1; then
    echo "== notereach is ready ($((SECONDS - start)) s): open http://localhost:$port/ (Ctrl-C stops it)" >&2
    break
  fi
  sleep 0.2
done
wait "$server"
