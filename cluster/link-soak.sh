#!/usr/bin/env bash
# How often a secured run's zenoh links drop and come back: a learner and two actor processes
# on this machine over loopback, secured with a fresh `garla certs` folder and the link asked
# for, train for S seconds; then every process's garla_transports_{opened,closed}_total is
# printed (a link that drops and comes back adds one to each) and the run is stopped.
#
# Usage: cluster/link-soak.sh --link tls|quic|tcp [--seconds 600] [--bin target/release/garla]
#                             [--config configs/switch-eased.toml] [--out DIR]
#   --link L     tls or quic (secured with a fresh certificate folder), or tcp (plain, --insecure
#                is not needed on loopback)
#   --seconds S  how long the run trains before the counters are read (default 600)
#   --bin B      the garla binary (default target/release/garla)
#   --config C   the run's config (default configs/switch-eased.toml; trains until stopped)
#   --out DIR    where the certificates, logs and run folder go (default: a temporary folder)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

link="" seconds=600 bin=target/release/garla config=configs/switch-eased.toml out=""
while [[ $# -gt 0 ]]; do
  case $1 in
    --link) link=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --config) config=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "link-soak.sh: unknown argument $1 (see the header of $0)" >&2; exit 1 ;;
  esac
done
case $link in tls | quic | tcp) ;; *) echo "link-soak.sh: --link tls, quic or tcp" >&2; exit 1 ;; esac
[[ -x $bin ]] || { echo "link-soak.sh: $bin not found: build it (cargo build --release) or give --bin" >&2; exit 1; }
out=${out:-$(mktemp -d)}
mkdir -p "$out"
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

security=()
if [[ $link != tcp ]]; then
  "$bin" certs --out "$out/certs" --learner 127.0.0.1 --force >/dev/null
  # The folder's tables without [scrape] (this script reads /metrics on loopback in plain
  # HTTP), with the link asked for.
  c=$out/certs
  cat >"$out/transport.toml" <<EOF
[transport]
root_ca = "$c/ca.pem"
password_dictionary = "$c/passwords.txt"
link = "$link"

[transport.learner]
certificate = "$c/learner.pem"
key = "$c/learner-key.pem"
password_file = "$c/learner.password"

[transport.actor]
certificate = "$c/actor.pem"
key = "$c/actor-key.pem"
password_file = "$c/actor.password"
EOF
  security=(--transport "$out/transport.toml")
fi

port=$(free_port)
metrics=()
for i in 0 1 2; do metrics+=("127.0.0.1:$(free_port)"); done
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT
"$bin" learner --config "$config" --listen "tcp/127.0.0.1:$port" --metrics "${metrics[0]}" \
  --run-dir "$out/run" --episodes 0 "${security[@]}" >"$out/learner.log" 2>&1 &
pids+=($!)
until curl -sf "http://${metrics[0]}/metrics" >/dev/null; do
  kill -0 "${pids[0]}" 2>/dev/null || { echo "the learner exited; see $out/learner.log" >&2; exit 1; }
  sleep 1
done
for i in 1 2; do
  "$bin" actor --config "$config" --connect "tcp/127.0.0.1:$port" --actors 1 \
    --metrics "${metrics[$i]}" --seed "$((1000 * i))" --name "soak-$i" "${security[@]}" \
    >"$out/actor-$i.log" 2>&1 &
  pids+=($!)
done
echo "link-soak.sh: $link run in $out for $seconds s"
sleep "$seconds"

total() { # METRICS_ADDR NAME: the sum of NAME over its labels
  curl -sf "http://$1/metrics" | awk -v n="$2" '$1 == n || index($1, n "{") == 1 { s += $NF } END { print s + 0 }'
}
printf '%-8s %-10s %8s %8s %10s\n' link process opened closed episodes
for i in 0 1 2; do
  name=$([[ $i = 0 ]] && echo learner || echo "actor-$i")
  printf '%-8s %-10s %8s %8s %10s\n' "$link" "$name" \
    "$(total "${metrics[$i]}" garla_transports_opened_total)" \
    "$(total "${metrics[$i]}" garla_transports_closed_total)" \
    "$(total "${metrics[$i]}" garla_episodes_total)"
done
"$bin" stop --config "$config" --connect "tcp/127.0.0.1:$port" "${security[@]}" >/dev/null 2>&1 || true
