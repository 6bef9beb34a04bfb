#!/usr/bin/env bash
# Runs one experiment on a Slurm cluster: a job array of N shards (`--shard I/N`, I from
# SLURM_ARRAY_TASK_ID) and a merge job that starts once every shard succeeded
# (--dependency=afterok:ARRAY) and writes what the one-process run would have written.
#
#   scripts/slurm/sweep.sh --dir /shared/sweeps/s1 --shards 4 [options] [--] strategies --runs 30 --samples 200
#
# The directory must be on a filesystem every node sees (NFS, Lustre, ...), and so must the binary
# (--binary, default the `notereach` on PATH, made absolute). Options (defaults in brackets):
#   --dir DIR             the shared directory (created) [required]
#   --shards N            array tasks [4]
#   --binary PATH         the notereach executable the nodes run [$(command -v notereach)]
#   --partition P         sbatch --partition [the cluster's default]
#   --time T              sbatch --time of each shard, e.g. 30 or 02:00:00 [01:00:00]
#   --merge-time T        sbatch --time of the merge job [00:15:00]
#   --cpus-per-task C     sbatch --cpus-per-task of each shard [1]; pass `--jobs C` to the
#                         experiment too, so a shard uses what it was given
#   --mem M               sbatch --mem of each shard (e.g. 2G) [the cluster's default]
#   --account A           sbatch --account [none]
#   --job-name NAME       [notereach-KIND]
#   --sbatch-arg ARG      one more sbatch argument for every job (repeatable)
#   --wait                return once the merge job has ended: exit 0 if it completed, 1 if it
#                         (or a shard) failed or was cancelled, with the merge's error line
# Prints one line on stdout: `array_job=ID merge_job=ID dir=DIR shards=N`.
#
# Layout of DIR (the lab server's Slurm backend reads the same files, server/src/jobs/slurm_backend.h):
#   DIR/shards/I/          shard I's --out: its runs' raw results and shard.json
#   DIR/logs/shard-I.err   shard I's stderr: NOTEREACH_PROGRESS=json lines ({"progress":{done,total,...}})
#   DIR/logs/merge.err     the merge job's stderr ("notereach: error: ..." if the shards disagree)
#   DIR/                   the merged files: summary.json, the CSVs, report.html, timing.json
#   DIR/slurm/             the two batch scripts, as submitted
set -euo pipefail

die() { echo "sweep.sh: $*" >&2; exit 2; }

dir="" shards=4 binary="" partition="" time_limit="01:00:00" merge_time="00:15:00" cpus=1 mem=""
account="" job_name="" wait=0 extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --dir) dir=${2:?}; shift 2 ;;
    --shards) shards=${2:?}; shift 2 ;;
    --binary) binary=${2:?}; shift 2 ;;
    --partition) partition=${2:?}; shift 2 ;;
    --time) time_limit=${2:?}; shift 2 ;;
    --merge-time) merge_time=${2:?}; shift 2 ;;
    --cpus-per-task) cpus=${2:?}; shift 2 ;;
    --mem) mem=${2:?}; shift 2 ;;
    --account) account=${2:?}; shift 2 ;;
    --job-name) job_name=${2:?}; shift 2 ;;
    --sbatch-arg) extra+=("${2:?}"); shift 2 ;;
    --wait) wait=1; shift ;;
    --help|-h) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; break ;;
    -*) die "unknown option $1 (see --help)" ;;
    *) break ;;
  esac
