#!/usr/bin/env bash
# The main job, from a fresh machine with the Rust toolchain and Python/pip: installs MuJoCo
# (scripts/setup.sh), builds garla, and runs a short embedded training on the switch task
# (replay, TD3 learner, grasp classifier and two rollout actors in one process). It writes a
# run folder under runs/ and ends by printing the run's summary.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release
./target/release/garla train --config configs/switch.toml --episodes 300 --no-progress
