#!/usr/bin/env bash
# Starts (or stops) a distributed garla run on several machines over ssh.
#
# Usage:
#   cluster/launch.sh [start] --hostfile FILE --config C [--repo DIR] [--port 7447]
#                     [--metrics-port 9100] [--run-dir DIR] [--learner-addr ADDR]
#                     [--certs DIR | --insecure] [--wait SECONDS] [--dry-run]
#   cluster/launch.sh stop --hostfile FILE --config C [--port 7447] [--learner-addr ADDR]
#                     [--certs DIR | --insecure] [--dry-run]
#
#   --hostfile FILE      the machines (format below)
#   --config C           garla config; every process of the run must use the same file.
#                        A relative path is taken from the checkout root, on this machine
#                        and on every remote one.
#   --repo DIR           path of the checkout on the remote machines (default: the path of
#                        this checkout on this machine)
#   --port P             zenoh port the learner listens on: UDP for the default secured QUIC
#                        link, TCP with --insecure or `link = "tls"` (default 7447)
#   --metrics-port M     the learner's /metrics port; the actor process of actor line i
#                        (0-based, in hostfile order) uses M+1+i (default 9100)
#   --run-dir DIR        the learner's run folder (default: garla's runs/<run id>-<timestamp>);
#                        relative to the checkout on the learner's machine
#   --learner-addr ADDR  address the actors (and this machine) use to reach the learner
#                        (default: the learner's host from the hostfile, without any user@)
#   --certs DIR          the run's certificates, as `garla certs --out DIR` makes them
#                        (default: certs/LEARNER_ADDR): made here first if DIR/transport.toml
#                        is missing, then each machine is sent its role's files (the learner
#                        its own and passwords.txt, the actors theirs, both ca.pem and
#                        transport.toml) into REPO/DIR, and every process is started with
#                        --transport DIR/transport.toml. Relative to the checkout root.
#   --insecure           plain TCP and plain-HTTP /metrics, no certificates: for a network
#                        only you use (every process is given --insecure --insecure-metrics)
#   --wait S             seconds to wait for the learner to answer (default 60): its /metrics
#                        TCP port, which it opens once its zenoh session listens, whatever
#                        the link
#   --dry-run            print the commands, run nothing (no ssh, no port check)
#
# Hostfile: one line per machine process.
#   learner HOST        exactly once: the machine that runs `garla learner`
#   actor HOST [N]      a `garla actor` process with N rollout actors (default 2);
#                       any number of lines, the same HOST may appear more than once
#   `#` starts a comment (whole line or trailing); blank lines are ignored.
#   HOST is an ssh destination, optionally `user@host`; letters, digits, `.`, `_`, `-` only,
#   starting with a letter or digit.
#   The host part (after `@`) must resolve to the machine from every actor machine, or use
#   --learner-addr for the learner.
# Example:
#   learner gpu01
#   actor   cpu01 8
#   actor   alice@cpu02      # 2 rollout actors
#
# Secured by default: TLS with mutual authentication, logins and access control for zenoh,
# HTTPS with a login for /metrics (cluster/README.md, "On a shared network"). A config with
# its own TLS table ([transport] root_ca) is used as it is, its files already on every
# machine; otherwise --certs (or its default) secures the run. Every garla process turns the
# tcp/ endpoints below into quic/ ones (UDP; or tls/ with the table's `link = "tls"`).
#
# Each remote process runs as
#   ssh HOST "cd REPO && nohup target/release/garla ... > logs/ROLE-HOST[-i].log 2>&1 &"
# and leaves its pid in logs/ROLE-HOST[-i].pid next to the log. The remote login shell must
# be POSIX-compatible (sh, bash, dash, zsh). The checkout must be built there
# (`bash scripts/setup.sh && cargo build --release`).
set -euo pipefail

prog=launch.sh
local_repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

die() {
  echo "$prog: error: $*" >&2
  exit 1
}

usage() {
  sed -n '2,/^set -euo pipefail$/p' "${BASH_SOURCE[0]}" | sed '$d' | sed 's/^# \{0,1\}//'
}

