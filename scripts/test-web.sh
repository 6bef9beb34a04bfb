#!/usr/bin/env bash
# Builds the browser lab, runs its unit tests (node --test), the Dockerfile check and the browser
# end-to-end test against a real `notereach serve`.
# Usage: scripts/test-web.sh [NOTEREACH_BINARY] [e2e options, e.g. --update-docs]
#   The binary may also come from $NOTEREACH_BINARY; with --mock (or no binary) the e2e runs
#   against tests/web/mock-server.mjs, which implements docs/api.md without learning anything.
set -euo pipefail
cd "$(dirname "$0")/.."
binary="${NOTEREACH_BINARY:-}"
if [[ $# -gt 0 && "$1" != --* ]]; then binary="$1"; shift; fi
bash scripts/build-web.sh
echo "== web unit tests" >&2
node --test tests/web/unit/
echo "== Dockerfile check" >&2
bash tests/web/dockerfile_check.sh
echo "== web end-to-end" >&2
if [[ " $* " == *" --mock "* ]]; then
  node tests/web/e2e.mjs "$@"
elif [[ -n "$binary" ]]; then
  NOTEREACH_BINARY="$binary" node tests/web/e2e.mjs "$@"
else
  echo "test-web: no binary given (\$1 or NOTEREACH_BINARY); the end-to-end test needs one (or --mock)" >&2
  exit 2
fi