done
[[ $# -ge 1 ]] || die "no experiment given (e.g. -- strategies --runs 30)"
[[ -n $dir ]] || die "--dir is required (a directory every node sees)"
[[ $shards =~ ^[1-9][0-9]*$ ]] || die "--shards must be a positive integer, got '$shards'"
[[ $cpus =~ ^[1-9][0-9]*$ ]] || die "--cpus-per-task must be a positive integer, got '$cpus'"
kind=$1; shift
for a in "$@"; do
  [[ $a == --out || $a == --out=* || $a == --shard || $a == --shard=* ]] &&
    die "$a is set by sweep.sh (--dir, --shards)"
done
if [[ -z $binary ]]; then binary=$(command -v notereach) || die "no notereach on PATH: pass --binary"; fi
[[ -x $binary ]] || die "--binary $binary is not executable"
binary=$(cd "$(dirname "$binary")" && pwd)/$(basename "$binary")
command -v sbatch >/dev/null || die "sbatch not found (Slurm client tools)"
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
mkdir -p "$dir/shards" "$dir/logs" "$dir/slurm"
job_name=${job_name:-notereach-$kind}

# The batch scripts, with every argument quoted as given.
args=$(printf ' %q' "$@")
cat >"$dir/slurm/shard.sh" <<EOF
#!/usr/bin/env bash
# Shard \$SLURM_ARRAY_TASK_ID of $shards (written by scripts/slurm/sweep.sh).
set -euo pipefail
i=\${SLURM_ARRAY_TASK_ID:?not run as an array task}
export NOTEREACH_PROGRESS=json
exec $(printf %q "$binary") experiment $(printf %q "$kind")$args --shard "\$i/$shards" --out $(printf %q "$dir")/shards/"\$i"
EOF
shard_dirs=""
for ((i = 0; i < shards; ++i)); do shard_dirs+=" $(printf %q "$dir/shards/$i")"; done
cat >"$dir/slurm/merge.sh" <<EOF
#!/usr/bin/env bash
# Merges the $shards shards into $dir (written by scripts/slurm/sweep.sh).
set -euo pipefail
exec $(printf %q "$binary") experiment merge $(printf %q "$dir")$shard_dirs
EOF
chmod +x "$dir/slurm/shard.sh" "$dir/slurm/merge.sh"

common=(--parsable --chdir="$dir" --job-name="$job_name")
[[ -n $partition ]] && common+=(--partition="$partition")
[[ -n $account ]] && common+=(--account="$account")
common+=("${extra[@]}")
shard_opts=(--array="0-$((shards - 1))" --time="$time_limit" --cpus-per-task="$cpus" \
  --output="$dir/logs/shard-%a.out" --error="$dir/logs/shard-%a.err")
[[ -n $mem ]] && shard_opts+=(--mem="$mem")

array_job=$(sbatch "${common[@]}" "${shard_opts[@]}" "$dir/slurm/shard.sh")
array_job=${array_job%%;*}  # --parsable: "ID" or "ID;CLUSTER"
merge_job=$(sbatch "${common[@]}" --dependency="afterok:$array_job" --kill-on-invalid-dep=yes \
  --time="$merge_time" --output="$dir/logs/merge.out" --error="$dir/logs/merge.err" \
  "$dir/slurm/merge.sh") || { scancel "$array_job" || true; die "could not submit the merge job"; }
merge_job=${merge_job%%;*}
echo "array_job=$array_job merge_job=$merge_job dir=$dir shards=$shards"

((wait)) || exit 0
# Follow the merge job: squeue while it is queued or running, then its final state from
# scontrol (sacct too if the cluster keeps accounting).
while [[ -n $(squeue -h -j "$merge_job" -o %T 2>/dev/null) ]]; do sleep 1; done
state=$(scontrol show job -o "$merge_job" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2 || true)
if [[ -z $state ]] && command -v sacct >/dev/null; then
  state=$(sacct -n -P -X -j "$merge_job" -o State 2>/dev/null | head -1 | cut -d' ' -f1 || true)
fi
if [[ $state == COMPLETED ]]; then exit 0; fi
why=$(grep -h '^notereach: error: ' "$dir/logs/merge.err" "$dir"/logs/shard-*.err 2>/dev/null | tail -1 || true)
echo "sweep.sh: merge job $merge_job ended ${state:-in an unknown state}${why:+: $why}" >&2
exit 1