# Quotes one word for a POSIX shell: unchanged when it is made of safe characters only,
# otherwise in single quotes (with each ' written as '\'').
shq() {
  local s=$1
  if [[ -n $s && $s =~ ^[A-Za-z0-9_./:=@%+,-]+$ ]]; then
    printf '%s' "$s"
  else
    printf "'%s'" "${s//\'/\'\\\'\'}"
  fi
}

# Joins its arguments into one shell-quoted command line.
shjoin() {
  local out="" w
  for w in "$@"; do
    out+="${out:+ }$(shq "$w")"
  done
  printf '%s' "$out"
}

is_uint() { [[ $1 =~ ^[0-9]+$ ]]; }

# ---------------------------------------------------------------- arguments
action=start
if [[ $# -gt 0 ]]; then
  case $1 in
    start | stop) action=$1; shift ;;
  esac
fi

hostfile="" config="" repo="" port=7447 metrics_port=9100 run_dir="" learner_addr=""
wait_s=60 dry_run=0 certs="" insecure=0
need_value() { [[ $# -ge 2 && -n $2 ]] || die "option $1 needs a value"; }
while [[ $# -gt 0 ]]; do
  case $1 in
    --hostfile) need_value "$@"; hostfile=$2; shift 2 ;;
    --config) need_value "$@"; config=$2; shift 2 ;;
    --repo) need_value "$@"; repo=$2; shift 2 ;;
    --port) need_value "$@"; port=$2; shift 2 ;;
    --metrics-port) need_value "$@"; metrics_port=$2; shift 2 ;;
    --run-dir) need_value "$@"; run_dir=$2; shift 2 ;;
    --learner-addr) need_value "$@"; learner_addr=$2; shift 2 ;;
    --wait) need_value "$@"; wait_s=$2; shift 2 ;;
    --certs) need_value "$@"; certs=$2; shift 2 ;;
    --insecure) insecure=1; shift ;;
    --dry-run) dry_run=1; shift ;;
    -h | --help) usage; exit 0 ;;
    *) die "unknown argument: $1 (see $prog --help)" ;;
  esac
done

