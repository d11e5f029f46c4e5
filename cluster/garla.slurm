#!/usr/bin/env bash
# Slurm batch template for one distributed garla run: node 0 of the allocation runs the
# learner, every other node runs one `garla actor` process with ACTORS_PER_NODE rollout
# actors connecting to node 0.
#
# It is also the job script of `garla experiment --slurm`, which submits it as a job array
# with GARLA_EXPERIMENT_TASKS set: each array task is then one whole run of the experiment
# (`garla train`, on one node), and none of the distributed set-up below applies.
#
# Submit from the checkout root (it must be built: bash scripts/setup.sh && cargo build
# --release) on a filesystem every node sees at the same path:
#   sbatch cluster/garla.slurm
#   sbatch --nodes=5 --export=ALL,GARLA_CONFIG=configs/switch.toml cluster/garla.slurm
#
# Secured by default (cluster/README.md, "On a shared network"): unless the config has its own
# TLS table ([transport] root_ca), the job makes a fresh certificate set for its node 0 with
# `garla certs` in GARLA_CERTS (default certs/slurm-JOBID, on the shared filesystem, private
# to you) and starts every process with --transport GARLA_CERTS/transport.toml: TLS with
# mutual authentication, logins and access control for zenoh, HTTPS with a login for
# /metrics. GARLA_INSECURE=1 runs plain TCP and plain-HTTP /metrics instead (a network only
# you use). Every garla process turns the tcp/ endpoints below into quic/ ones (QUIC over UDP,
# TLS 1.3 inside; tls/ ones with the table's `link = "tls"`).
#
# EDIT: the #SBATCH lines below (nodes, CPUs, time, partition, account).
#SBATCH --job-name=garla
#SBATCH --nodes=3
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=16
#SBATCH --time=24:00:00
#SBATCH --output=garla-%j.out
# About 5 minutes before the time limit Slurm sends USR1 to this script, which then runs
# `garla stop`: the run ends cleanly instead of being killed at the limit.
#SBATCH --signal=B:USR1@300
##SBATCH --partition=EDIT
##SBATCH --account=EDIT
##SBATCH --exclusive
set -euo pipefail

# EDIT: the config (the same file for every process; its [run] id names the zenoh keys) and
# the number of rollout actors per actor node (each is its own MuJoCo instance: about one CPU).
CONFIG=${GARLA_CONFIG:-configs/door.toml}
ACTORS_PER_NODE=${GARLA_ACTORS_PER_NODE:-16}
PORT=${GARLA_PORT:-7447}                 # zenoh port of the learner (UDP for the secured QUIC link)
METRICS_PORT=${GARLA_METRICS_PORT:-9100} # learner /metrics; each actor node uses METRICS_PORT+1
RUN_DIR=${GARLA_RUN_DIR:-}               # empty: garla's default runs/<run id>-<timestamp>
RESUME=${GARLA_RESUME:-}                 # a run folder to resume from (after a crash), or empty
WAIT_S=${GARLA_WAIT:-120}                # seconds to wait for the learner's /metrics port
CERTS=${GARLA_CERTS:-}                   # a garla certs folder (made if missing), or empty
INSECURE=${GARLA_INSECURE:-0}            # 1: no TLS, no logins (a trusted network only)

cd "${SLURM_SUBMIT_DIR:-.}"
BIN=${GARLA_BIN:-target/release/garla}
[[ -x $BIN ]] || { echo "garla.slurm: $PWD/$BIN not found; build it first (cargo build --release)" >&2; exit 1; }

# An array task of `garla experiment --slurm`: become that run's `garla train` (signals from
# Slurm, such as the INT before the time limit or scancel's TERM, reach it directly).
if [[ -n ${GARLA_EXPERIMENT_TASKS:-} ]]; then
  exec "$BIN" experiment task --tasks "$GARLA_EXPERIMENT_TASKS" --index "$SLURM_ARRAY_TASK_ID"
fi
[[ -f $CONFIG ]] || { echo "garla.slurm: config not found: $PWD/$CONFIG" >&2; exit 1; }
mkdir -p logs

