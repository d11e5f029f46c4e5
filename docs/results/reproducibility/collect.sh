#!/usr/bin/env bash
# Copies what docs/results/reproducibility.md reads from the experiment folders into this
# folder (every finished run's config, logs and summary; the experiment's own report where it
# wrote one). Run it from the repository's root after (any of)
#   garla experiment --config configs/experiments/quick-switch-rerun.toml --out runs/quick-switch-rerun-a --jobs 2
#   garla experiment --config configs/experiments/quick-switch-rerun.toml --out runs/quick-switch-rerun-b --jobs 2
#   garla experiment --config configs/experiments/quick-switch-deterministic.toml --out runs/quick-switch-deterministic --jobs 2
#   garla experiment --config configs/experiments/quick-door-deterministic.toml --out runs/quick-door-deterministic --jobs 2
set -euo pipefail
here=docs/results/reproducibility
for name in quick-switch-rerun-a quick-switch-rerun-b quick-switch-deterministic quick-door-deterministic; do
  src=runs/$name
  [ -d "$src" ] || continue
  dst=$here/$name
  mkdir -p "$dst/runs"
  for f in summary.md curves.png curves.csv episodes.csv experiment-state.json oracle-grasps.json; do
    if [ -f "$src/$f" ]; then cp "$src/$f" "$dst/"; fi
  done
  for run in "$src"/runs/*; do
    [ -f "$run/summary.json" ] || continue  # finished runs only
    out="$dst/runs/$(basename "$run")"
    mkdir -p "$out"
    cp "$run"/{config.toml,episodes.csv,learner.csv,weights.csv,summary.json} "$out/"
    # The deterministic schedule reproduces a run on one kind of CPU only (floats differ
    # across kinds): the CPU of the machine that collected it, the first time (a run whose
    # summary.json counts resumes may have started on another machine).
    if [ ! -f "$out/cpu.txt" ]; then
      grep -m1 "model name" /proc/cpuinfo | sed 's/.*: //' > "$out/cpu.txt"
    fi
  done
done
