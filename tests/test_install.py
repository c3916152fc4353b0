"""The install works: every console script starts, every advertised extra imports, and the
environment is the one requirements.lock pins (a broken or drifted install fails here, not in a
user's traceback)."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

#: The module each optional extra must make importable. A new extra needs an entry here.
EXTRA_MODULES = {
    "dev": ["pytest", "ruff", "uv"],
    "sapien": ["sapien"],
    "distributed": ["ray", "ray.util.client"],
}


def _lock_path() -> Path:
    # scripts/check_latest.sh points this at the candidate lock its throwaway venv was built from.
    return Path(os.environ.get("STROBENET_LOCK", ROOT / "requirements.lock"))


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _locked_pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        match = re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)", line)
        if match:
            pins[_canonical(match.group(1))] = match.group(2)
    return pins


@pytest.mark.parametrize("script", sorted(PYPROJECT["project"]["scripts"]))
def test_console_script_starts(script):
    exe = Path(sys.executable).parent / script
    assert exe.exists(), f"console script {script} is not installed next to {sys.executable}"
    result = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Usage:" in result.stdout


def test_every_extra_has_an_import_check():
    assert set(PYPROJECT["project"]["optional-dependencies"]) == set(EXTRA_MODULES)


@pytest.mark.parametrize("module", [m for mods in EXTRA_MODULES.values() for m in mods])
def test_extra_imports(module):
    if module in ("ruff", "uv"):  # tools without a Python API worth importing: run them instead
        exe = Path(sys.executable).parent / module
        assert subprocess.run([str(exe), "--version"], capture_output=True).returncode == 0
        return
    importlib.import_module(module)


def test_environment_matches_the_lock():
    pins = _locked_pins(_lock_path())
    assert "torch" in pins and pins["torch"].endswith("+cpu"), "the lock must pin torch's CPU build"
    installed = {_canonical(d.metadata["Name"]): d.version for d in metadata.distributions()}
    wrong = {name: (want, installed.get(name)) for name, want in pins.items() if installed.get(name) != want}
    assert not wrong, f"installed versions differ from {_lock_path().name} (locked, installed): {wrong}"


def test_lock_covers_every_declared_dependency():
    pins = _locked_pins(ROOT / "requirements.lock")
    declared = list(PYPROJECT["project"]["dependencies"])
    for extra in PYPROJECT["project"]["optional-dependencies"].values():
        declared += extra
    for requirement in declared:
        if "python_version < '3.11'" in requirement:
            continue
        name = _canonical(re.match(r"[A-Za-z0-9._-]+", requirement).group(0))
        assert name in pins, f"{requirement!r} from pyproject.toml is not pinned in requirements.lock"
