#!/usr/bin/env bash
# The main job, from a fresh machine with the Rust toolchain and Python/pip: installs MuJoCo
# (scripts/setup.sh), builds garla, and checks both tasks end to end (a hand-placed grasp and
# a scripted end-effector policy must open the door and flip the switch in simulation).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release
./target/release/garla env check --config configs/door.toml
./target/release/garla env check --config configs/switch.toml
