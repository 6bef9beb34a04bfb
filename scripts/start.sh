#!/usr/bin/env bash
# Installs what is missing, builds the release binary and runs the main program.
# Until the lab server lands this runs the engine benchmark (notereach bench engine).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh release
exec ./build/release/server/notereach bench engine "$@"
