#!/usr/bin/env bash
# Configures and builds one CMake preset (default: release), all its targets or the ones named.
# Usage: scripts/build.sh [PRESET [TARGET...]]     e.g. scripts/build.sh release notereach
# NOTEREACH_NATIVE=OFF builds a release binary that runs on any x86-64 (the Docker image does).
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
shift || true
extra=()
[[ -n "${NOTEREACH_NATIVE:-}" ]] && extra+=("-DNOTEREACH_NATIVE=${NOTEREACH_NATIVE}")
cmake --preset "$preset" "${extra[@]}" >/dev/null
targets=()
(($#)) && targets=(--target "$@")
cmake --build --preset "$preset" -j "${NOTEREACH_JOBS:-$(nproc)}" "${targets[@]}"