[[ -n $hostfile ]] || die "--hostfile FILE is required (see $prog --help)"
[[ -n $config ]] || die "--config C is required (see $prog --help)"
[[ -e $hostfile ]] || die "hostfile not found: $hostfile"
[[ -f $hostfile && -r $hostfile ]] || die "hostfile is not a readable file: $hostfile"
valid_port() { is_uint "$1" && ((10#$1 >= 1 && 10#$1 <= 65535)); }
valid_port "$port" || die "--port must be 1..65535, got: $port"
valid_port "$metrics_port" || die "--metrics-port must be 1..65535, got: $metrics_port"
if ! is_uint "$wait_s" || ((10#$wait_s < 1)); then
  die "--wait must be a positive number of seconds, got: $wait_s"
fi
port=$((10#$port)) metrics_port=$((10#$metrics_port)) wait_s=$((10#$wait_s))
repo=${repo:-$local_repo}
if [[ $config = /* ]]; then local_config=$config; else local_config=$local_repo/$config; fi
[[ -f $local_config ]] ||
  die "config not found: $config (looked for $local_config; relative paths are taken from the checkout root)"
[[ -z $certs || $insecure -eq 0 ]] || die "--certs and --insecure contradict each other: give one"
# config_has TABLE LINE_REGEX: whether a line of the config's [TABLE] matches (a plain
# reading of TOML: enough for the tables `garla certs` writes).
config_has() {
  awk -v table="$1" -v line="$2" '
    /^[[:space:]]*\[/ { t = ($0 ~ ("^[[:space:]]*\\[" table "\\][[:space:]]*(#.*)?$")) }
    t && $0 ~ ("^[[:space:]]*" line) { found = 1 }
    END { exit !found }' "$local_config"
}
config_tls=0
config_has transport 'root_ca[[:space:]]*=' && config_tls=1
if ((config_tls && !insecure)) && [[ -z $certs ]] &&
  ! { config_has scrape 'tls[[:space:]]*=[[:space:]]*true' && config_has scrape 'basic_auth_users[[:space:]]*='; }; then
  die "$config secures zenoh ([transport] root_ca) but not /metrics, which every process serves on 0.0.0.0: add the [scrape] table of its garla certs folder's transport.toml (tls = true, basic_auth_users), or give --certs DIR"
fi

# ---------------------------------------------------------------- hostfile
# Host names start with a letter or digit (so ssh never takes one for an option).
host_re='^([A-Za-z0-9_][A-Za-z0-9._-]*@)?[A-Za-z0-9][A-Za-z0-9._-]*$'
addr_re='^[A-Za-z0-9][A-Za-z0-9._-]*$'
if [[ -n $learner_addr && ! $learner_addr =~ $addr_re ]]; then
  die "--learner-addr must be a host name or IPv4 address, got: $learner_addr"
fi
learner_host="" learner_line=0
actor_hosts=() actor_counts=()
lineno=0
while IFS= read -r raw || [[ -n $raw ]]; do
  lineno=$((lineno + 1))
  line=${raw%%#*}
  line=${line//$'\r'/}
  read -r -a fields <<<"$line" || true
  [[ ${#fields[@]} -eq 0 ]] && continue
  where="$hostfile:$lineno"
  case ${fields[0]} in
    learner)
      [[ ${#fields[@]} -eq 2 ]] || die "$where: malformed line (expected 'learner HOST'): $raw"
      [[ ${fields[1]} =~ $host_re ]] || die "$where: malformed host '${fields[1]}' (letters, digits, . _ -, starting with a letter or digit; optionally user@ in front)"
      [[ -z $learner_host ]] ||
        die "$where: a second learner line (the first is line $learner_line); exactly one learner is allowed"
      learner_host=${fields[1]} learner_line=$lineno
      ;;
    actor)
      [[ ${#fields[@]} -eq 2 || ${#fields[@]} -eq 3 ]] ||
        die "$where: malformed line (expected 'actor HOST [N]'): $raw"
      [[ ${fields[1]} =~ $host_re ]] || die "$where: malformed host '${fields[1]}' (letters, digits, . _ -, starting with a letter or digit; optionally user@ in front)"
      n=${fields[2]:-2}
      if ! is_uint "$n" || ((10#$n < 1)); then
        die "$where: N must be a positive integer, got '$n': $raw"
      fi
      actor_hosts+=("${fields[1]}")
      actor_counts+=("$((10#$n))")
      ;;
    *)
      die "$where: malformed line (expected 'learner HOST' or 'actor HOST [N]'): $raw"
      ;;
  esac
done <"$hostfile"

[[ -n $learner_host ]] || die "$hostfile: no 'learner HOST' line"
learner_addr=${learner_addr:-${learner_host#*@}}
connect="tcp/$learner_addr:$port"
((metrics_port + ${#actor_hosts[@]} <= 65535)) || die "--metrics-port $metrics_port leaves no room for ${#actor_hosts[@]} actor ports"

# How every garla process is secured: the config's own table, a --certs folder, or nothing.
security_args=() scheme=https
if ((insecure)); then
  security_args=(--insecure --insecure-metrics) scheme=http
elif [[ -n $certs ]] || ((!config_tls)); then
  certs=${certs:-certs/$learner_addr}
  [[ $certs =~ ^[A-Za-z0-9_./-]+$ && $certs != -* ]] ||
    die "--certs must be a path of letters, digits, . _ / - (got: $certs)"
  security_args=(--transport "$certs/transport.toml")
fi
if [[ $certs = /* ]]; then local_certs=$certs; else local_certs=$local_repo/$certs; fi

ssh_cmd=(ssh -n -o BatchMode=yes)
bin=target/release/garla

# Runs (or, with --dry-run, prints) one ssh command: ssh HOST REMOTE_COMMAND.
run_ssh() {
  local host=$1 remote=$2
  if ((dry_run)); then
    printf '%s %s\n' "$(shjoin "${ssh_cmd[@]}" "$host")" "$(shq "$remote")"
  else
    "${ssh_cmd[@]}" "$host" "$remote"
  fi
}

# The remote command that starts one garla process in the background; $1 = log/pid file stem.
remote_start() {
  local stem=$1
  shift
  # shellcheck disable=SC2016 # $! is for the remote shell
  printf 'cd %s && test -x %s && mkdir -p logs && { nohup %s > %s 2>&1 < /dev/null & echo $! > %s; }' \
    "$(shq "$repo")" "$bin" "$(shjoin "$bin" "$@")" "$(shq "logs/$stem.log")" "$(shq "logs/$stem.pid")"
}

# The files of a `garla certs` folder each role's machine needs.
learner_files=(ca.pem learner.pem learner-key.pem learner.password passwords.txt transport.toml)
actor_files=(ca.pem actor.pem actor-key.pem actor.password transport.toml)

# Makes the --certs folder here with `garla certs` unless it holds a set already.
make_certs() {
  local make=("$bin" certs --out "$certs" --learner "$learner_addr")
  if ((dry_run)); then
    [[ -f $local_certs/transport.toml ]] || printf 'cd %s && %s\n' "$(shq "$local_repo")" "$(shjoin "${make[@]}")"
    return 0
  fi
  [[ -f $local_certs/transport.toml ]] && return 0
  [[ -x $local_repo/$bin ]] ||
    die "$local_repo/$bin not found: build it here first (cargo build --release) to make the certificates in $certs, or give --certs DIR with a set made elsewhere"
  echo "$prog: making the run's certificates in $certs (garla certs)"
  (cd "$local_repo" && "${make[@]}" >/dev/null) || die "garla certs failed; see its message above"
}

# Sends the files of role $2 from the --certs folder to machine $1, into REPO/CERTS (private,
# written whole: a machine that shares this folder gets the same files back).
send_certs() {
  local host=$1 role=$2 files archive
  if [[ $role = learner ]]; then files=("${learner_files[@]}"); else files=("${actor_files[@]}"); fi
  local remote
  remote=$(printf 'cd %s && mkdir -p %s && chmod 700 %s && tar -C %s -xf -' "$(shq "$repo")" \
    "$(shq "$certs")" "$(shq "$certs")" "$(shq "$certs")")
  if ((dry_run)); then
    printf 'tar -C %s -cf - %s | %s %s\n' "$(shq "$local_certs")" "$(shjoin "${files[@]}")" \
      "$(shjoin ssh -o BatchMode=yes "$host")" "$(shq "$remote")"
    return 0
  fi
  local f
  for f in "${files[@]}"; do
    [[ -f $local_certs/$f ]] || die "$local_certs/$f is missing: make the folder again with garla certs --out $certs --force"
  done
  archive=$(mktemp)
  tar -C "$local_certs" -cf "$archive" "${files[@]}" || { rm -f "$archive"; die "cannot pack $local_certs"; }
  if ! ssh -o BatchMode=yes "$host" "$remote" <"$archive"; then
    rm -f "$archive"
    die "could not send the $role's certificates to $host (ssh failed)"
  fi
  rm -f "$archive"
}

port_open() {
  local host=$1 p=$2
  if command -v nc >/dev/null 2>&1; then
    nc -z -w 2 "$host" "$p" >/dev/null 2>&1
  elif command -v timeout >/dev/null 2>&1; then
    # shellcheck disable=SC2016 # $0 and $1 belong to the inner bash
    timeout 3 bash -c 'exec 3<>"/dev/tcp/$0/$1"' "$host" "$p" 2>/dev/null
  else
    # shellcheck disable=SC2016 # $0 and $1 belong to the inner bash
    bash -c 'exec 3<>"/dev/tcp/$0/$1"' "$host" "$p" 2>/dev/null
  fi
}

# ---------------------------------------------------------------- stop
if [[ $action = stop ]]; then
  stop=("$bin" stop --config "$config" --connect "$connect" "${security_args[@]}")
  if ((dry_run)); then
    echo "# dry run: nothing is executed"
    printf 'cd %s && %s\n' "$(shq "$local_repo")" "$(shjoin "${stop[@]}")"
    exit 0
  fi
  [[ -x $local_repo/$bin ]] || die "$local_repo/$bin not found; build it here first (cargo build --release)"
  echo "$prog: sending stop to the run of $config via $connect"
  (cd "$local_repo" && "${stop[@]}") || die "garla stop failed (is the learner reachable at $connect?)"
  echo "$prog: stop sent; every process of the run ends within a few seconds"
  exit 0
fi

# ---------------------------------------------------------------- start
learner_name=${learner_host#*@}
learner_args=(learner --config "$config" --listen "tcp/0.0.0.0:$port" --metrics "0.0.0.0:$metrics_port"
  "${security_args[@]}")
[[ -n $run_dir ]] && learner_args+=(--run-dir "$run_dir")

((dry_run)) && echo "# dry run: nothing is executed"
if [[ -n $certs ]]; then
  echo "# certificates in $certs, each machine sent its role's files"
  make_certs
  send_certs "$learner_host" learner
  for host in $(printf '%s\n' "${actor_hosts[@]}" | sort -u); do
    send_certs "$host" actor
  done
fi
echo "# learner on $learner_host"
run_ssh "$learner_host" "$(remote_start "learner-$learner_name" "${learner_args[@]}")" ||
  die "could not start the learner on $learner_host (ssh failed, or $repo/$bin is missing there)"

if ((dry_run)); then
  echo "# wait until the learner's /metrics at $learner_addr:$metrics_port answers (at most $wait_s s)"
else
  # The learner serves /metrics (TCP) once its zenoh session listens: a QUIC listener is UDP
  # and answers no TCP probe, so /metrics is what says it is up, whatever the link.
  echo "$prog: waiting for the learner's /metrics at $learner_addr:$metrics_port (at most $wait_s s)"
  deadline=$((SECONDS + wait_s))
  until port_open "$learner_addr" "$metrics_port"; do
    if ((SECONDS >= deadline)); then
      die "the learner's /metrics port $learner_addr:$metrics_port did not answer within $wait_s s; see its log: ssh $learner_host tail -n 50 $(shq "$repo/logs/learner-$learner_name.log")"
    fi
    sleep 1
  done
fi

for i in "${!actor_hosts[@]}"; do
  host=${actor_hosts[$i]}
  name=${host#*@}-$i
  # A distinct seed per process, 1000 apart, so that per-actor seeds derived from it
  # (e.g. seed + k for the k-th rollout actor) do not collide between processes.
  actor_args=(actor --config "$config" --connect "$connect" --actors "${actor_counts[$i]}"
    --metrics "0.0.0.0:$((metrics_port + 1 + i))" --seed "$((1000 * (i + 1)))" --name "$name"
    "${security_args[@]}")
  echo "# actor process $i on $host (${actor_counts[$i]} rollout actors)"
  run_ssh "$host" "$(remote_start "actor-$name" "${actor_args[@]}")" ||
    die "could not start actor process $i on $host (ssh failed, or $repo/$bin is missing there); the processes started so far keep running: stop them with $prog stop"
done

# ---------------------------------------------------------------- summary
total=0
for n in "${actor_counts[@]}"; do total=$((total + n)); done
echo "#"
echo "# ${#actor_hosts[@]} actor processes, $total rollout actors, learner at $connect"
echo "# logs (on each machine, under $repo):"
echo "#   $learner_host: logs/learner-$learner_name.log"
for i in "${!actor_hosts[@]}"; do
  echo "#   ${actor_hosts[$i]}: logs/actor-${actor_hosts[$i]#*@}-$i.log"
done
echo "# metrics:"
echo "#   $scheme://$learner_addr:$metrics_port/metrics   (learner: the whole run)"
for i in "${!actor_hosts[@]}"; do
  echo "#   $scheme://${actor_hosts[$i]#*@}:$((metrics_port + 1 + i))/metrics   (actor process $i)"
done
[[ -n $certs ]] && echo "# Prometheus: merge $certs/prometheus-tls.yml into its job (login in $certs/scrape.password)"
stop_line=("$0" stop --hostfile "$hostfile" --config "$config" --port "$port")
if ((insecure)); then stop_line+=(--insecure); elif [[ -n $certs ]]; then stop_line+=(--certs "$certs"); fi
[[ -n ${learner_addr} && $learner_addr != "${learner_host#*@}" ]] && stop_line+=(--learner-addr "$learner_addr")
echo "# stop: $(shjoin "${stop_line[@]}")"
