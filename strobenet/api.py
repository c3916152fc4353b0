"""The small Python API other packages (the benchmark) use.

>>> model = load_model("runs/laptop/model.pt")          # doctest: +SKIP
>>> rec = model.reconstruct([{"rgb": rgb0}, {"rgb": rgb1}])   # (3, H, W) float [0, 1]
>>> rec.mesh_canonical, rec.points, rec.part_ids, rec.joints  # NOCS frame
>>> rec.repose([0.3])                                     # radians / NOCS units vs canonical

A checkpoint is a file written by ``strobenet train`` (``model.pt``, or a stage's
``checkpoint.pt``) or a run folder holding one; it is read with ``weights_only=True``.
"""

from __future__ import annotations

from pathlib import Path

import torch

from strobenet.config import StrobeNetConfig
from strobenet.model import StrobeNet
from strobenet.reconstruction import Reconstruction
from training.loop import CHECKPOINT_NAME, load_checkpoint, save_checkpoint

#: ``format`` entry of a final model file (``model.pt``).
MODEL_FORMAT = "strobenet-model-1"
MODEL_NAME = "model.pt"
#: Stage folders of a run, latest first (where a run folder's weights are looked for).
STAGE_FOLDERS = ("union", "end_to_end", "stage1")

__all__ = ["load_model", "save_model", "resolve_checkpoint", "Reconstruction", "StrobeNet", "MODEL_NAME"]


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
