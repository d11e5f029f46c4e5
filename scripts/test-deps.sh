#!/usr/bin/env bash
# Installs the servers the cross-process tests start for real, from Debian's packages:
# Prometheus (tests/prometheus.rs scrapes an experiment's runs through it) and OpenSSH's
# server and client (tests/ssh_hosts.rs places runs on two loopback sshd "hosts"), and
# Slurm with munge (tests/slurm.rs starts a one-node Slurm with cluster/slurm-local.sh).
# Idempotent: packages already installed are left alone. Needs root (or sudo) and apt.
set -euo pipefail

need=()
command -v prometheus >/dev/null || need+=(prometheus)
[[ -x /usr/sbin/sshd ]] || need+=(openssh-server)
command -v ssh >/dev/null || need+=(openssh-client)
command -v ssh-keygen >/dev/null || need+=(openssh-client)
[[ -x /usr/sbin/slurmctld && -x /usr/sbin/slurmd ]] || need+=(slurm-wlm)
[[ -x /usr/sbin/munged ]] || need+=(munge)

if ((${#need[@]} == 0)); then
  echo "test-deps: prometheus, openssh, slurm and munge already installed"
  exit 0
fi
sudo=""
if [[ $(id -u) != 0 ]]; then
  command -v sudo >/dev/null || { echo "test-deps: installing ${need[*]} needs root or sudo" >&2; exit 1; }
  sudo=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends $(printf '%s\n' "${need[@]}" | sort -u) >/dev/null
# The packages enable system services; the tests start their own servers on free ports.
$sudo service prometheus stop >/dev/null 2>&1 || true
$sudo service ssh stop >/dev/null 2>&1 || true
$sudo service slurmctld stop >/dev/null 2>&1 || true
$sudo service slurmd stop >/dev/null 2>&1 || true
echo "test-deps: installed ${need[*]}"
