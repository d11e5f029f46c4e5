#!/usr/bin/env bash
# Issue 26, item 5: garla's and PyTorch's TD3 trained offline on one run's exported pool from
# several initialisations each (seed S: garla's `--offline-seed S`, PyTorch's `--seed S`), and
# the share of the stored states each values below 0, as CSV on stdout.
#
#   bash docs/results/critic-values/inits.sh RUN UPDATES OUT SEED...
#
# e.g. RUN = runs/critic-switch-seed/runs/garla-seed0, UPDATES = 5048 (the run's). Each seed's
# folder OUT/init-S keeps audit.json, crosscheck.json and the eval files (pool.f32 is removed).
set -euo pipefail
run=$1 updates=$2 out=$3
shift 3
here=$(dirname "$0")
garla=${GARLA:-target/debug/garla}
for s in "$@"; do
  d=$out/init-$s
  mkdir -p "$d"
  if [ ! -s "$d/crosscheck.json" ]; then
    nice -n 5 "$garla" critic-audit --run "$run" --export-pool 200000 --offline-updates "$updates" \
      --offline-seed "$s" --out "$d" > "$d/audit.out"
    nice -n 5 python3 "$here/torch_crosscheck.py" "$d" "$run/config.toml" --threads 2 --seed "$s" > "$d/crosscheck.json"
    rm -f "$d/pool.f32"
  fi
done
python3 - "$out" "$@" <<'PY'
import json, sys
out, seeds = sys.argv[1], sys.argv[2:]
print("seed,implementation,share_below_zero,q_min_1_step,q_min_2_5,q_min_6_20,q_min_21_plus,failures_q_min")
for s in seeds:
    r = json.load(open(f"{out}/init-{s}/crosscheck.json"))
    for name, key in (("garla", "garla_offline"), ("pytorch", "pytorch")):
        x = r[key]
        q = [f"{b['q_min']:.3f}" for b in x["by_steps_to_end"]]
        print(",".join([s, name, f"{x['share_below_zero']:.4f}", *q, f"{x['failures_q_min']:.3f}"]))
PY
