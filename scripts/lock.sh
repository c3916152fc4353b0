#!/usr/bin/env bash
# Regenerate requirements.lock: every package of the environment (the project's dependencies and
# its dev, distributed and sapien extras, all transitive ones) pinned with sha256 hashes, for the
# supported platform: CPython 3.11 on Linux x86_64 (manylinux_2_28), torch's CPU build included.
#
#   bash scripts/lock.sh              # keep today's pins where pyproject still allows them
#   bash scripts/lock.sh --upgrade    # the newest releases inside pyproject's ranges
#   OUTPUT=/tmp/x.lock bash scripts/lock.sh --upgrade   # write elsewhere (scripts/check_latest.sh)
#
# torch's version: scripts/torch-cpu.txt. Environment: TORCH_FIND_LINKS (a folder or page with the
# CPU wheel; default: pip's configured find-links if it holds it, else PyTorch's CPU index is used
# as an extra index), UV (default .venv/bin/uv).
set -euo pipefail
cd "$(dirname "$0")/.."

LOCK="requirements.lock"
OUTPUT="${OUTPUT:-$LOCK}"
UV="${UV:-.venv/bin/uv}"
[ -x "$UV" ] || UV="$(command -v uv || true)"
[ -n "$UV" ] || { echo "lock: uv not found; run scripts/setup.sh (it installs uv with the dev extra)" >&2; exit 1; }

# torch's CPU build, pinned in scripts/torch-cpu.txt (a constraint, so the lock records its source).
TORCH_CONSTRAINT="scripts/torch-cpu.txt"
TORCH_VERSION="$(sed -n 's/^torch==\([0-9.]*\)+cpu.*/\1/p' "$TORCH_CONSTRAINT")"
[ -n "$TORCH_VERSION" ] || { echo "lock: $TORCH_CONSTRAINT must pin torch==X.Y.Z+cpu" >&2; exit 1; }

# PyTorch's CPU wheels are not on PyPI: take them from a local find-links folder when one holds
# the wheel (this project's machines have it on disk), else from PyTorch's own CPU index.
source_args=()
links="${TORCH_FIND_LINKS:-$(python3 -m pip config get global.find-links 2>/dev/null || true)}"
if [ -n "$links" ] && compgen -G "${links%/}/torch-${TORCH_VERSION}+cpu-*.whl" >/dev/null; then
  source_args+=(--find-links "$links")
else
  source_args+=(--extra-index-url "https://download.pytorch.org/whl/cpu" --index-strategy unsafe-best-match)
fi

"$UV" pip compile pyproject.toml \
  --extra dev --extra distributed --extra sapien \
  --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
  --generate-hashes --constraints "$TORCH_CONSTRAINT" "${source_args[@]}" \
  --custom-compile-command "bash scripts/lock.sh" \
  --output-file "$OUTPUT" --quiet "$@"
echo "lock: wrote $OUTPUT ($(grep -c '^[A-Za-z0-9]' "$OUTPUT") packages, torch ${TORCH_VERSION}+cpu)"
