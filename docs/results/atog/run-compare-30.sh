#!/usr/bin/env bash
# ATOG against Pose-Net over the seed's 30 seeds (compare-30-tails.toml), from the repository's
# root, with the branch and domains of run-compare.sh (made first if missing), into
# compare-30/. Finished (domain, seed) jobs are kept under compare-30/jobs/: rerun to resume.
set -euo pipefail
cd "$(dirname "$0")/../../.."
garla=${GARLA:-target/release/garla}
branch=runs/atog/branch-compare.bin
if [ ! -f "$branch" ]; then
  mkdir -p runs/atog
  "$garla" atog pretrain --config docs/results/atog/pretrain-compare.toml --out "$branch" \
    --csv runs/atog/pretrain-compare.csv > runs/atog/pretrain-compare.json
fi
"$garla" atog compare --config docs/results/atog/compare-30-tails.toml --branch "$branch" \
  --out docs/results/atog/compare-30
