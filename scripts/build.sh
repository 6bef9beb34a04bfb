#!/usr/bin/env bash
# Configures and builds one CMake preset (default: release). Usage: scripts/build.sh [PRESET]
# NOTEREACH_NATIVE=OFF builds a release binary that runs on any x86-64 (the Docker image does).
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
extra=()
[[ -n "${NOTEREACH_NATIVE:-}" ]] && extra+=("-DNOTEREACH_NATIVE=${NOTEREACH_NATIVE}")
cmake --preset "$preset" "${extra[@]}" >/dev/null
cmake --build --preset "$preset" -j "${NOTEREACH_JOBS:-$(nproc)}"
