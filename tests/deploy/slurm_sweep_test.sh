#!/usr/bin/env bash
# End-to-end test of the Slurm path on a real one-node cluster that it starts itself
# (scripts/slurm/local-cluster.sh; munged, slurmctld, slurmd as root, on 127.0.0.1):
#   1. `experiment strategies --runs 8 --samples 30` as 4 array tasks + a merge job
#      (scripts/slurm/sweep.sh --wait) gives files byte-identical to the same command run once
#      here (all but timing.json);
#   2. the merge refuses a missing and a duplicated shard with a clear error (exit 2);
#   3. `notereach serve --experiments-on slurm` runs an experiment to "done" on the cluster (the
#      same files again, per-shard states and progress in its JSON), and a REST cancel of a second
#      one scancels its array: squeue then lists none of its jobs.
# Every daemon is stopped by its PID at the end, pass or fail.
#   bash tests/deploy/slurm_sweep_test.sh path/to/notereach
# Exit 77 (ctest: skipped) where the Slurm binaries are missing or not root.
set -euo pipefail
bin=$(cd "$(dirname "${1:?usage: $0 NOTEREACH_BINARY}")" && pwd)/$(basename "$1")
repo=$(cd "$(dirname "$0")/../.." && pwd)
py=/usr/bin/python3; [[ -x $py ]] || py=python3

for b in munged mungekey slurmctld slurmd sbatch squeue scontrol scancel; do
  command -v "$b" >/dev/null || { echo "skipped: slurm not installed ($b missing; slurm-wlm, munge)"; exit 77; }
done
[[ $(id -u) -eq 0 ]] || { echo "skipped: slurmd needs root"; exit 77; }
if ! "$bin" help 2>&1 | grep -q 'experiment merge'; then
  echo "skipped: $bin has no 'experiment merge' (the sharding CLI is not in this build)"; exit 77
fi

