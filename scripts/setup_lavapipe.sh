#!/usr/bin/env bash
# Give SAPIEN 3.0.3 a CPU Vulkan device and install SAPIEN into ./.venv (idempotent).
#
# Debian 12's own lavapipe (Mesa 22.3.6) is refused by SAPIEN; Mesa 25 lavapipe from
# bookworm-backports works (shared/PLATFORM.md). This script never installs the backports
# Mesa: it *downloads* the debs with a private apt setup under .venv/lavapipe/apt (its own
# sources list, package lists and cache; the system's apt state and Mesa stay untouched),
# unpacks them with `dpkg -x` into .venv/lavapipe/root and writes .venv/lavapipe/lvp_icd.json
# naming the unpacked libvulkan_lvp.so by absolute path.
#
# Only the Vulkan loader (Debian's libvulkan1) is installed system-wide, via apt, if missing.
# datagen/render/sapien_backend.py finds .venv/lavapipe by itself; the printed exports are for
# running other SAPIEN programs by hand.
#
# Environment: DEBIAN_MIRROR (default: the Debian mirror the system apt sources already use), PYTHON_VENV (default .venv),
# FORCE=1 to download and unpack again.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV="${PYTHON_VENV:-.venv}"
SAPIEN_VERSION="3.0.3"
SUITE="bookworm-backports"
# The system's own Debian mirror (first URI of its main archive), so no host is hard-coded here.
system_mirror() {
  { grep -hs '^URIs:' /etc/apt/sources.list.d/*.sources | awk '{print $2}' || true;
    grep -hs '^deb ' /etc/apt/sources.list /etc/apt/sources.list.d/*.list | awk '{for (i = 2; i <= NF; i++) if ($i ~ /:\/\//) {print $i; break}}' || true;
  } | grep -v -- '-security' | grep '/debian/\?$' | head -n 1 || true
}
MIRROR="${DEBIAN_MIRROR:-$(system_mirror)}"
[ -n "$MIRROR" ] || { echo "setup_lavapipe: no Debian mirror in the apt sources; set DEBIAN_MIRROR" >&2; exit 1; }
KEYRING="/usr/share/keyrings/debian-archive-keyring.gpg"
DEBS=(mesa-vulkan-drivers libdrm2 libdrm-amdgpu1)

[ -x "$VENV/bin/python" ] || { echo "setup_lavapipe: $VENV/bin/python not found; run scripts/setup.sh first" >&2; exit 1; }
LVP="$(cd "$VENV" && pwd)/lavapipe"
ROOT="$LVP/root"
ICD="$LVP/lvp_icd.json"
STAMP="$LVP/installed.txt"   # the package versions unpacked into $ROOT
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
start=$(date +%s)

# 1. The Vulkan loader, system-wide (a plain Debian 12 package).
if ! dpkg-query -W -f='${Status}' libvulkan1 2>/dev/null | grep -q "install ok installed"; then
  if ! apt-cache policy libvulkan1 2>/dev/null | grep -q "Candidate: [0-9]"; then
    $SUDO apt-get update -qq
  fi
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends libvulkan1
fi

# 2. Mesa lavapipe from bookworm-backports, unpacked privately.
icd_library() { sed -n 's/.*"library_path": *"\([^"]*\)".*/\1/p' "$ICD" 2>/dev/null; }
if [ "${FORCE:-0}" = 1 ] || [ ! -s "$STAMP" ] || [ ! -f "$(icd_library)" ]; then
  APT="$LVP/apt"
  rm -rf "$APT/debs" "$ROOT"
  mkdir -p "$APT/lists/partial" "$APT/cache/archives/partial" "$APT/sources.list.d" "$APT/debs" "$ROOT"
  echo "deb [signed-by=$KEYRING] $MIRROR $SUITE main" >"$APT/sources.list"
  APT_OPTS=(
    -o "Dir::Etc::sourcelist=$APT/sources.list"
    -o "Dir::Etc::sourceparts=$APT/sources.list.d"
    -o "Dir::State::Lists=$APT/lists"
    -o "Dir::Cache=$APT/cache"
    -o "APT::Sandbox::User=$(id -un)"
  )
  apt-get "${APT_OPTS[@]}" update -qq
  (cd "$APT/debs" && apt-get "${APT_OPTS[@]}" download -qq "${DEBS[@]/%//$SUITE}")
  : >"$STAMP.tmp"
  for deb in "$APT"/debs/*.deb; do
    dpkg -x "$deb" "$ROOT"
    dpkg-deb -W --showformat='${Package} ${Version}\n' "$deb" >>"$STAMP.tmp"
  done
  # keep lavapipe only: the GPU drivers and layers in the same deb are ~50 MB we never load
  find "$ROOT" \( -name 'libvulkan_*.so' ! -name libvulkan_lvp.so -o -name 'libVkLayer_*.so' \) -delete
  lib="$(find "$ROOT" -name libvulkan_lvp.so -print -quit)"
  [ -n "$lib" ] || { echo "setup_lavapipe: libvulkan_lvp.so not found in the unpacked debs" >&2; exit 1; }
  shipped="$(find "$ROOT" -name 'lvp_icd*.json' -print -quit)"
  api="$(sed -n 's/.*"api_version": *"\([^"]*\)".*/\1/p' "$shipped" | head -n1)"
  cat >"$ICD" <<EOF
{
    "ICD": {
        "api_version": "${api:-1.3.0}",
        "library_path": "$lib"
    },
    "file_format_version": "1.0.0"
}
EOF
  mv "$STAMP.tmp" "$STAMP"
  du -sh "$APT/debs" "$APT/lists" | sed 's/^/setup_lavapipe: downloaded /'
  rm -rf "$APT/debs" "$APT/cache"  # unpacked; FORCE=1 downloads again
fi
LIBDIR="$(dirname "$(icd_library)")"

# 3. SAPIEN itself (the project's optional extra `sapien`).
if ! "$VENV/bin/python" -m pip show -q sapien 2>/dev/null \
    || [ "$("$VENV/bin/python" -c 'import importlib.metadata as m; print(m.version("sapien"))')" != "$SAPIEN_VERSION" ]; then
  "$VENV/bin/python" -m pip install -q "sapien==$SAPIEN_VERSION"
fi

echo "setup_lavapipe: lavapipe $(grep mesa-vulkan-drivers "$STAMP" | cut -d' ' -f2) in $ROOT, sapien $SAPIEN_VERSION in $VENV ($(( $(date +%s) - start )) s)"
echo "# datagen's SAPIEN backend finds these itself; for other SAPIEN programs:"
echo "export VK_ICD_FILENAMES=$ICD"
echo "export LD_LIBRARY_PATH=$LIBDIR\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
