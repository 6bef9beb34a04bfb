#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test: the dev preset (warnings as errors)
# and the asan-ubsan preset. This is the README's second quick-start command and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
presets=(dev asan-ubsan)
[[ -n "${NOTEREACH_TEST_PRESETS:-}" ]] && read -r -a presets <<<"$NOTEREACH_TEST_PRESETS"
for preset in "${presets[@]}"; do
  echo "== build ($preset)" >&2
  bash scripts/build.sh "$preset"
  echo "== test ($preset)" >&2
  ctest --preset "$preset"
done
