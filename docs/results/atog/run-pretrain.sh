#!/usr/bin/env bash
# Runs the two pre-trainings of docs/results/atog/README.md one after the other (~8 min per
# epoch on 2 cores), from the repository's root, after `garla atog dataset`. Writes
# pretrain-<lr>.{json,csv} here and the checkpoints under runs/atog/.
set -euo pipefail
cd "$(dirname "$0")/../../.."
garla=${GARLA:-target/release/garla}   # the figures here: GARLA=target/debug/garla (the test profile, optimised)
for lr in 1e-3 1e-5; do
  "$garla" atog pretrain --config "docs/results/atog/pretrain-lr$lr.toml" \
    --out "runs/atog/branch-lr$lr.bin" --csv "docs/results/atog/pretrain-lr$lr.csv" \
    > "docs/results/atog/pretrain-lr$lr.json"
done
