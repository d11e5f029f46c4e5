#!/usr/bin/env bash
# Self-check of cluster/launch.sh: hostfile parsing, the printed commands of --dry-run, the
# error messages, and (when python3 is present) one real start through a fake ssh and a fake
# garla binary on this machine. Needs neither ssh nor a built garla. Exits non-zero on failure.
#   bash cluster/test-launch.sh
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
launch=$here/launch.sh
repo_root=$(cd "$here/.." && pwd)
config=configs/door.toml # any config present in the checkout; it is only checked for existence

tmp=$(mktemp -d)
started_pids=()
cleanup() {
  local p
  for p in "${started_pids[@]}"; do kill "$p" 2>/dev/null || true; done
  rm -rf "$tmp"
}
trap cleanup EXIT

failures=0 checks=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}

# A PATH whose `ssh` records that it was called, and fails: a dry run must never call it.
mkdir -p "$tmp/nossh"
cat >"$tmp/nossh/ssh" <<EOF
#!/bin/sh
touch "$tmp/ssh-was-called"
exit 99
EOF
chmod +x "$tmp/nossh/ssh"

out="" rc=0
# run ARGS...: runs launch.sh with the no-ssh PATH; sets $out (stdout+stderr) and $rc.
run() {
  rc=0
  out=$(PATH="$tmp/nossh:$PATH" bash "$launch" "$@" 2>&1) || rc=$?
}
expect_ok() {
  checks=$((checks + 1))
  [[ $rc -eq 0 ]] || fail "$1: exit $rc, expected 0; output:"$'\n'"$out"
}
expect_err() { # NAME SUBSTRING
  checks=$((checks + 1))
  if [[ $rc -eq 0 ]]; then
    fail "$1: exit 0, expected an error; output:"$'\n'"$out"
  elif [[ $out != *"$2"* ]]; then
    fail "$1: error message lacks '$2'; got: $out"
  fi
}
expect_line() { # NAME EXACT_LINE
  checks=$((checks + 1))
  grep -qxF -- "$2" <<<"$out" || fail "$1: missing line:"$'\n'"  $2"$'\n'"output:"$'\n'"$out"
}
expect_text() { # NAME SUBSTRING
  checks=$((checks + 1))
  [[ $out == *"$2"* ]] || fail "$1: output lacks '$2'; output:"$'\n'"$out"
}
expect_no_text() { # NAME SUBSTRING
  checks=$((checks + 1))
  [[ $out != *"$2"* ]] || fail "$1: output should not contain '$2'; output:"$'\n'"$out"
}
hostfile() { # NAME CONTENT -> path
  printf '%s' "$2" >"$tmp/$1"
  printf '%s' "$tmp/$1"
}

