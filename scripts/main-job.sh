#!/usr/bin/env bash
# The main job, from a fresh machine with the Rust toolchain and Python/pip: installs MuJoCo
# (scripts/setup.sh), builds garla, and trains garla on the eased switch task
# (configs/switch-eased.toml: the lever must turn 0.75 rad, learning rates 100x the seed's;
# not the seed's regime) in one process: replay, TD3 learner, grasp classifier and two
# rollout actors. It writes a run folder under runs/, serves live metrics at
# http://127.0.0.1:9100/metrics (GARLA_METRICS=ADDR to move them), and ends by printing the
# run's summary, whose `curves_png` is the run's learning curve.
#
#   bash scripts/main-job.sh                # the eased switch, 2,000 episodes
#   bash scripts/main-job.sh --seed-regime  # the seed's switch (configs/switch.toml), 300 episodes
set -euo pipefail
cd "$(dirname "$0")/.."

config=configs/switch-eased.toml
episodes=()
case "${1:-}" in
  "") ;;
  --seed-regime)
    config=configs/switch.toml
    episodes=(--episodes 300)
    ;;
  *)
    echo "main-job.sh: unknown option ${1}; the only option is --seed-regime" >&2
    exit 2
    ;;
esac

bash scripts/setup.sh
cargo build --release
./target/release/garla train --config "$config" "${episodes[@]}" \
  --metrics "${GARLA_METRICS:-127.0.0.1:9100}"
