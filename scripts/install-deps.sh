#!/usr/bin/env bash
# Installs every Debian package notereach needs to build, test and run.
#   scripts/install-deps.sh           everything (build, tests, benchmarks, browser tests, fuzzing,
#                                     the Slurm and Kubernetes checks)
#   scripts/install-deps.sh --serve   only what building and serving needs (scripts/start.sh): no
#                                     chromium, clang, GoogleTest, wrk, nginx, Slurm or munge
# Idempotent: packages already present are skipped by apt; safe to run again.
set -euo pipefail

serve=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libeigen3-dev          # engine/ and sim/ linear algebra
  libbullet-dev          # sim/ articulated arm (btMultiBody)
  libfftw3-dev           # sim/ perception (MFCC spectra)
  libboost1.74-dev       # server/ Boost.Beast / Asio (header-only parts)
  nlohmann-json3-dev     # server/ JSON codecs
  libsqlite3-dev sqlite3 # server/ persistence
  libssl-dev             # server/ SHA-256 of session tokens (libcrypto)
)
tests=(
  clang-format
  wrk nginx-light        # server/ load test and the nginx baseline of `bench server`
  chromium               # web/ end-to-end tests (driven by playwright-core)
  libgtest-dev libgmock-dev googletest
  libbenchmark-dev
  clang libclang-rt-14-dev  # tests/fuzz: clang 14 and its runtimes (-fsanitize=fuzzer: libFuzzer, ASan, UBSan)
  slurm-wlm munge        # tests/deploy: a one-node Slurm cluster (scripts/slurm/local-cluster.sh)
  python3-yaml           # tests/deploy: parses the Kubernetes manifests of deploy/k8s
)
packages=("${serve[@]}")
[[ "${1:-}" == --serve ]] || packages+=("${tests[@]}")

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done

# web/ build and front-end tests: Node.js and npm, from Debian unless the machine already has them
# (a nodesource build, say, which ships its own npm).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  missing+=(nodejs npm)
fi

if ((${#missing[@]})); then
  echo "install-deps: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update
  apt-get install -y --no-install-recommends "${missing[@]}"
  # The downloaded archives are not needed once installed (1.5 GB for the whole list): a CI run
  # at b04c912 ran out of disk while compiling.
  apt-get clean
else
  echo "install-deps: all Debian packages present" >&2
fi
