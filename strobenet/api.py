"""The small Python API other packages (the benchmark) use.

>>> model = load_model("runs/laptop/model.pt")          # doctest: +SKIP
>>> rec = model.reconstruct([{"rgb": rgb0}, {"rgb": rgb1}])   # (3, H, W) float [0, 1]
>>> rec.mesh_canonical, rec.points, rec.part_ids, rec.joints  # NOCS frame
>>> rec.repose([0.3])                                     # radians / NOCS units vs canonical

A checkpoint is a file written by ``strobenet train`` (``model.pt``, or a stage's
``checkpoint.pt``) or a run folder holding one; it is read with ``weights_only=True``.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, fields
from pathlib import Path

import torch

from strobenet.config import Profile, StrobeNetConfig
from strobenet.model import StrobeNet
from strobenet.reconstruction import Reconstruction
from training.loop import CHECKPOINT_NAME, load_checkpoint, save_checkpoint

#: ``format`` entry of a final model file (``model.pt``).
MODEL_FORMAT = "strobenet-model-1"
MODEL_NAME = "model.pt"
#: Stage folders of a run, latest first (where a run folder's weights are looked for).
STAGE_FOLDERS = ("union", "end_to_end", "stage1")

__all__ = ["load_model", "save_model", "resolve_checkpoint", "check_trained_as", "Reconstruction", "StrobeNet",
           "MODEL_NAME"]


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint file from a file or a run folder (``model.pt``, else the latest stage's)."""
    path = Path(path)
    if path.is_dir():
        for candidate in (path / MODEL_NAME, *(path / s / CHECKPOINT_NAME for s in STAGE_FOLDERS)):
            if candidate.is_file():
                return candidate
        raise ValueError(f"{path}: no {MODEL_NAME} or stage checkpoint in this folder; is it a strobenet run?")
    if not path.is_file():
        raise ValueError(f"checkpoint {path} does not exist")
    return path


def save_model(path: str | Path, model: StrobeNet, run: dict | None = None) -> Path:
    """Write ``model`` (weights, config, run provenance) atomically to ``path``."""
    path = Path(path)
    state = {"format": MODEL_FORMAT, "config": model.config.to_dict(), "run": run or {},
             "model": {k: v.detach().cpu() for k, v in model.state_dict().items()}}
    save_checkpoint(path, state)
    return path


def load_model(checkpoint: str | Path, device: str | torch.device = "cpu") -> StrobeNet:
    """A trained :class:`StrobeNet` in eval mode (``model.reconstruct(views)`` -> :class:`Reconstruction`)."""
    path = resolve_checkpoint(checkpoint)
    state = load_checkpoint(path, map_location="cpu")
    if not isinstance(state, dict) or "model" not in state or "config" not in state:
        raise ValueError(f"{path}: not a strobenet checkpoint (no model weights and config)")
    config_dict = state["config"]
    if state.get("format") != MODEL_FORMAT:  # a training-harness checkpoint: config["model"]
        config_dict = config_dict.get("model") if isinstance(config_dict, dict) else None
        if not isinstance(config_dict, dict) or "category" not in config_dict:
            raise ValueError(f"{path}: not a strobenet checkpoint (its config has no strobenet model); "
                             "was it written by another method?")
    try:
        config = StrobeNetConfig.from_dict(config_dict)
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a strobenet checkpoint of this version: {error}") from error
    model = StrobeNet(config)
    try:
        model.load_state_dict(state["model"])
    except RuntimeError as error:
        raise ValueError(f"{path}: weights do not fit the model of its config: {str(error).splitlines()[0]}") from error
    model.run_info = state.get("run", {})
    return model.to(device).eval()


def check_trained_as(model: StrobeNet, where: str | Path, *, profile: str, settings: dict, category: str,
                     data_config_hash: str, views: int, seed: int, ablation: str | None,
                     ignore: tuple[str, ...] = (), overrides: dict | None = None) -> None:
    """Raise ValueError, naming the field, unless ``model`` (from :func:`load_model` of ``where``)
    was trained as ``strobenet train`` would train it now with these arguments: the profile
    ``profile`` whose file holds ``settings`` (resolved as training resolves it; ``ignore``: its
    fields applied after training, not part of it), the ``--set`` ``overrides`` (none by default)
    over it, on a dataset of
    recipe ``data_config_hash`` (``datagen.config.RenderConfig.hash``), ``category``, ``views``,
    ``seed`` and ``ablation``. A profile field the record lacks (a model from before the field
    existed) counts as its default, which is what that training used."""
    run = getattr(model, "run_info", None) or {}
    if not run.get("profile") or not run.get("data"):
        raise ValueError(f"{where}: field 'run': the model has no training record (profile, data); it cannot "
                         "stand for a fit")
    if run.get("init_from"):
        start = run["init_from"].get("path") if isinstance(run["init_from"], dict) else run["init_from"]
        raise ValueError(f"{where}: field 'run.init_from': the model was trained on from the weights of {start}; "
                         "this fit trains from scratch")
    normal = lambda value: json.loads(json.dumps(value, default=str))  # noqa: E731  tuples and lists alike
    wanted = normal(Profile.from_dict(profile, settings).to_dict())  # settings already hold the overrides
    defaults = {f.name: normal(f.default if f.default is not MISSING else f.default_factory())
                for f in fields(Profile) if f.default is not MISSING or f.default_factory is not MISSING}
    recorded = normal(run["profile"])
    for key in sorted((set(wanted) | set(recorded)) - set(ignore)):
        have = recorded.get(key, defaults.get(key))
        if have != wanted.get(key, defaults.get(key)):
            raise ValueError(f"{where}: field 'run.profile.{key}': the model was trained with {have!r}, the "
                             f"{profile!r} profile now has {wanted.get(key)!r}")
    expected = {"profile_overrides": dict(overrides or {}), "data.config_hash": data_config_hash, "data.category": category,
                "data.views": views, "seed": seed, "ablation": ablation}
    for key, value in expected.items():
        have = run
        for part in key.split("."):
            have = have.get(part) if isinstance(have, dict) else None
        if normal(have) != normal(value):
            raise ValueError(f"{where}: field 'run.{key}': the model was trained with {have!r}, this fit is of "
                             f"{value!r}")
