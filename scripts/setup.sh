#!/usr/bin/env bash
# Install everything the project needs into ./.venv (idempotent).
#  - Debian packages for headless OpenGL (EGL + Mesa llvmpipe) used by pyrender.
#  - PyTorch pinned first: an unpinned install pulls a multi-GB CUDA build (shared/PLATFORM.md).
#  - The project itself, editable, with its dev extra.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi

PYTHON="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "torch==2.13.0"
.venv/bin/python -m pip install -q -e ".[dev,distributed]"
# Optional SAPIEN renderer (CPU Vulkan via a private copy of Mesa 25 lavapipe); the
# pyrender default does not need it, so a failure here only disables --renderer sapien.
bash scripts/setup_lavapipe.sh >/dev/null || echo "setup: SAPIEN renderer not available (scripts/setup_lavapipe.sh failed)" >&2
echo "setup: environment ready in .venv"
