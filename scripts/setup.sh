#!/usr/bin/env bash
# Install everything the project needs into ./.venv, exactly as locked (idempotent).
#  - Debian packages for headless OpenGL (EGL + Mesa llvmpipe) used by pyrender.
#  - requirements.lock: every Python package pinned with sha256 hashes (scripts/lock.sh writes
#    it), torch's CPU build included; installed with --require-hashes and --no-deps, so nothing
#    is resolved on this machine and nothing newer than what was tested can slip in.
#  - The project itself, editable, with --no-deps and no build isolation (its build tools are in
#    the lock too), then `pip check`.
#  - The SAPIEN renderer's CPU Vulkan device (optional; scripts/setup_lavapipe.sh).
# Supported: CPython 3.11 on Linux x86_64 (what the lock is for). PYTHON picks the interpreter.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
apt_install() {
  local SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@"
}
[ "${#missing[@]}" -eq 0 ] || apt_install "${missing[@]}"

PYTHON="${PYTHON:-python3}"
version="$("$PYTHON" -c 'import platform, sys; print(f"{sys.version_info[0]}.{sys.version_info[1]} {platform.machine()}")')"
if [ "$version" != "3.11 x86_64" ]; then
  echo "setup: requirements.lock is for CPython 3.11 on x86_64, got $version from $PYTHON;" \
       "set PYTHON to a python3.11, or install unlocked with 'pip install -e .[dev]'" >&2
  exit 2
fi
# Debian's own python3 ships venv's pip bootstrap (ensurepip) in a separate package.
if [ ! -x .venv/bin/python ] && ! "$PYTHON" -c "import ensurepip" 2>/dev/null; then
  apt_install python3-venv
fi
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
PIP=(.venv/bin/python -m pip)

# torch's CPU wheel is not on PyPI: pip takes it from a configured find-links folder where one
# holds it (this project's machines keep it on disk), else from PyTorch's CPU index.
TORCH_PIN="$(grep -o '^torch==[^ ]*' requirements.lock)"
extra=()
if ! "${PIP[@]}" install -q --dry-run --no-deps --no-index "$TORCH_PIN" >/dev/null 2>&1; then
  extra+=(--extra-index-url "https://download.pytorch.org/whl/cpu")
fi
"${PIP[@]}" install -q --require-hashes --no-deps "${extra[@]}" -r requirements.lock
"${PIP[@]}" install -q --no-deps --no-build-isolation -e .
"${PIP[@]}" check

# Optional SAPIEN renderer (CPU Vulkan via a private copy of Mesa 25 lavapipe); the
# pyrender default does not need it, so a failure here only disables --renderer sapien.
bash scripts/setup_lavapipe.sh >/dev/null || echo "setup: SAPIEN renderer not available (scripts/setup_lavapipe.sh failed)" >&2
echo "setup: environment ready in .venv (locked: $(grep -c '^[A-Za-z0-9]' requirements.lock) packages)"
