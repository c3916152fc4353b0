"""What the benchmark calls: load a trained OccNet-C / OccNet-F and reconstruct meshes from views.

    model = load_model("runs/occnet_c_v2/checkpoint.pt")
    model.num_views                    # 2: give exactly this many views
    mesh = model.reconstruct([{"rgb": rgb0}, {"rgb": rgb1}])   # rgb: (3, H, W) float in [0, 1]
    mesh                               # trimesh.Trimesh, NOCS frame

``model.target`` says which shape the mesh shows: "canonical" (OccNet-C: the canonical
articulation, in the padded NOCS cube) or "posed" (OccNet-F: the articulation of the first
view given, in the category's posed volume ``model.volume``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
import trimesh

from baselines.mesh import extract_mesh
from baselines.occnet import OccNet, OccNetConfig, ViewCountError

#: The paper's (and OccNet's) surface level, an occupancy probability.
ISO_LEVEL = 0.5


class OccNetReconstructor:
    """A trained OccNet for inference (eval mode, no gradients).

    name: the method ("occnet-c" or "occnet-f"); num_views: V, the only number of views accepted;
    target: "canonical" or "posed"; volume: (low (3,), high (3,)) NOCS box meshes are extracted in;
    resolution: grid points along the box's longest side; query_batch: points per decoder call;
    level: the occupancy probability the mesh surface is taken at.
    """

    def __init__(self, model: OccNet, volume, resolution: int, query_batch: int = 65536,
                 device: str | torch.device = "cpu", step: int | None = None, level: float = ISO_LEVEL):
        self.model = model.to(device).eval()
        self.device = torch.device(device)
        self.name = model.config.method
        self.num_views = model.num_views
        self.target = model.target
        low, high = (np.asarray(v, dtype=np.float64) for v in volume)
        self.volume = (low, high)
        self.resolution = int(resolution)
        self.query_batch = int(query_batch)
        self.step = step
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must be a probability in (0, 1), got {level}")
        self.level = float(level)

    def __repr__(self) -> str:
        return (f"OccNetReconstructor({self.name!r}, num_views={self.num_views}, target={self.target!r}, "
                f"resolution={self.resolution}, level={self.level}, step={self.step})")

    def _images(self, views: Sequence[dict]) -> torch.Tensor:
        if isinstance(views, dict) or not isinstance(views, Sequence):
            raise ValueError(f"expected a list of view dicts with 'rgb', got {type(views).__name__}")
        if len(views) != self.num_views:
            self.model.check_views(len(views))
        images = []
        for i, view in enumerate(views):
            if not isinstance(view, dict) or "rgb" not in view:
                raise ValueError(f"view {i}: expected a dict with 'rgb' of shape (3, H, W), got {type(view).__name__}")
            rgb = torch.as_tensor(np.asarray(view["rgb"]), dtype=torch.float32)
            if rgb.ndim != 3 or rgb.shape[0] != 3:
                raise ValueError(f"view {i}: expected rgb of shape (3, H, W), got {tuple(rgb.shape)}")
            if images and rgb.shape != images[0].shape:
                raise ValueError(f"view {i}: rgb of shape {tuple(rgb.shape)} differs from view 0's "
                                 f"{tuple(images[0].shape)}")
            images.append(rgb)
        return torch.stack(images)[None].to(self.device)

    @torch.no_grad()
    def code(self, views: Sequence[dict]) -> torch.Tensor:
        """The fused code (1, c_dim) of ``views`` (exactly ``num_views`` dicts with "rgb")."""
        return self.model.encode(self._images(views))

    @torch.no_grad()
    def occupancy_logits(self, views: Sequence[dict], points: np.ndarray) -> np.ndarray:
        """Occupancy logits (N,) float32 at ``points`` (N, 3) NOCS frame (> 0 means inside)."""
        points = np.asarray(points, dtype=np.float32)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"expected points of shape (N, 3), got {points.shape}")
        code = self.code(views)
        return self.logits_for_code(code, points)

    @torch.no_grad()
    def logits_for_code(self, code: torch.Tensor, points: np.ndarray) -> np.ndarray:
        """Occupancy logits (N,) float32 at ``points`` (N, 3) float32, NOCS frame, for a fused ``code``
        of :meth:`code` (query one code at many point sets without encoding the views again)."""
        out = np.empty(len(points), dtype=np.float32)
        for start in range(0, len(points), self.query_batch):
            chunk = torch.from_numpy(np.ascontiguousarray(points[start:start + self.query_batch])).to(self.device)
            out[start:start + len(chunk)] = self.model.decode(chunk[None], code)[0].cpu().numpy()
        return out

    @torch.no_grad()
    def reconstruct(self, views: Sequence[dict]) -> trimesh.Trimesh:
        """Mesh (NOCS frame) of the shape seen in ``views``: marching cubes at probability ``level``
        (0.5, or the one ``baselines.calibrate`` chose) over ``volume`` on a grid of ``resolution``
        points along its longest side. Empty when the network predicts no occupied point."""
        code = self.code(views)
        offset = float(np.log(self.level / (1.0 - self.level)))  # the level as a logit: 0 at 0.5
        return extract_mesh(lambda p: self.logits_for_code(code, p) - offset, *self.volume, self.resolution,
                            self.query_batch)


def load_model(checkpoint: str | Path, device: str = "cpu", *, untrained: bool = False,
               level: float | None = None) -> OccNetReconstructor:
    """An :class:`OccNetReconstructor` from a checkpoint of ``python -m baselines.train``.

    The checkpoint is read with ``weights_only=True``; its saved run config rebuilds the network,
    the volume and the mesh resolution. The mesh level is ``level``, else the one stored beside the
    checkpoint by ``baselines.calibrate`` (``calibration.json``), else 0.5. ``untrained=True``
    keeps the architecture but re-initialises the weights from the run's seed: the reference an
    untrained model scores (at 0.5 unless ``level`` is given).
    """
    from baselines.calibrate import read_level
    from training.loop import load_checkpoint

    state = load_checkpoint(checkpoint, map_location=device)
    config = state.get("config", {})
    if "model" not in config or "volume" not in config:
        raise ValueError(f"{checkpoint}: not an OccNet baseline checkpoint (its config has no 'model'/'volume'; "
                         "was it written by `python -m baselines.train`?)")
    model_config = OccNetConfig.from_dict(config["model"])
    torch.manual_seed(int(config.get("train", {}).get("seed", 0)))
    model = OccNet(model_config)
    if not untrained:
        model.load_state_dict(state["model"])
    profile = config.get("profile", {})
    if level is None:
        level = (None if untrained else read_level(checkpoint)) or ISO_LEVEL
    return OccNetReconstructor(model, config["volume"], profile.get("mesh_resolution", 128),
                               profile.get("query_batch", 65536), device,
                               step=0 if untrained else int(state.get("step", 0)), level=level)


__all__ = ["OccNetReconstructor", "ViewCountError", "load_model"]
