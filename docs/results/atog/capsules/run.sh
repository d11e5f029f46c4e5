#!/usr/bin/env bash
# The seed's §4.6.1 (retraining the branch on capsules, and on capsules and cylinders), from
# the repository's root after `garla atog dataset` and docs/results/atog/run-compare.sh.
# Each lane builds its dataset on one core and pre-trains its branch on it (the compare
# recipe); run the two side by side, then the comparison:
#
#   docs/results/atog/capsules/run.sh capsules &
#   docs/results/atog/capsules/run.sh both
#   docs/results/atog/capsules/run.sh compare
#
# Resumable: a step whose JSON exists is skipped. Writes <step>.{json,csv,time} here
# (.time: /usr/bin/time -v) and the checkpoints under runs/atog/capsules/.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
garla=${GARLA:-target/release/garla}   # the figures here: GARLA=target/debug/garla (the test profile, optimised)
here=docs/results/atog/capsules
mkdir -p runs/atog/capsules
. docs/results/atog/step.sh   # step NAME ARGS...: resumable, timed
lane() { # dataset name
  step "dataset-$1" atog dataset --config "$here/$1.toml"
  step "pretrain-$1" atog pretrain --config "$here/$1.toml" --out "runs/atog/capsules/$1.bin" \
    --csv "$here/pretrain-$1.csv"
}
case ${1:?give the lane: capsules, both or compare} in
  capsules | both) lane "$1" ;;
  compare)
    # ATOG with the cylinders' branch, Pose-Net, and ATOG Retrained with each new branch, on
    # the door and the switch (Figures 4.10 and 4.11), 5 seeds, the seed's procedure.
    for data in capsules both; do
      "$garla" atog compare --config "$here/compare.toml" --branch runs/atog/branch-compare.bin \
        --retrained "runs/atog/capsules/$data.bin" --out "$here/compare-$data"
    done
    ;;
  *) echo "lanes: capsules, both, compare" >&2; exit 2 ;;
esac
