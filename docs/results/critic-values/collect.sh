#!/usr/bin/env bash
# Audits the two critic-switch experiments' runs and copies what docs/results/critic-values.md
# reads into this folder. Run it from the repository's root after
#   garla experiment --config configs/experiments/critic-switch-seed.toml --out runs/critic-switch-seed
#   garla experiment --config configs/experiments/critic-switch-clip.toml --out runs/critic-switch-clip
# GARLA names the binary (default: `garla` on the PATH).
set -euo pipefail
garla=${GARLA:-garla}
for v in seed clip; do
  for s in 0 1 2; do
    run=runs/critic-switch-$v/runs/garla-seed$s
    out=docs/results/critic-values/$v/garla-seed$s
    unsmoothed=runs/critic-switch-$v/audit-policy-noise-0-seed$s
    mkdir -p "$out"
    "$garla" critic-audit --run "$run" --out "$out" > /dev/null
    "$garla" critic-audit --run "$run" --policy-noise 0 --out "$unsmoothed" > /dev/null
    cp "$unsmoothed/audit.json" "$out/audit-policy-noise-0.json"
    cp "$run"/{config.toml,episodes.csv,weights.csv,learner.csv,summary.json} "$out/"
  done
  cp runs/critic-switch-$v/{summary.md,curves.png} docs/results/critic-values/$v/
done
