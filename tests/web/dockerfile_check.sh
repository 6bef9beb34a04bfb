#!/usr/bin/env bash
# Checks the Dockerfile without a Docker engine (CI has none): every RUN of the build stage calls
# only the project's scripts, which exist and are executable; the runtime stage only installs
# packages and creates the user; the image runs as a non-root USER, keeps the database on a
# VOLUME, EXPOSEs 8080, has a HEALTHCHECK through `notereach healthcheck`, serves on 0.0.0.0:8080.
# Prints one line per check and "N passed, N failed".
set -uo pipefail
cd "$(dirname "$0")/../.."
file="${1:-Dockerfile}"
passed=0
failed=0
check() { # check NAME CONDITION-EXIT-CODE
  if [[ "$2" == 0 ]]; then echo "ok - $1"; passed=$((passed + 1)); else echo "not ok - $1"; failed=$((failed + 1)); fi
}
[[ -f "$file" ]] || { echo "dockerfile_check: $file missing"; echo "0 passed, 1 failed"; exit 1; }

# Join continuation lines, drop comments.
joined="$(sed -e 's/#.*$//' "$file" | sed -e ':a' -e '/\\$/N; s/\\\n/ /; ta' | sed -e 's/[[:space:]]\+/ /g' -e 's/^ //')"

stages="$(grep -ciE '^FROM ' <<<"$joined")"
check "multi-stage build ($stages FROM lines)" "$([[ $stages -ge 2 ]]; echo $?)"
check "build stage on debian:12" "$(grep -qiE '^FROM debian:12(@[^ ]*)? AS build' <<<"$joined"; echo $?)"
check "runtime stage on debian:12-slim" "$(grep -qiE '^FROM debian:12-slim(@[^ ]*)? AS ' <<<"$joined"; echo $?)"

# RUN steps of the build stage: only the project's scripts.
build_runs="$(awk 'BEGIN{IGNORECASE=1} /^FROM /{stage++} stage==1 && /^RUN /{sub(/^RUN /,""); print}' <<<"$joined")"
allowed='^bash scripts/(install-deps\.sh( --serve)?|build\.sh( release( notereach)?)?|build-web\.sh)$'
bad=0
while IFS= read -r run; do
  [[ -z "$run" ]] && continue
  if ! grep -qE "$allowed" <<<"$run"; then echo "  build-stage RUN not a project script: $run"; bad=1; fi
done <<<"$build_runs"
check "build-stage RUN steps are the project's scripts only" "$bad"
for s in install-deps.sh build.sh build-web.sh; do
  check "build stage runs scripts/$s" "$(grep -qE "^bash scripts/$s" <<<"$build_runs"; echo $?)"
  check "scripts/$s exists and is executable" "$([[ -x scripts/$s ]]; echo $?)"
  check "scripts/$s passes bash -n" "$(bash -n scripts/$s; echo $?)"
done

# Runtime RUN steps: apt-get install of packages, user creation, directories; nothing fetched.
runtime_runs="$(awk 'BEGIN{IGNORECASE=1} /^FROM /{stage++} stage>=2 && /^RUN /{sub(/^RUN /,""); print}' <<<"$joined")"
bad=0
while IFS= read -r run; do
  [[ -z "$run" ]] && continue
  if grep -qE '(curl|wget|git clone|pip|npm|https?://)' <<<"$run"; then echo "  runtime RUN fetches something: $run"; bad=1; fi
done <<<"$runtime_runs"
check "runtime RUN steps fetch nothing but Debian packages" "$bad"
for lib in libbullet3.24 libfftw3-double3 libsqlite3-0 libssl3; do
  check "runtime installs $lib" "$(grep -q "$lib" <<<"$runtime_runs"; echo $?)"
done
# The packages named must be the ones install-deps.sh builds against (same Debian release).
check "install-deps.sh builds against libbullet-dev, libfftw3-dev, libsqlite3-dev, libssl-dev" \
  "$(for p in libbullet-dev libfftw3-dev libsqlite3-dev libssl-dev; do grep -q "$p" scripts/install-deps.sh || exit 1; done; echo 0)"

user="$(grep -iE '^USER ' <<<"$joined" | tail -n1 | awk '{print $2}')"
check "runs as a non-root USER ($user)" "$([[ -n "$user" && "$user" != root && "$user" != 0 && "$user" != 0:0 ]]; echo $?)"
check "VOLUME for the database" "$(grep -qiE '^VOLUME .*/data' <<<"$joined"; echo $?)"
check "EXPOSE 8080" "$(grep -qiE '^EXPOSE 8080' <<<"$joined"; echo $?)"
check "HEALTHCHECK uses notereach healthcheck" "$(grep -qiE '^HEALTHCHECK .*CMD \[ ?"notereach", ?"healthcheck"' <<<"$joined"; echo $?)"
check "CMD serves on 0.0.0.0:8080 with the db on /data and the web files" \
  "$(grep -iE '^CMD ' <<<"$joined" | grep -q '"serve"' && grep -iE '^CMD ' <<<"$joined" | grep -q '"0.0.0.0"' && grep -iE '^CMD ' <<<"$joined" | grep -q '/data/' && grep -iE '^CMD ' <<<"$joined" | grep -q '"--web"'; echo $?)"
check "the binary and web/dist are copied from the build stage" \
  "$(grep -qE '^COPY --from=build .*server/notereach' <<<"$joined" && grep -qE '^COPY --from=build .*web/dist' <<<"$joined"; echo $?)"
check ".dockerignore keeps build/ and node_modules out" "$([[ -f .dockerignore ]] && grep -q '^build/' .dockerignore && grep -q 'node_modules' .dockerignore; echo $?)"

echo "$passed passed, $failed failed"
[[ $failed -eq 0 ]]
