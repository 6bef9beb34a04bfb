#!/usr/bin/env bash
# Builds the `fuzz` preset (clang, libFuzzer + ASan + UBSan) and runs every fuzz target of
# tests/fuzz for SECONDS each (default 30), NOTEREACH_FUZZ_JOBS at a time (default 2). Fails if
# any target finds a crash, a leak, a timeout or runs out of memory; prints per-target totals.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]      targets: wav layout model http ws (default: all)
#
# Each run starts from the corpus kept in the repository (tests/fuzz/corpus/TARGET, read only)
# and writes what it finds to build/fuzz/corpus/TARGET; crash inputs go to
# build/fuzz/artifacts/TARGET/, logs to build/fuzz/logs/TARGET.log.
# NOTEREACH_FUZZ_MERGE=1 then minimizes (-merge=1) the repository corpus plus the new inputs back
# into tests/fuzz/corpus/TARGET (the hand-made seed-* files are always kept).
# The documented long run (one core, low priority):
#   NOTEREACH_FUZZ_JOBS=1 NOTEREACH_FUZZ_MERGE=1 nice -n 10 scripts/fuzz.sh 600
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-30}"
shift || true
targets=("$@")
((${#targets[@]})) || targets=(wav layout model http ws)
parallel="${NOTEREACH_FUZZ_JOBS:-2}"
root=build/fuzz
bin="$root/tests/fuzz"

cmake --preset fuzz >/dev/null
cmake --build --preset fuzz -j "${NOTEREACH_JOBS:-2}" --target "${targets[@]/#/fuzz_}"

declare -A dict=([http]=http.dict [ws]=ws.dict [layout]=json.dict [model]=json.dict)
# Per-input time limit: the decoders answer in microseconds; a request to the lab server may
# render and perceive a demonstration under ASan (its harness aborts by itself after 20 s).
declare -A timeout_s=([wav]=10 [layout]=10 [model]=10 [http]=60 [ws]=60)

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

run_target() {
  local t="$1" work="$root/corpus/$1" art="$root/artifacts/$1/" log="$root/logs/$1.log"
  mkdir -p "$work" "$art" "$root/logs" "$root/tmp/$t"
  local args=(-max_total_time="$seconds" -timeout="${timeout_s[$t]}" -rss_limit_mb=2048 -max_len=8192
              -print_final_stats=1 -artifact_prefix="$art")
  [[ -n "${dict[$t]:-}" ]] && args+=(-dict="tests/fuzz/dict/${dict[$t]}")
  local rc=0
  # One process per target: one core each (the lab server's harnesses add its I/O thread).
  TMPDIR="$root/tmp/$t" "$bin/fuzz_$t" "${args[@]}" "$work" "tests/fuzz/corpus/$t" >"$log" 2>&1 || rc=$?
  echo "$rc" >"$root/logs/$t.rc"
  rm -rf "$root/tmp/$t"
}

merge_target() {
  local t="$1" repo="tests/fuzz/corpus/$1" merged="$root/merged/$1"
  rm -rf "$merged" && mkdir -p "$merged"
  TMPDIR="$root/tmp" "$bin/fuzz_$t" -merge=1 -timeout="${timeout_s[$t]}" -rss_limit_mb=2048 -max_len=8192 \
    "$merged" "$repo" "$root/corpus/$t" >"$root/logs/$t.merge.log" 2>&1
  # Keep the seeds by name; drop merged copies of them; replace everything else.
  local seeds
  seeds=$(cd "$repo" && sha1sum seed-* regress-* 2>/dev/null | cut -d' ' -f1 | sort -u)
  for f in "$merged"/*; do
    [[ -e "$f" ]] || continue
    grep -qx "$(sha1sum "$f" | cut -d' ' -f1)" <<<"$seeds" && rm -f "$f"
  done
  find "$repo" -maxdepth 1 -type f ! -name 'seed-*' ! -name 'regress-*' -delete
  cp "$merged"/* "$repo"/ 2>/dev/null || true
}

start=$SECONDS
echo "fuzz: ${targets[*]} for ${seconds} s each, ${parallel} at a time" >&2
for t in "${targets[@]}"; do
  [[ -x "$bin/fuzz_$t" ]] || { echo "fuzz: no target fuzz_$t" >&2; exit 2; }
  rm -f "$root/logs/$t.rc"
  while (($(jobs -rp | wc -l) >= parallel)); do wait -n || true; done
  run_target "$t" &
done
wait

failed=0
printf '%-7s %10s %9s %7s %7s %8s %9s  %s\n' target seconds execs exec/s cov ft corpus result >&2
for t in "${targets[@]}"; do
  log="$root/logs/$t.log"
  rc=$(cat "$root/logs/$t.rc" 2>/dev/null || echo 99)
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1 | cut -d' ' -f2)
  ft=$(grep -oE 'ft: [0-9]+' "$log" | tail -1 | cut -d' ' -f2)
  n=$(grep -oE 'corp: [0-9]+/[0-9]+[a-zA-Z]*' "$log" | tail -1 | cut -d' ' -f2)
  result=ok
  if [[ "$rc" != 0 ]] || grep -qE '^==[0-9]+==ERROR|^SUMMARY: |^INFO: libFuzzer: out-of-memory' "$log"; then
    result="FAILED (exit $rc; $(grep -m1 -oE 'ERROR: [A-Za-z]+: [a-z -]+|SUMMARY: .*' "$log" || echo see log)); log $log"
    failed=1
  fi
  printf '%-7s %10s %9s %7s %7s %8s %9s  %s\n' "$t" "$seconds" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "${n:-?}" "$result" >&2
  if [[ "$result" != ok ]]; then
    ls "$root/artifacts/$t/" >&2 || true
  fi
done

if [[ "${NOTEREACH_FUZZ_MERGE:-0}" == 1 && "$failed" == 0 ]]; then
  for t in "${targets[@]}"; do
    merge_target "$t"
    echo "fuzz: merged tests/fuzz/corpus/$t: $(find "tests/fuzz/corpus/$t" -type f | wc -l) files," \
         "$(du -sk "tests/fuzz/corpus/$t" | cut -f1) KiB" >&2
  done
fi
echo "fuzz: $([[ $failed == 0 ]] && echo 'no crash, leak or timeout' || echo FAILED) in $((SECONDS - start)) s" >&2
exit "$failed"
