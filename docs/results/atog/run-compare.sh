#!/usr/bin/env bash
# The §4.5 comparison of docs/results/atog/README.md, from the repository's root: labels the
# four domains (cached under .garla-cache/atog), pre-trains the branch the comparison
# freezes (2 epochs at lr 1e-3: pretrain-compare.toml) unless its checkpoint exists, then runs
# ATOG, Pose-Net and PointConv over 5 seeds (configs/atog.toml's [compare]) into compare/.
# Finished (domain, seed) jobs are saved under compare/jobs/, so an interrupted run resumes.
set -euo pipefail
cd "$(dirname "$0")/../../.."
garla=${GARLA:-target/release/garla}   # the figures here: GARLA=target/debug/garla (the test profile, optimised)
branch=runs/atog/branch-compare.bin
if [ ! -f "$branch" ]; then
  "$garla" atog pretrain --config docs/results/atog/pretrain-compare.toml --out "$branch" \
    --csv docs/results/atog/pretrain-compare.csv > docs/results/atog/pretrain-compare.json
fi
for task in door switch mug pitcher; do
  "$garla" atog domain --env "$task" --png "docs/results/atog/labels-$task.png" \
    > "docs/results/atog/domain-$task.json"
done
"$garla" atog compare --branch "$branch" --out docs/results/atog/compare
