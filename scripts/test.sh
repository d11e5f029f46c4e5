#!/usr/bin/env bash
# The whole test suite, from a fresh machine with the Rust toolchain and Python/pip:
# installs MuJoCo (scripts/setup.sh), then runs every crate's tests and the cluster launcher's
# self-check, then the lints.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace --all-targets
bash cluster/test-launch.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets -- -D warnings
