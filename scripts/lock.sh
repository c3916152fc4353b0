#!/usr/bin/env bash
# Regenerate requirements.lock: every package of the environment (the project's dependencies and
# its dev, distributed and sapien extras, all transitive ones) pinned with sha256 hashes, for the
# supported platform: CPython 3.11 on Linux x86_64 (manylinux_2_28), torch's CPU build included.
#
#   bash scripts/lock.sh              # keep today's pins where pyproject still allows them
#   bash scripts/lock.sh --upgrade    # the newest releases inside pyproject's ranges
#   OUTPUT=/tmp/x.lock bash scripts/lock.sh --upgrade   # write elsewhere (scripts/check_latest.sh)
#
# Environment: TORCH_VERSION (default: the lock's, else 2.13.0), TORCH_FIND_LINKS (a folder or
# page with the CPU wheel; default: pip's configured find-links if it holds it, else PyTorch's CPU
# index is used as an extra index), UV (default .venv/bin/uv).
set -euo pipefail
cd "$(dirname "$0")/.."

LOCK="requirements.lock"
OUTPUT="${OUTPUT:-$LOCK}"
UV="${UV:-.venv/bin/uv}"
[ -x "$UV" ] || UV="$(command -v uv || true)"
[ -n "$UV" ] || { echo "lock: uv not found; run scripts/setup.sh (it installs uv with the dev extra)" >&2; exit 1; }

locked_torch() { [ -f "$LOCK" ] && sed -n 's/^torch==\([0-9.]*\)+cpu.*/\1/p' "$LOCK" | head -n 1 || true; }
TORCH_VERSION="${TORCH_VERSION:-$(locked_torch)}"
TORCH_VERSION="${TORCH_VERSION:-2.13.0}"

# PyTorch's CPU wheels are not on PyPI: take them from a local find-links folder when one holds
# the wheel (this project's machines have it on disk), else from PyTorch's own CPU index.
source_args=()
links="${TORCH_FIND_LINKS:-$(python3 -m pip config get global.find-links 2>/dev/null || true)}"
if [ -n "$links" ] && compgen -G "${links%/}/torch-${TORCH_VERSION}+cpu-*.whl" >/dev/null; then
  source_args+=(--find-links "$links")
else
  source_args+=(--extra-index-url "https://download.pytorch.org/whl/cpu" --index-strategy unsafe-best-match)
fi

constraints="$(mktemp)"
trap 'rm -f "$constraints"' EXIT
echo "torch==${TORCH_VERSION}+cpu" >"$constraints"

"$UV" pip compile pyproject.toml \
  --extra dev --extra distributed --extra sapien \
  --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
  --generate-hashes --constraints "$constraints" "${source_args[@]}" \
  --custom-compile-command "bash scripts/lock.sh" \
  --output-file "$OUTPUT" --quiet "$@"
echo "lock: wrote $OUTPUT ($(grep -c '^[A-Za-z0-9]' "$OUTPUT") packages, torch ${TORCH_VERSION}+cpu)"