tmp=$(mktemp -d /tmp/notereach-slurm-test.XXXXXX)
server_pid=""
cleanup() {
  local rc=$?
  if [[ -n $server_pid ]] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$server_pid" 2>/dev/null || true
  fi
  if [[ -n ${SLURM_CONF:-} ]]; then  # nothing of ours left queued before the daemons go
    scancel --full $(squeue -h -o %A 2>/dev/null | sort -u) >/dev/null 2>&1 || true
  fi
  bash "$repo/scripts/slurm/local-cluster.sh" stop "$tmp/cluster" || true
  if ((rc != 0)); then
    echo "--- slurmctld.log (tail)"; tail -n 20 "$tmp/cluster/log/slurmctld.log" 2>/dev/null || true
    echo "--- server log (tail)"; tail -n 20 "$tmp/server.log" 2>/dev/null || true
    for f in "$tmp"/*/logs/*.err; do [[ -s $f ]] && { echo "--- $f"; tail -n 5 "$f"; }; done
    echo "FAILED (kept $tmp)"
  else
    rm -rf "$tmp"
  fi
  exit "$rc"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
t() { date +%s.%N; }
secs() { "$py" -c "print(f'{$2 - $1:.1f}')"; }

eval "$(bash "$repo/scripts/slurm/local-cluster.sh" start "$tmp/cluster")"
echo "cluster up: $SLURM_CONF"
exp=(strategies --runs 8 --samples 30 --jobs 1)

# 1. The one-process run, then the same as 4 shards + merge on the cluster.
t0=$(t)
NOTEREACH_PROGRESS=json "$bin" experiment "${exp[@]}" --out "$tmp/local" >/dev/null 2>"$tmp/local.err" ||
  fail "local run: $(tail -1 "$tmp/local.err")"
t1=$(t)
bash "$repo/scripts/slurm/sweep.sh" --dir "$tmp/sweep" --shards 4 --binary "$bin" --wait -- "${exp[@]}" \
  >"$tmp/sweep.out" || fail "sweep.sh --wait failed"
t2=$(t)
echo "one process: $(secs "$t0" "$t1") s; 4 shards + merge on the local Slurm: $(secs "$t1" "$t2") s"
grep -q '^array_job=[0-9]* merge_job=[0-9]* ' "$tmp/sweep.out" || fail "sweep.sh printed: $(cat "$tmp/sweep.out")"
for i in 0 1 2 3; do [[ -f $tmp/sweep/shards/$i/shard.json ]] || fail "shard $i wrote no shard.json"; done
grep -q '"progress"' "$tmp/sweep/logs/shard-0.err" || fail "shard 0 wrote no progress lines"
# compare DIR_A DIR_B [reproduce]: the same top-level files, byte for byte, but timing.json (wall
# time); with `reproduce`, report.html is compared without its Reproduce line (the command that
# ran: the server spells out every default option the CLI run left implicit).
compare() {
  local a=$1 b=$2 n=0 f
  for f in "$a"/*; do
    [[ -f $f ]] || continue
    f=$(basename "$f")
    [[ $f == timing.json ]] && continue
    [[ -f $b/$f ]] || fail "$b has no $f"
    if [[ ${3:-} == reproduce && $f == report.html ]]; then
      cmp -s <(sed 's|<pre>notereach experiment [^<]*||' "$a/$f") <(sed 's|<pre>notereach experiment [^<]*||' "$b/$f") ||
        fail "$f differs between $a and $b (beyond its Reproduce line)"
    else
      cmp -s "$a/$f" "$b/$f" || fail "$f differs between $a and $b"
    fi
    n=$((n + 1))
  done
  for f in "$b"/*; do
    [[ -f $f ]] || continue
    f=$(basename "$f")
    [[ $f == timing.json || -f $a/$f ]] || fail "$b has $f, which $a has not"
  done
  ((n >= 3)) || fail "only $n files compared"
  echo "ok: $n files byte-identical ($a vs $b)"
}
compare "$tmp/local" "$tmp/sweep"

# 2. The merge's own checks: a missing and a duplicated shard.
s=$tmp/sweep/shards
set +e
"$bin" experiment merge "$tmp/m1" "$s/0" "$s/1" "$s/2" >/dev/null 2>"$tmp/m1.err"; rc1=$?
"$bin" experiment merge "$tmp/m2" "$s/0" "$s/1" "$s/2" "$s/2" >/dev/null 2>"$tmp/m2.err"; rc2=$?
set -e
[[ $rc1 -eq 2 ]] || fail "merge without shard 3: exit $rc1, not 2"
[[ $rc2 -eq 2 ]] || fail "merge with shard 2 twice: exit $rc2, not 2"
grep -q '^notereach: error: .*3' "$tmp/m1.err" || fail "missing shard: unclear error: $(cat "$tmp/m1.err")"
grep -q '^notereach: error: .*2' "$tmp/m2.err" || fail "duplicate shard: unclear error: $(cat "$tmp/m2.err")"
echo "ok: missing shard -> $(cat "$tmp/m1.err")"
echo "ok: duplicate shard -> $(cat "$tmp/m2.err")"

# 3. The server on Slurm: one experiment to done, one cancelled.
mkdir -p "$tmp/web"
"$bin" serve --port 0 --bind 127.0.0.1 --db "$tmp/lab.db" --web "$tmp/web" \
  --experiments-on slurm --slurm-shards 4 --slurm-sweep "$repo/scripts/slurm/sweep.sh" \
  --slurm-poll-ms 300 2>"$tmp/server.log" &
server_pid=$!
port=""
for _ in $(seq 100); do
  port=$(grep -o '"msg":"listening"[^}]*"port":[0-9]*' "$tmp/server.log" 2>/dev/null | grep -o '[0-9]*$' || true)
  [[ -n $port ]] && break
  sleep 0.1
done
[[ -n $port ]] || fail "server did not start"
api=http://127.0.0.1:$port/api/v1
field() { "$py" -c "import json,sys; d=json.load(sys.stdin); print(eval(sys.argv[1]))" "$1"; }
post() { curl -sf -XPOST "$api$1" -H 'Content-Type: application/json' -d "$2"; }
wait_status() {  # wait_status ID STATUS SECONDS
  local st=""
  for _ in $(seq $(($3 * 5))); do
    st=$(curl -sf "$api/experiments/$1" | field 'd["status"]')
    [[ $st == "$2" ]] && return 0
    [[ $st == failed ]] && fail "experiment $1 failed: $(curl -sf "$api/experiments/$1" | field 'd["error"]')"
    sleep 0.2
  done
  fail "experiment $1 is $st after $3 s, not $2"
}

id=$(post /experiments '{"name":"strategies","runs":8,"samples":30,"jobs":1}' | field 'd["id"]')
wait_status "$id" done 90
e=$(curl -sf "$api/experiments/$id")
[[ $(echo "$e" | field 'd["backend"]') == slurm ]] || fail "no backend slurm in $e"
[[ $(echo "$e" | field 'len(d["shards"])') == 4 ]] || fail "not 4 shards in $e"
[[ $(echo "$e" | field 'all(s["state"]=="COMPLETED" and s["done"]==s["total"]>0 for s in d["shards"])') == True ]] ||
  fail "shards not all COMPLETED with their runs done: $e"
echo "ok: server experiment done on Slurm: $(echo "$e" | field 'd["shards"]')"
compare "$tmp/local" "$tmp/lab.db.experiments/$id" reproduce
curl -sf "$api/experiments/$id/summary.json" | cmp -s - "$tmp/local/summary.json" ||
  fail "the server's summary.json is not the one-process run's"

id=$(post /experiments '{"name":"strategies","runs":8,"samples":5000,"jobs":1}' | field 'd["id"]')
for _ in $(seq 150); do  # until Slurm runs some of its shards
  running=$(curl -sf "$api/experiments/$id" | field 'sum(s["state"]=="RUNNING" for s in d.get("shards",[]))')
  [[ $running -ge 1 ]] && break
  sleep 0.2
done
[[ $running -ge 1 ]] || fail "no shard of $id ever ran: $(curl -sf "$api/experiments/$id")"
jobs_of=$(curl -sf "$api/experiments/$id" | field 'd["slurm"]["array_job"]+","+d["slurm"]["merge_job"]')
[[ -n $(squeue -h -j "$jobs_of") ]] || fail "squeue does not list $jobs_of before the cancel"
post "/experiments/$id/cancel" '{}' >/dev/null || fail "cancel refused"
wait_status "$id" cancelled 60
left=$(squeue -h -r -j "$jobs_of" -o '%i %T')
[[ -z $left ]] || fail "squeue still lists, after cancel: $left"
echo "ok: cancel from the server: status cancelled, squeue lists none of jobs $jobs_of"
echo "passed"
