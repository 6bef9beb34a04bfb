#!/usr/bin/env bash
# Configures and builds one CMake preset (default: release), all its targets or the ones named.
# Usage: scripts/build.sh [PRESET [TARGET...]]     e.g. scripts/build.sh release notereach
# NOTEREACH_NATIVE=OFF builds a release binary that runs on any x86-64 (the Docker image does);
# NOTEREACH_BUILD_TESTS=OFF configures without the tests (no GoogleTest needed).
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
shift || true
extra=()
[[ -n "${NOTEREACH_NATIVE:-}" ]] && extra+=("-DNOTEREACH_NATIVE=${NOTEREACH_NATIVE}")
[[ -n "${NOTEREACH_BUILD_TESTS:-}" ]] && extra+=("-DNOTEREACH_BUILD_TESTS=${NOTEREACH_BUILD_TESTS}")
cmake --preset "$preset" "${extra[@]}" >/dev/null
targets=()
(($#)) && targets=(--target "$@")
cmake --build --preset "$preset" -j "${NOTEREACH_JOBS:-$(nproc)}" "${targets[@]}"
