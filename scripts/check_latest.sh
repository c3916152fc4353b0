#!/usr/bin/env bash
# Catch dependency drift on purpose, before users do: resolve the newest releases that
# pyproject's ranges allow, install them into a throwaway venv, run the whole test suite there,
# and only when it passes rewrite requirements.lock with them. Then run scripts/setup.sh (the
# project's .venv follows the new lock) and commit the lock with a note of what changed.
#
#   bash scripts/check_latest.sh            # check, and update the lock when green
#   KEEP_LOCK=1 bash scripts/check_latest.sh  # check only
#
# torch stays at the CPU build pinned in scripts/torch-cpu.txt (edit it to try another): CPU
# wheels live on PyTorch's own index, and a newer one must be reachable there or on find-links.
# Runs the full suite (about 10 minutes on 2 cores); the throwaway venv is removed afterwards.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3}"
work="$(mktemp -d -t strobenet-latest-XXXXXX)"
trap 'rm -rf "$work"' EXIT
candidate="$work/requirements.lock"

"$PYTHON" -m venv "$work/venv"
PIP=("$work/venv/bin/python" -m pip)
"${PIP[@]}" install -q uv   # the resolver itself, newest release, in the throwaway venv
OUTPUT="$candidate" UV="$work/venv/bin/uv" bash scripts/lock.sh --upgrade
echo "check_latest: changes against requirements.lock:"
pins() { grep -o '^[A-Za-z0-9][^ ]*' "$1" | sort -f; }
if diff <(pins requirements.lock) <(pins "$candidate") >"$work/diff"; then
  echo "  none: the lock already has the newest releases"
else
  grep '^[<>]' "$work/diff" | sed 's/^</  was/; s/^>/  now/'
fi

extra=()
TORCH_PIN="$(grep -o '^torch==[^ ]*' "$candidate")"
"${PIP[@]}" install -q --dry-run --no-deps --no-index "$TORCH_PIN" >/dev/null 2>&1 \
  || extra+=(--extra-index-url "https://download.pytorch.org/whl/cpu")
"${PIP[@]}" install -q --require-hashes --no-deps "${extra[@]}" -r "$candidate"
"${PIP[@]}" install -q --no-deps --no-build-isolation -e .
"${PIP[@]}" check

# STROBENET_LOCK tells tests/test_install.py which lock the environment was installed from.
if STROBENET_LOCK="$candidate" "$work/venv/bin/ruff" check . \
   && STROBENET_LOCK="$candidate" "$work/venv/bin/python" -m pytest -q -n auto --dist worksteal -p no:cacheprovider; then
  if [ "${KEEP_LOCK:-0}" = 1 ]; then
    echo "check_latest: PASSED with the newest releases (KEEP_LOCK=1: requirements.lock unchanged)"
  else
    cp "$candidate" requirements.lock
    echo "check_latest: PASSED; requirements.lock updated: run 'bash scripts/setup.sh' and commit it"
  fi
else
  echo "check_latest: FAILED with the newest releases; requirements.lock unchanged" >&2
  exit 1
fi
