#!/usr/bin/env bash
# A real single-node Slurm cluster in a directory, for tests and for trying scripts/slurm/sweep.sh
# on one machine (Debian 12: slurm-wlm 22.05, munge 0.5; as root):
#   scripts/slurm/local-cluster.sh start DIR   writes DIR/slurm.conf, starts munged, slurmctld and
#                                              slurmd (their state, logs and pid files in DIR),
#                                              waits until the node is idle; prints
#                                              `export SLURM_CONF=DIR/slurm.conf`
#   scripts/slurm/local-cluster.sh stop DIR    stops the three daemons by the pids in DIR
#   scripts/slurm/local-cluster.sh env DIR     prints the export line again
# The clients (sbatch, squeue, scontrol, scancel) need SLURM_CONF=DIR/slurm.conf. Everything
# listens on 127.0.0.1 only; the two ports are chosen free from 20000–29999 (NOTEREACH_SLURM_PORT
# forces the first: slurmctld on it, slurmd on the next). munged has its own key and socket in DIR
# (slurm reaches it through AuthInfo=socket=...), so a system munged, if any, is left alone.
# No accounting (accounting_storage/none): sacct has nothing to report; jobs are followed with
# squeue and, once finished, `scontrol show job` (kept MinJobAge = 600 s).
set -euo pipefail

usage() { echo "usage: $0 start|stop|env DIR" >&2; exit 2; }
[[ $# -eq 2 ]] || usage
cmd=$1
dir=$(mkdir -p "$2" && cd "$2" && pwd)
conf=$dir/slurm.conf

port_free() { ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }

stop_pidfile() {  # stop_pidfile FILE NAME: SIGTERM, then SIGKILL after 5 s
  local f=$1 name=$2 pid
  [[ -s $f ]] || return 0
  pid=$(cat "$f")
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then
      echo "local-cluster: $name ($pid) still alive after 5 s; SIGKILL" >&2
      kill -KILL "$pid" 2>/dev/null || true
    fi
  fi
  rm -f "$f"
}

case "$cmd" in
  env) echo "export SLURM_CONF=$conf" ;;
  stop)
    stop_pidfile "$dir/slurmd.pid" slurmd
    stop_pidfile "$dir/slurmctld.pid" slurmctld
    stop_pidfile "$dir/munged.pid" munged
    ;;
  start)
    for b in munged mungekey slurmctld slurmd sbatch scontrol; do
      command -v "$b" >/dev/null || { echo "local-cluster: $b not installed (slurm-wlm, munge)" >&2; exit 3; }
    done
    [[ $(id -u) -eq 0 ]] || { echo "local-cluster: must run as root (slurmd)" >&2; exit 3; }
    mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
    chmod 700 "$dir/munge"
    [[ -s $dir/munge/munge.key ]] || mungekey --create --keyfile="$dir/munge/munge.key" --bits=1024
    chmod 400 "$dir/munge/munge.key"
    munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
      --pid-file="$dir/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/munged.seed"

    port=${NOTEREACH_SLURM_PORT:-}
    if [[ -z $port ]]; then
      for _ in $(seq 50); do
        p=$((20000 + RANDOM % 9998))
        if port_free "$p" && port_free $((p + 1)); then port=$p; break; fi
      done
    fi
    [[ -n $port ]] || { echo "local-cluster: no two free ports found" >&2; exit 1; }
    host=$(hostname -s)
    cpus=${NOTEREACH_SLURM_CPUS:-2}
    cat >"$conf" <<EOF
# Written by scripts/slurm/local-cluster.sh: one node, this host, everything under $dir.
ClusterName=notereach-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/builtin
# Schedule at once when a job ends (the default batches it by up to 3 s per wave of shards).
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
ReturnToService=2
MinJobAge=600
KillWait=5
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    export SLURM_CONF=$conf
    slurmctld -f "$conf"
    slurmd -f "$conf"
    # The node reports in within a few seconds; wait for it to be schedulable.
    for _ in $(seq 150); do
      state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
      [[ $state == idle* || $state == mixed* ]] && break
      sleep 0.2
    done
    if [[ $state != idle* && $state != mixed* ]]; then
      echo "local-cluster: node not idle after 30 s (state '${state:-?}'); logs in $dir/log" >&2
      exit 1
    fi
    echo "export SLURM_CONF=$conf"
    ;;
  *) usage ;;
esac
