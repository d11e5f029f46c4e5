#!/usr/bin/env bash
# A one-node Slurm on this machine (Debian's slurm-wlm and munge), for trying
# `garla experiment --slurm` without a cluster and for tests/slurm.rs.
#
# Usage:
#   cluster/slurm-local.sh start DIR   # config, state and logs in DIR; prints the SLURM_CONF line
#   cluster/slurm-local.sh stop DIR
#
# start writes DIR/slurm.conf (one node, `garla-node`, with this machine's CPUs; partition
# `garla`; no accounting, no cgroups), starts munged if it is not running, then slurmctld and
# slurmd with their pid files and logs in DIR, and waits until the node is idle. Slurm's
# commands find this cluster through `export SLURM_CONF=DIR/slurm.conf`. Needs root (slurmd
# runs jobs as their users) and the packages: `apt-get install slurm-wlm munge`.
set -euo pipefail

prog=slurm-local.sh
die() {
  echo "$prog: error: $*" >&2
  exit 1
}

action=${1:-}
dir=${2:-}
[[ $action == start || $action == stop ]] && [[ -n $dir ]] ||
  die "usage: $prog start|stop DIR"
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
export SLURM_CONF=$dir/slurm.conf

stop() {
  local name
  for name in slurmd slurmctld; do
    if [[ -f $dir/$name.pid ]]; then
      kill "$(cat "$dir/$name.pid")" 2>/dev/null || true
      rm -f "$dir/$name.pid"
    fi
  done
}

if [[ $action == stop ]]; then
  stop
  echo "$prog: stopped the Slurm of $dir"
  exit 0
fi

for tool in slurmctld slurmd sbatch squeue scontrol munged; do
  command -v "$tool" >/dev/null || [[ -x /usr/sbin/$tool ]] ||
    die "$tool not found: install Debian's slurm-wlm and munge (apt-get install slurm-wlm munge)"
done
[[ $(id -u) == 0 ]] || die "a local slurmd must run as root (it starts jobs as their users)"

if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
  [[ -f /etc/munge/munge.key ]] || /usr/sbin/mungekey --create >/dev/null
  /etc/init.d/munge start >/dev/null || die "cannot start munged (see /var/log/munge/munged.log)"
  for _ in $(seq 20); do
    munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break
    sleep 0.5
  done
  munge -n | unmunge >/dev/null 2>&1 || die "munged started but does not answer"
fi

stop
mkdir -p "$dir/state" "$dir/spool"
cpus=$(nproc)
host=$(hostname -s)
ctld_port=${GARLA_SLURMCTLD_PORT:-6817}
slurmd_port=${GARLA_SLURMD_PORT:-6818}
cat >"$SLURM_CONF" <<EOF
# Written by cluster/slurm-local.sh: a one-node Slurm for garla's tests.
ClusterName=garla-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
KillWait=10
NodeName=garla-node NodeAddr=127.0.0.1 NodeHostname=$host CPUs=$cpus State=UNKNOWN
PartitionName=garla Nodes=garla-node Default=YES MaxTime=INFINITE State=UP
EOF

/usr/sbin/slurmctld -i || die "slurmctld did not start; see $dir/slurmctld.log"
/usr/sbin/slurmd -N garla-node || die "slurmd did not start; see $dir/slurmd.log"
for _ in $(seq 60); do
  state=$(sinfo -h -n garla-node -o %T 2>/dev/null || true)
  [[ $state == idle* ]] && break
  sleep 0.5
done
[[ ${state:-} == idle* ]] ||
  die "the node is '${state:-unknown}', not idle, after 30 s; see $dir/slurmctld.log and $dir/slurmd.log"
echo "$prog: Slurm up (node garla-node, $cpus CPUs, partition garla)"
echo "export SLURM_CONF=$SLURM_CONF"
