#!/usr/bin/env bash
# The whole test suite, from a fresh machine with the Rust toolchain and Python/pip:
# installs MuJoCo (scripts/setup.sh) and the servers the tests start (scripts/test-deps.sh:
# Prometheus), then runs every crate's tests and doctests (plain `cargo test`: the workspace
# has no benches or examples, and `--all-targets` would leave the doctests out, while a
# second `cargo test --doc` rebuilt 19 dependencies, zenoh among them, for its own
# feature set), the cluster launcher's self-check, then the lints.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/test-deps.sh
cargo test --workspace
bash cluster/test-launch.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
