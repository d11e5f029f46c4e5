#!/usr/bin/env bash
# The whole test suite, from a fresh machine with the Rust toolchain and Python/pip:
# installs MuJoCo (scripts/setup.sh) and the servers the tests start (scripts/test-deps.sh:
# Prometheus), then runs every crate's tests and doctests (plain `cargo test`: the workspace
# has no benches or examples, and `--all-targets` would leave the doctests out, while a
# second `cargo test --doc` rebuilt 19 dependencies, zenoh among them, for its own
# feature set), a short coverage-guided fuzzing run of the decoders of untrusted bytes
# (scripts/fuzz.sh: fails on any crash), the cluster launcher's self-check, then the lints.
set -euo pipefail
cd "$(dirname "$0")/.."
# fuzz/ is its own workspace with its own lock file, which a dependency change in the main
# workspace makes stale; CI builds it with --locked, after the whole test suite. Checked
# first, in seconds (crates already fetched) or as long as fetching them takes, so a stale
# lock fails before 40 minutes of tests rather than after.
if ! lock_check=$(cargo metadata --locked --format-version 1 --manifest-path fuzz/Cargo.toml 2>&1 >/dev/null); then
  echo "$lock_check" >&2
  echo "test: fuzz/Cargo.lock cannot be used as it is (cargo's words above); if it is out of" >&2
  echo "      date: (cd fuzz && cargo update --workspace --offline) and commit fuzz/Cargo.lock" >&2
  exit 1
fi
bash scripts/setup.sh
bash scripts/test-deps.sh
cargo test --workspace
# The envelope and replay-snapshot targets, 20 s each: 160 s from a cold fuzz/target (118 s
# of build). The weights, classifier and checkpoint targets (`bash scripts/fuzz.sh 240 all`)
# build burn instrumented, 23.5 min cold, beyond CI's budget; their findings are regression
# tests of `cargo test` (docs/benchmarks.md, "Coverage-guided fuzzing").
bash scripts/fuzz.sh 20 ci
bash cluster/test-launch.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
