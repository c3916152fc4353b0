"""Run reports: one JSON file per (method, setting, train views, eval views) evaluation.

Every report records what produced its numbers (method config and hash, code commit,
the manifest checksum, format version and origin (procedural or ``--source``) of the training
dataset and of the dataset scored, profile, seed, hardware, date) beside the numbers (per
category mean/std/n/failures of CD, CD-L1, IoU, the joint errors and the part CD, and every
sample's scores). Reports are validated against ``schemas/run_report.schema.json`` on
write and on read, and written atomically (temporary file + ``os.replace``).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
from datetime import datetime, timezone
from functools import cache
from pathlib import Path

SCHEMA_VERSION = "1.3"  # 1.1: method.fitted; 1.2: method.fits; 1.3: joint and part metrics, eval_dataset, origins
SCHEMA_DIR = Path(__file__).resolve().parent / "schemas"
RUN_REPORT_SCHEMA = SCHEMA_DIR / "run_report.schema.json"
UNITS = {"cd": "Chamfer-L2 x1000, NOCS units squared", "cd_l1": "Chamfer-L1 x10, NOCS units", "iou": "percent",
         "axis_deg": "degrees between the axis lines, sign-agnostic",
         "pivot": "distance between the axis lines, NOCS units (revolute joints)",
         "state": "|q_pred - q_true| of the first view, degrees (revolute) or NOCS units (prismatic)",
         "state_m": "metres (prismatic joints)", "part_cd": "Chamfer-L2 x1000 per part, NOCS units squared"}
#: Seconds a provenance probe (git, nvidia-smi) may take before it is given up.
PROBE_TIMEOUT_S = 10


class ReportError(ValueError):
    """A report (or leaderboard) file is missing, corrupt or fails its schema; the message names the file."""


@cache
def _schema(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def validate(data, schema_path: Path, source: str | Path) -> None:
    """Raise :class:`ReportError` naming ``source`` and the first failing element unless ``data`` fits the schema."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(_schema(schema_path))
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        error = errors[0]
        where = "/".join(str(p) for p in error.absolute_path) or "(top level)"
        more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise ReportError(f"{source}: does not match {schema_path.name} at '{where}': {error.message}{more}")


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_json(path: Path, data) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file in the same folder and ``os.replace``."""
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def read_json(path: Path, what: str = "report"):
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ReportError(f"{path}: {what} not found") from None
    except OSError as error:
        raise ReportError(f"{path}: cannot read {what}: {error.strerror}") from error
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ReportError(f"{path}: corrupt {what}, not valid JSON: {error}") from error


def write_report(report: dict, path: Path) -> Path:
    """Validate ``report`` and write it atomically to ``path``."""
    validate(report, RUN_REPORT_SCHEMA, path)
    atomic_write_json(path, report)
    return Path(path)


def read_report(path: Path) -> dict:
    """The run report at ``path``, validated (raises :class:`ReportError` naming the file)."""
    data = read_json(path)
    validate(data, RUN_REPORT_SCHEMA, path)
    return data


# ------------------------------------------------------------------ provenance
def config_hash(data) -> str:
    """First 16 hex digits of the sha256 of ``data``'s canonical JSON (sorted keys)."""
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def code_version(root: Path | None = None) -> str:
    """The git commit of the code (``git rev-parse HEAD`` in the package's folder), or "unknown"."""
    root = Path(root) if root else Path(__file__).resolve().parents[1]
    git = shutil.which("git")
    if git is None:
        return "unknown"
    try:
        out = subprocess.run([git, "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=PROBE_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    commit = out.stdout.strip()
    return commit if out.returncode == 0 and len(commit) == 40 else "unknown"


def cpu_model() -> str:
    """The CPU model name from ``/proc/cpuinfo`` (Linux), else ``platform.processor()``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "hardware", "cpu model")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def gpu_name() -> str | None:
    """The first CUDA device's name (torch, when already imported, else ``nvidia-smi``), or None."""
    torch = sys.modules.get("torch")
    if torch is not None:
        try:
            if torch.cuda.is_available():
                return str(torch.cuda.get_device_name(0))
        except RuntimeError:  # a broken CUDA install: no usable GPU
            pass
    smi = shutil.which("nvidia-smi")
    if smi is None:
        return None
    try:
        out = subprocess.run([smi, "--query-gpu=name", "--format=csv,noheader"], capture_output=True, text=True,
                             timeout=PROBE_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    names = [line.strip() for line in out.stdout.splitlines() if line.strip()]
    return names[0] if out.returncode == 0 and names else None


def hardware() -> dict:
    """cpu model, threads (usable CPUs), gpu name or None, platform string."""
    try:
        threads = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        threads = os.cpu_count() or 1
    return {"cpu": cpu_model(), "threads": threads, "gpu": gpu_name(), "platform": platform.platform()}


def now_iso() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
