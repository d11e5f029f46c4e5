#!/usr/bin/env bash
# Installs what garla needs beyond the Rust toolchain: MuJoCo 3.17.0's shared library,
# taken from the PyPI wheel `mujoco==3.17.0` (MuJoCo's own download site is not reachable
# from the lab machines). It lands in `.mujoco/lib/` (git-ignored); `.cargo/config.toml`
# points mujoco-rs at it and embeds an rpath, so binaries run without LD_LIBRARY_PATH.
# First the system libraries of headless rendering (scripts/render-deps.sh). Idempotent: a
# second run with everything in place does nothing.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/render-deps.sh

MUJOCO_VERSION=3.17.0
lib_dir=.mujoco/lib
lib_file="$lib_dir/libmujoco.so.$MUJOCO_VERSION"

if [ -f "$lib_file" ] && [ -L "$lib_dir/libmujoco.so" ]; then
  echo "setup: MuJoCo $MUJOCO_VERSION already in $lib_dir"
  exit 0
fi

command -v python3 >/dev/null || { echo "setup: python3 with pip is needed to fetch MuJoCo" >&2; exit 1; }
mkdir -p .mujoco/wheel "$lib_dir"
python3 -m pip download --quiet --no-deps --only-binary=:all: \
  --dest .mujoco/wheel "mujoco==$MUJOCO_VERSION"
wheel=$(ls .mujoco/wheel/mujoco-"$MUJOCO_VERSION"-*.whl | head -n 1)
python3 - "$wheel" "$lib_file" <<'PY'
import sys, zipfile, shutil
wheel, out = sys.argv[1], sys.argv[2]
name = "mujoco/libmujoco.so." + out.rsplit("libmujoco.so.", 1)[1]
with zipfile.ZipFile(wheel) as z, z.open(name) as src, open(out, "wb") as dst:
    shutil.copyfileobj(src, dst)
PY
ln -sf "libmujoco.so.$MUJOCO_VERSION" "$lib_dir/libmujoco.so"
echo "setup: installed MuJoCo $MUJOCO_VERSION into $lib_dir"