# ------------------------------------------------------------ a good hostfile
good=$(hostfile good '# a comment line

learner node1
   # indented comment
actor node2
actor   alice@node3 4   # trailing comment
')
ssh_prefix='ssh -n -o BatchMode=yes'

# Secured by default: certificates made here (certs/LEARNER_ADDR), each machine sent its
# role's files, every process given --transport.
run --hostfile "$good" --config "$config" --repo /srv/garla --dry-run
expect_ok "dry run"
secured="--transport certs/node1/transport.toml"
expect_line "learner command" \
  "$ssh_prefix node1 'cd /srv/garla && test -x target/release/garla && mkdir -p logs && { nohup target/release/garla learner --config configs/door.toml --listen tcp/0.0.0.0:7447 --metrics 0.0.0.0:9100 $secured > logs/learner-node1.log 2>&1 < /dev/null & echo \$! > logs/learner-node1.pid; }'"
expect_line "first actor (default N=2)" \
  "$ssh_prefix node2 'cd /srv/garla && test -x target/release/garla && mkdir -p logs && { nohup target/release/garla actor --config configs/door.toml --connect tcp/node1:7447 --actors 2 --metrics 0.0.0.0:9101 --seed 1000 --name node2-0 $secured > logs/actor-node2-0.log 2>&1 < /dev/null & echo \$! > logs/actor-node2-0.pid; }'"
expect_line "second actor (user@host, N=4)" \
  "$ssh_prefix alice@node3 'cd /srv/garla && test -x target/release/garla && mkdir -p logs && { nohup target/release/garla actor --config configs/door.toml --connect tcp/node1:7447 --actors 4 --metrics 0.0.0.0:9102 --seed 2000 --name node3-1 $secured > logs/actor-node3-1.log 2>&1 < /dev/null & echo \$! > logs/actor-node3-1.pid; }'"
if [[ ! -e $repo_root/certs/node1/transport.toml ]]; then
  expect_line "certificates made here" \
    "cd $repo_root && target/release/garla certs --out certs/node1 --learner node1"
fi
expect_line "the learner is sent its files" \
  "tar -C $repo_root/certs/node1 -cf - ca.pem learner.pem learner-key.pem learner.password passwords.txt transport.toml | ssh -o BatchMode=yes node1 'cd /srv/garla && mkdir -p certs/node1 && chmod 700 certs/node1 && tar -C certs/node1 -xf -'"
expect_line "an actor is sent its files, not the learner's" \
  "tar -C $repo_root/certs/node1 -cf - ca.pem actor.pem actor-key.pem actor.password transport.toml | ssh -o BatchMode=yes node2 'cd /srv/garla && mkdir -p certs/node1 && chmod 700 certs/node1 && tar -C certs/node1 -xf -'"
checks=$((checks + 1))
[[ $(grep -c '^tar ' <<<"$out") -eq 3 ]] || fail "dry run: expected one copy per machine (3)"
expect_no_text "actors connect to the learner only" "--connect tcp/node3:"
expect_no_text "nothing insecure by default" "--insecure"
expect_line "wait step" "# wait until the learner's /metrics at node1:9100 answers (at most 60 s)"
expect_line "learner metrics" "#   https://node1:9100/metrics   (learner: the whole run)"
expect_line "actor metrics" "#   https://node3:9102/metrics   (actor process 1)"
expect_line "totals" "# 2 actor processes, 6 rollout actors, learner at tcp/node1:7447"
checks=$((checks + 1))
[[ $(grep -c '^ssh ' <<<"$out") -eq 3 ]] || fail "dry run: expected exactly 3 ssh commands"
checks=$((checks + 1))
[[ ! -e $tmp/ssh-was-called ]] || fail "dry run called ssh"
# every copy's remote part is valid POSIX sh
while IFS= read -r line; do
  checks=$((checks + 1))
  remote=${line#* | }
  eval "set -- $remote"
  sh -n -c "${!#}" || fail "copy command is not valid sh: ${!#}"
done < <(grep '^tar ' <<<"$out")

# --insecure: plain text everywhere, no certificates, said in every command
run --hostfile "$good" --config "$config" --repo /srv/garla --insecure --dry-run
expect_ok "insecure dry run"
expect_text "insecure learner" "--metrics 0.0.0.0:9100 --insecure --insecure-metrics > logs/learner-node1.log"
expect_text "insecure actor" "--name node2-0 --insecure --insecure-metrics > logs/actor-node2-0.log"
expect_no_text "insecure: no certificates" "certs"
expect_line "insecure: plain metrics" "#   http://node1:9100/metrics   (learner: the whole run)"

# A config with its own TLS table is used as it is; one without [scrape] HTTPS is refused
printf '[transport]\nroot_ca = "c/ca.pem"\n' >"$tmp/tls-only.toml"
run --hostfile "$good" --config "$tmp/tls-only.toml" --dry-run
expect_err "config TLS without scrape" "secures zenoh ([transport] root_ca) but not /metrics"
printf '[transport]\nroot_ca = "c/ca.pem"\n\n[scrape] # comment\ntls = true\nbasic_auth_users = { p = "x" }\n' >"$tmp/tls.toml"
run --hostfile "$good" --config "$tmp/tls.toml" --repo /srv/garla --dry-run
expect_ok "config TLS"
expect_no_text "config TLS: no --transport, no copies" "certs"
expect_text "config TLS: nothing insecure" "--metrics 0.0.0.0:9100 > logs/learner-node1.log"

run --hostfile "$good" --config "$config" --certs lab/certs --insecure --dry-run
expect_err "certs and insecure" "--certs and --insecure contradict each other"
run --hostfile "$good" --config "$config" --certs 'a b' --dry-run
expect_err "bad certs path" "--certs must be a path"

# every printed ssh command is one ssh invocation whose remote part is valid POSIX sh
while IFS= read -r line; do
  checks=$((checks + 1))
  eval "set -- $line"
  [[ $# -eq 6 && $1 == ssh ]] || fail "ssh line does not split into 6 words: $line"
  sh -n -c "${!#}" || fail "remote command is not valid sh: ${!#}"
done < <(grep '^ssh ' <<<"$out")

# options pass through; a checkout path with a space and a quote is quoted for the remote shell
run --hostfile "$good" --config "$config" --repo "/srv/my garla's" --port 7500 \
  --metrics-port 9200 --run-dir runs/door-a --learner-addr 10.0.0.1 --dry-run
expect_ok "dry run with options"
expect_text "quoted repo" "ssh -n -o BatchMode=yes node1 'cd '\\''/srv/my garla'\\''\\'\\'''\\''s'\\'' && "
expect_text "learner options" "--listen tcp/0.0.0.0:7500 --metrics 0.0.0.0:9200 --transport certs/10.0.0.1/transport.toml --run-dir runs/door-a > logs/learner-node1.log"
expect_text "learner address" "--connect tcp/10.0.0.1:7500 --actors 2 --metrics 0.0.0.0:9201"
expect_text "last actor port" "--metrics 0.0.0.0:9202"
while IFS= read -r line; do
  checks=$((checks + 1))
  eval "set -- $line"
  remote=${!#}
  [[ $remote == "cd '/srv/my garla'\\''s' && "* ]] || fail "remote command mangles the repo path: $remote"
  sh -n -c "$remote" || fail "remote command is not valid sh: $remote"
done < <(grep '^ssh ' <<<"$out")

# stop
run stop --hostfile "$good" --config "$config" --dry-run
expect_ok "stop dry run"
expect_line "stop command" "cd $repo_root && target/release/garla stop --config configs/door.toml --connect tcp/node1:7447 --transport certs/node1/transport.toml"
expect_no_text "stop starts nothing" "nohup"
run stop --hostfile "$good" --config "$config" --insecure --dry-run
expect_line "insecure stop" "cd $repo_root && target/release/garla stop --config configs/door.toml --connect tcp/node1:7447 --insecure --insecure-metrics"

# a learner-only hostfile is fine (actors can be added later by hand)
run --hostfile "$(hostfile only-learner 'learner solo')" --config "$config" --dry-run
expect_ok "learner only"
expect_text "learner only: no actor processes" "# 0 actor processes, 0 rollout actors"

# CRLF line ends and a missing final newline
run --hostfile "$(hostfile crlf $'learner n1\r\nactor n2 3\r\nactor n3')" --config "$config" --dry-run
expect_ok "CRLF hostfile"
expect_text "CRLF: N read" "--actors 3 --metrics 0.0.0.0:9101"
expect_text "no final newline" "--name n3-1"

# ------------------------------------------------------------ errors
run --hostfile "$tmp/does-not-exist" --config "$config" --dry-run
expect_err "missing hostfile" "hostfile not found: $tmp/does-not-exist"

run --config "$config" --dry-run
expect_err "no --hostfile" "--hostfile FILE is required"

run --hostfile "$good" --dry-run
expect_err "no --config" "--config C is required"

run --hostfile "$good" --config configs/nope.toml --dry-run
expect_err "missing config" "config not found: configs/nope.toml"

run --hostfile "$good" --config "$config" --bogus --dry-run
expect_err "unknown option" "unknown argument: --bogus"

run --hostfile "$good" --config "$config" --port 70000 --dry-run
expect_err "bad port" "--port must be 1..65535, got: 70000"

run --hostfile "$good" --config "$config" --port
expect_err "option without value" "option --port needs a value"

run --hostfile "$(hostfile no-learner $'# only actors\nactor a1\nactor a2 3\n')" --config "$config" --dry-run
expect_err "no learner" "no 'learner HOST' line"

run --hostfile "$(hostfile two-learners $'learner l1\nactor a1\n\nlearner l2\n')" --config "$config" --dry-run
expect_err "two learners" "two-learners:4: a second learner line (the first is line 1)"

run --hostfile "$(hostfile bad-role $'learner l1\nworker w1\n')" --config "$config" --dry-run
expect_err "unknown role" "bad-role:2: malformed line"

run --hostfile "$(hostfile actor-no-host $'learner l1\n# c\nactor\n')" --config "$config" --dry-run
expect_err "actor without host" "actor-no-host:3: malformed line (expected 'actor HOST [N]')"

run --hostfile "$(hostfile learner-extra $'learner l1 4\n')" --config "$config" --dry-run
expect_err "learner with N" "learner-extra:1: malformed line (expected 'learner HOST')"

run --hostfile "$(hostfile actor-extra $'learner l1\nactor a1 2 3\n')" --config "$config" --dry-run
expect_err "actor with 3 values" "actor-extra:2: malformed line (expected 'actor HOST [N]')"

run --hostfile "$(hostfile bad-n $'learner l1\nactor a1 two\n')" --config "$config" --dry-run
expect_err "non-numeric N" "bad-n:2: N must be a positive integer, got 'two'"

run --hostfile "$(hostfile zero-n $'learner l1\n\nactor a1 0\n')" --config "$config" --dry-run
expect_err "N = 0" "zero-n:3: N must be a positive integer, got '0'"

run --hostfile "$(hostfile bad-host $'learner l1\nactor a1;reboot\n')" --config "$config" --dry-run
expect_err "host with a shell character" "bad-host:2: malformed host 'a1;reboot'"

run --hostfile "$(hostfile dash-host $'learner -oProxyCommand=x\n')" --config "$config" --dry-run
expect_err "host that looks like an ssh option" "dash-host:1: malformed host '-oProxyCommand=x'"

run --hostfile "$good" --config "$config" --learner-addr 'a b' --dry-run
expect_err "bad --learner-addr" "--learner-addr must be a host name or IPv4 address, got: a b"

checks=$((checks + 1))
[[ ! -e $tmp/ssh-was-called ]] || fail "a dry run called ssh"

# ------------------------------------------------------------ a real start, on this machine
# Fake ssh: runs the remote command with sh in place. Fake garla: `learner` listens on the
# --listen port, `actor` sleeps; both are killed by pid at the end of this script.
if command -v python3 >/dev/null 2>&1; then
  mkdir -p "$tmp/fakessh" "$tmp/remote/target/release"
  cat >"$tmp/fakessh/ssh" <<'EOF'
#!/bin/sh
# ssh [-n] [-o OPT]... HOST COMMAND
while [ $# -gt 2 ]; do shift; done
exec sh -c "$2"
EOF
  cat >"$tmp/remote/target/release/garla" <<'EOF'
#!/bin/sh
echo "fake garla $*"
case $1 in
  learner)
    while [ $# -gt 0 ]; do [ "$1" = --metrics ] && metrics=$2; shift; done
    port=${metrics##*:}
    exec python3 -c 'import socket, sys, time
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
time.sleep(1); s.bind(("127.0.0.1", int(sys.argv[1]))); s.listen(8); time.sleep(60)' "$port" ;;
  actor) exec sleep 60 ;;
esac
EOF
  chmod +x "$tmp/fakessh/ssh" "$tmp/remote/target/release/garla"
  free_port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  metrics_port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  rc=0
  out=$(PATH="$tmp/fakessh:$PATH" bash "$launch" --hostfile "$(hostfile local $'learner localhost\nactor localhost 3\n')" \
    --config "$config" --repo "$tmp/remote" --port "$free_port" --metrics-port "$metrics_port" --wait 20 --insecure 2>&1) || rc=$?
  for f in "$tmp"/remote/logs/*.pid; do
    [[ -f $f ]] && started_pids+=("$(cat "$f")")
  done
  expect_ok "local start through a fake ssh"
  expect_text "waited for the learner" "waiting for the learner's /metrics at localhost:$metrics_port"
  checks=$((checks + 1))
  [[ ${#started_pids[@]} -eq 2 ]] || fail "local start: expected 2 pid files, got ${#started_pids[@]}"
  sleep 0.5
  checks=$((checks + 1))
  grep -qF "fake garla actor --config configs/door.toml --connect tcp/localhost:$free_port --actors 3 --metrics 0.0.0.0:$((metrics_port + 1))" \
    "$tmp/remote/logs/actor-localhost-0.log" 2>/dev/null || fail "local start: actor log lacks the expected command line"
  for p in "${started_pids[@]}"; do kill "$p" 2>/dev/null || true; done

  # A secured start with a certificate folder made beforehand: each role's files reach the
  # remote checkout (private), and the fake garla starts only if its transport file is
  # there. A copy of launch.sh in a fake local checkout keeps this one's certs/ untouched.
  mkdir -p "$tmp/localrepo/cluster" "$tmp/localrepo/configs" "$tmp/localrepo/certs/lab"
  cp "$launch" "$tmp/localrepo/cluster/launch.sh"
  cp "$repo_root/$config" "$tmp/localrepo/$config"
  for f in ca.pem learner.pem learner-key.pem learner.password passwords.txt actor.pem \
    actor-key.pem actor.password transport.toml scrape.password prometheus-tls.yml; do
    echo "made by test-launch for $f" >"$tmp/localrepo/certs/lab/$f"
  done
  cat >"$tmp/remote/target/release/garla" <<'EOF'
#!/bin/sh
echo "fake garla $*"
while [ $# -gt 0 ]; do
  case $1 in --metrics) metrics=$2 ;; --listen) listen=$2 ;; --transport) transport=$2 ;; esac
  shift
done
[ -f "$transport" ] || { echo "no transport file $transport"; exit 1; }
case $listen in
  "") exec sleep 60 ;;
  *) exec python3 -c 'import socket, sys, time
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(("127.0.0.1", int(sys.argv[1]))); s.listen(8); time.sleep(60)' "${metrics##*:}" ;;
esac
EOF
  secure_port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  secure_metrics=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  rm -rf "$tmp/remote/logs"
  rc=0
  out=$(PATH="$tmp/fakessh:$PATH" bash "$tmp/localrepo/cluster/launch.sh" --hostfile "$tmp/local" \
    --config "$config" --repo "$tmp/remote" --port "$secure_port" --metrics-port "$secure_metrics" --wait 20 \
    --certs certs/lab 2>&1) || rc=$?
  for f in "$tmp"/remote/logs/*.pid; do
    [[ -f $f ]] && started_pids+=("$(cat "$f")")
  done
  expect_ok "secured start through a fake ssh"
  checks=$((checks + 1))
  [[ -f $tmp/remote/certs/lab/learner-key.pem && -f $tmp/remote/certs/lab/actor-key.pem ]] ||
    fail "secured start: the role files did not reach the remote checkout"
  checks=$((checks + 1))
  [[ ! -e $tmp/remote/certs/lab/scrape.password ]] ||
    fail "secured start: the Prometheus password was sent to a garla machine"
  checks=$((checks + 1))
  [[ $(stat -c %a "$tmp/remote/certs/lab") = 700 ]] || fail "secured start: the remote certs folder is not private"
  sleep 0.5
  checks=$((checks + 1))
  grep -qF -- "--name localhost-0 --transport certs/lab/transport.toml" "$tmp/remote/logs/actor-localhost-0.log" 2>/dev/null ||
    fail "secured start: actor log lacks --transport"

  # the learner never serves /metrics: a clear timeout error
  cat >"$tmp/remote/target/release/garla" <<'EOF'
#!/bin/sh
exit 1
EOF
  dead_port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  rc=0
  out=$(PATH="$tmp/fakessh:$PATH" bash "$launch" --hostfile "$tmp/local" --config "$config" \
    --repo "$tmp/remote" --metrics-port "$dead_port" --wait 2 --insecure 2>&1) || rc=$?
  expect_err "learner port timeout" "the learner's /metrics port localhost:$dead_port did not answer within 2 s"
else
  echo "(python3 not found: skipping the local start through a fake ssh)"
fi

if ((failures)); then
  echo "test-launch.sh: $failures of $checks checks failed" >&2
  exit 1
fi
echo "test-launch.sh: all $checks checks passed"
