#!/usr/bin/env bash
# The reverse of collect.sh, for a fresh machine: puts the committed finished runs of the
# deterministic reruns back into runs/ (with the experiment's state and the oracle's grasps),
# so that `garla experiment --config ... --out runs/NAME` counts them as done (their
# summary.json says so) and runs only the rest. A folder already in runs/ is left as it is.
# Run it from the repository's root:
#   bash docs/results/reproducibility/restore.sh
set -euo pipefail
here=docs/results/reproducibility
for name in quick-switch-deterministic quick-door-deterministic; do
  src=$here/$name
  [ -d "$src/runs" ] || continue
  dst=runs/$name
  if [ -d "$dst" ]; then
    echo "restore: $dst exists; left as it is"
    continue
  fi
  mkdir -p "$dst/runs"
  for f in experiment-state.json oracle-grasps.json; do
    if [ -f "$src/$f" ]; then cp "$src/$f" "$dst/"; fi
  done
  cp -r "$src"/runs/* "$dst/runs/"
  echo "restore: $(ls "$dst/runs" | wc -l) finished runs of $name put back in $dst"
done
