"""Benchmark profiles (``manifests/profiles/benchmark/<name>.toml``): evaluation sizes and the
dataset rendered when no ``--data`` is given.

The profile's name is also handed to each method (``TrainData.profile``), which reads its
own training profile of that name (StrobeNet and the baselines keep theirs under
``manifests/profiles/``); for ``mean-shape`` a profile only sets the evaluation sizes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from benchmark.metrics import MetricsConfig
from datagen.categories import manifests_dir

VIEW_MODES = ("stroboscope", "same_pose")
_EVAL_KEYS = {"iou_points", "chamfer_points", "mesh_resolution", "max_samples", "view_mode", "winding"}


def profiles_dir() -> Path:
    """The folder of benchmark profiles (follows ``$STROBENET_MANIFESTS`` like every manifest)."""
    return manifests_dir() / "profiles" / "benchmark"


@dataclass(frozen=True)
class Profile:
    """name; description; metrics: evaluation sizes; max_samples: test samples per category and view
    count (0 = all); view_mode: how views are drawn (``MultiViewDataset`` modes); data: datagen
    ``RenderConfig`` fields for the dataset rendered without ``--data``; path: the file."""

    name: str
    description: str
    metrics: MetricsConfig
    max_samples: int = 0
    view_mode: str = "stroboscope"
    data: dict = field(default_factory=dict)
    path: Path | None = None

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return {"name": self.name, "metrics": asdict(self.metrics), "max_samples": self.max_samples,
                "view_mode": self.view_mode}


def profile_names() -> list[str]:
    return sorted(p.stem for p in profiles_dir().glob("*.toml"))


def load_profile(name: str) -> Profile:
    """The profile called ``name``; an unknown name lists the valid ones; a malformed file names the field."""
    path = profiles_dir() / f"{name}.toml"
    if not path.is_file():
        raise ValueError(f"Unknown profile {name!r}. Valid values are: {', '.join(profile_names()) or '(none)'}"
                         f" (files in {profiles_dir()})")
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from error
    evaluation = table.get("eval", {})
    if not isinstance(evaluation, dict):
        raise ValueError(f"{path}: field 'eval': expected a table, got {evaluation!r}")
    unknown = set(evaluation) - _EVAL_KEYS
    if unknown:
        raise ValueError(f"{path}: field 'eval': unknown key(s) {sorted(unknown)}; valid keys are {sorted(_EVAL_KEYS)}")
    metric_fields = {k: evaluation[k] for k in ("iou_points", "chamfer_points", "mesh_resolution", "winding")
                     if k in evaluation}
    try:
        metrics = MetricsConfig(**metric_fields)
    except ValueError as error:
        raise ValueError(f"{path}: field 'eval': {error}") from error
    max_samples = evaluation.get("max_samples", 0)
    if isinstance(max_samples, bool) or not isinstance(max_samples, int) or max_samples < 0:
        raise ValueError(f"{path}: field 'eval.max_samples': expected an integer >= 0 (0 = all), got {max_samples!r}")
    view_mode = evaluation.get("view_mode", "stroboscope")
    if view_mode not in VIEW_MODES:
        raise ValueError(f"{path}: field 'eval.view_mode': expected one of {', '.join(VIEW_MODES)}, got {view_mode!r}")
    data = table.get("data", {})
    if not isinstance(data, dict):
        raise ValueError(f"{path}: field 'data': expected a table of datagen render config fields, got {data!r}")
    description = table.get("description", "")
    return Profile(name, str(description), metrics, max_samples, view_mode, data, path)
