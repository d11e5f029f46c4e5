#!/usr/bin/env bash
# The cost of the branch's reductions (issue 14 item 3): the compare recipe (2 epochs at lr
# 1e-3, cylinders 1 and 8 held out) on 256 and 1,024-point crops with three and four
# layers, from the repository's root after `garla atog dataset`. Pre-training runs on one
# core, so the steps come in two lanes, one per core, run side by side:
#
#   docs/results/atog/reductions/run.sh 256 &    # the 256-point variants
#   docs/results/atog/reductions/run.sh 1024     # the 1,024-point dataset, then its variants
#
# Resumable: a step whose JSON exists is skipped. Writes <step>.{json,csv,time} here
# (.time: /usr/bin/time -v, with the peak resident memory) and the checkpoints under
# runs/atog/reductions/.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
garla=${GARLA:-target/release/garla}   # the figures here: GARLA=target/debug/garla (the test profile, optimised)
here=docs/results/atog/reductions
mkdir -p runs/atog/reductions
. docs/results/atog/step.sh   # step NAME ARGS...: resumable, timed
pretrain() { # name config
  step "$1" atog pretrain --config "$2" --out "runs/atog/reductions/$1.bin" --csv "$here/$1.csv"
}
case ${1:?give the lane: 256 or 1024} in
  256)
    pretrain p256-l3 docs/results/atog/pretrain-compare.toml
    pretrain p256-l3-s1 "$here/p256-l3-s1.toml"
    pretrain p256-l4 "$here/p256-l4.toml"
    ;;
  1024)
    step dataset-1024 atog dataset --config "$here/dataset-1024.toml"
    pretrain p1024-l3 "$here/p1024-l3.toml"
    pretrain p1024-l4 "$here/p1024-l4.toml"
    ;;
  *) echo "lanes: 256, 1024" >&2; exit 2 ;;
esac
