#!/usr/bin/env bash
# Installs what is missing, builds the release binary and the web UI, and starts the lab server
# on http://localhost:8080 with the embedded sqlite database notereach.db (the README's first
# quick-start command). Extra arguments go to `notereach serve` (e.g. --port 9000).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh release
bash scripts/build-web.sh
exec ./build/release/server/notereach serve --port 8080 --db notereach.db --web web/dist "$@"
