#!/usr/bin/env bash
# Installs the system libraries of headless rendering (`garla render`, `run.final_videos`):
# EGL with Mesa's drivers, whose software device (llvmpipe) draws offscreen on a machine
# without a GPU or a display. From Debian's packages; idempotent. Without root or sudo it
# only says what is missing: training does not need them, rendering fails naming them.
set -euo pipefail

packages=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1)
need=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if ((${#need[@]} == 0)); then
  echo "render-deps: ${packages[*]} already installed"
  exit 0
fi
sudo=""
if [[ $(id -u) != 0 ]]; then
  if ! command -v sudo >/dev/null; then
    echo "render-deps: ${need[*]} missing and no root or sudo to install them: garla render will fail until they are installed" >&2
    exit 0
  fi
  sudo=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
echo "render-deps: installed ${need[*]}"
