#!/usr/bin/env bash
# Coverage-guided fuzzing (libFuzzer, on the stable toolchain) of every decoder of untrusted
# bytes: builds the targets of fuzz/ with the coverage instrumentation cargo-fuzz would turn
# on, then runs each for SECONDS and fails if any finds a crash (a panic, an abort, more than
# 2 GiB of memory, or one input taking over 10 s).
#
#   bash scripts/fuzz.sh [SECONDS] [all | light | ci | TARGET...]   (default: 20 s, all)
#
# `light` is the targets that do not build the runtime crates (see below); `ci` the two that
# build neither the runtime nor burn (feature `learner`), what CI runs.
# Each target's corpus grows in fuzz/corpus/TARGET (seeded by the target's own valid
# encodings), its log goes to fuzz/logs/TARGET.log and a crashing input to
# fuzz/artifacts/TARGET/; replay one with `fuzz/target/<host>/release/TARGET FILE`.
# FUZZ_JOBS=N runs N targets at once (default 1).
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${1:-20}
shift || true
# The first five need only the protocol, learner and replay crates; `config` and
# `run_folder` (feature `runtime`) build zenoh, MuJoCo's bindings and the rest of a run too.
light=(envelope policy classifier checkpoint snapshot)
all=("${light[@]}" config run_folder)
ci=(envelope snapshot)
case "${1:-all}" in
  all) targets=("${all[@]}") ;;
  light) targets=("${light[@]}") ;;
  ci) targets=("${ci[@]}") ;;
  *) targets=("$@") ;;
esac
build_args=()
for t in "${targets[@]}"; do
  build_args+=(--bin "$t")
  case "$t" in
    config | run_folder) build_args+=(--features runtime) ;;
    policy | classifier | checkpoint) build_args+=(--features learner) ;;
  esac
done

# The runtime targets link crates that link MuJoCo.
bash scripts/setup.sh
repo=$(pwd)
host=$(rustc -vV | sed -n 's/^host: //p')
# What cargo-fuzz passes for `--sanitizer none`: sancov's inline 8-bit counters and PC table
# (libFuzzer's coverage), comparison tracing (it learns magic numbers from them), and
# `cfg(fuzzing)`. Plain codegen options, so stable rustc takes them. These RUSTFLAGS replace
# .cargo/config.toml's, hence the MuJoCo rpath again. `--target` keeps them off build
# scripts and proc macros, which are not linked with libFuzzer.
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing \
-Clink-arg=-Wl,-rpath,$repo/.mujoco/lib"
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$repo/fuzz/target}
export CARGO_INCREMENTAL=0
start=$(date +%s)
cargo build --release --locked --manifest-path fuzz/Cargo.toml --target "$host" "${build_args[@]}"
echo "fuzz: built the targets in $(( $(date +%s) - start )) s"
bin_dir="$CARGO_TARGET_DIR/$host/release"

run_one() {
  local t=$1 log=fuzz/logs/$1.log
  mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t" fuzz/logs
  if GARLA_FUZZ_SEEDS="fuzz/corpus/$t" "$bin_dir/$t" "fuzz/corpus/$t" \
      -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
      -artifact_prefix="fuzz/artifacts/$t/" >"$log" 2>&1; then
    echo "fuzz: $t: $(grep -E '^#[0-9]+' "$log" | tail -n 1)"
  else
    echo "fuzz: $t FOUND A CRASH (exit $?); its input is in fuzz/artifacts/$t/, the log in $log:" >&2
    grep -E -A 30 'ERROR: libFuzzer|panicked at|==ERROR' "$log" | head -n 40 >&2 || tail -n 40 "$log" >&2
    return 1
  fi
}

failed=()
running=0
for t in "${targets[@]}"; do
  if [ "${FUZZ_JOBS:-1}" -gt 1 ]; then
    run_one "$t" || touch "fuzz/logs/$t.failed" &
    running=$((running + 1))
    if [ "$running" -ge "$FUZZ_JOBS" ]; then wait -n || true; running=$((running - 1)); fi
  else
    run_one "$t" || failed+=("$t")
  fi
done
wait
for t in "${targets[@]}"; do
  [ -f "fuzz/logs/$t.failed" ] && { failed+=("$t"); rm "fuzz/logs/$t.failed"; }
done
echo "fuzz: ${#targets[@]} targets, ${seconds} s each, $(( $(date +%s) - start )) s in all"
if [ "${#failed[@]}" -gt 0 ]; then
  echo "fuzz: crashes in: ${failed[*]}" >&2
  exit 1
fi