mapfile -t nodes < <(scontrol show hostnames "$SLURM_JOB_NODELIST")
learner=${nodes[0]}
actor_nodes=("${nodes[@]:1}")
((${#actor_nodes[@]} > 0)) || echo "garla.slurm: warning: one node only, so no actors; use --nodes=2 or more" >&2
connect="tcp/$learner:$PORT"

# How every garla process is secured: the config's own table, a certs folder, or nothing.
security_args=() scheme=https
if [[ $INSECURE = 1 ]]; then
  security_args=(--insecure --insecure-metrics) scheme=http
elif [[ -n $CERTS ]] || ! awk '/^[[:space:]]*\[/ { t = ($0 ~ /^[[:space:]]*\[transport\][[:space:]]*(#.*)?$/) }
    t && /^[[:space:]]*root_ca[[:space:]]*=/ { found = 1 } END { exit !found }' "$CONFIG"; then
  CERTS=${CERTS:-certs/slurm-$SLURM_JOB_ID}
  if [[ ! -f $CERTS/transport.toml ]]; then
    (umask 077 && mkdir -p "$(dirname "$CERTS")")
    "$BIN" certs --out "$CERTS" --learner "$learner" >/dev/null ||
      { echo "garla.slurm: garla certs --out $CERTS failed" >&2; exit 1; }
    echo "garla.slurm: made the job's certificates in $CERTS (Prometheus: $CERTS/prometheus-tls.yml)"
  fi
  security_args=(--transport "$CERTS/transport.toml")
fi

# One task on one named node per job step; pass the CPUs on explicitly (recent srun versions
# do not take --cpus-per-task over from sbatch).
step=(srun --nodes=1 --ntasks=1 --kill-on-bad-exit=0)
[[ -n ${SLURM_CPUS_PER_TASK:-} ]] && step+=(--cpus-per-task="$SLURM_CPUS_PER_TASK")

learner_args=(learner --config "$CONFIG" --listen "tcp/0.0.0.0:$PORT" --metrics "0.0.0.0:$METRICS_PORT"
  "${security_args[@]}")
[[ -n $RUN_DIR ]] && learner_args+=(--run-dir "$RUN_DIR")
[[ -n $RESUME ]] && learner_args+=(--resume "$RESUME")

echo "garla.slurm: job $SLURM_JOB_ID, learner on $learner, ${#actor_nodes[@]} actor nodes x $ACTORS_PER_NODE rollout actors"
"${step[@]}" -w "$learner" --output="logs/learner-$SLURM_JOB_ID.log" "$BIN" "${learner_args[@]}" &
learner_pid=$!

stop_run() {
  echo "garla.slurm: sending stop to the run"
  "$BIN" stop --config "$CONFIG" --connect "$connect" "${security_args[@]}" ||
    echo "garla.slurm: garla stop failed" >&2
}
trap stop_run USR1

# Wait until the learner's /metrics port answers (this script runs on node 0, the learner's
# node): the learner serves it once its zenoh session listens, and unlike a QUIC (UDP)
# listener it answers a TCP probe whatever the link.
deadline=$((SECONDS + WAIT_S))
until timeout 3 bash -c 'exec 3<>"/dev/tcp/$0/$1"' "$learner" "$METRICS_PORT" 2>/dev/null; do
  if ! kill -0 "$learner_pid" 2>/dev/null; then
    echo "garla.slurm: the learner exited before serving $learner:$METRICS_PORT; see logs/learner-$SLURM_JOB_ID.log" >&2
    exit 1
  fi
  if ((SECONDS >= deadline)); then
    echo "garla.slurm: the learner's /metrics $learner:$METRICS_PORT did not answer within $WAIT_S s; see logs/learner-$SLURM_JOB_ID.log" >&2
    kill "$learner_pid" 2>/dev/null || true
    exit 1
  fi
  sleep 1
done
echo "garla.slurm: learner up at $connect; metrics: $scheme://$learner:$METRICS_PORT/metrics"

actor_pids=()
for i in "${!actor_nodes[@]}"; do
  node=${actor_nodes[$i]}
  # A distinct seed per process, 1000 apart, so per-actor seeds derived from it do not collide.
  "${step[@]}" -w "$node" --output="logs/actor-$SLURM_JOB_ID-$node.log" \
    "$BIN" actor --config "$CONFIG" --connect "$connect" --actors "$ACTORS_PER_NODE" \
    --metrics "0.0.0.0:$((METRICS_PORT + 1))" --seed "$((1000 * (i + 1)))" --name "$node" \
    "${security_args[@]}" &
  actor_pids+=("$!")
  echo "garla.slurm: actor process on $node; metrics: $scheme://$node:$((METRICS_PORT + 1))/metrics"
done

# The learner ends after [run] episodes (or on a stop) and then stops every actor. A wait
# interrupted by USR1 returns early while the learner still runs: wait again.
learner_status=0
while :; do
  if wait "$learner_pid"; then learner_status=0; else learner_status=$?; fi
  kill -0 "$learner_pid" 2>/dev/null || break
done
echo "garla.slurm: learner exited with status $learner_status"

# The actors got the stop message; give them a little time, then end the steps that remain.
for _ in $(seq 30); do
  alive=0
  for p in "${actor_pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
  ((alive)) || break
  sleep 1
done
for p in "${actor_pids[@]}"; do kill "$p" 2>/dev/null || true; done
wait || true
exit "$learner_status"
