"""``mean-shape``: the floor baseline every real method must beat.

Its prediction ignores the images: the category's average occupancy over the training
split, meshed by marching cubes at a level: inside where at least that fraction of the training
shapes are. By default (``tune_level``) the level is the one of :data:`LEVELS` whose mesh has the
best mean IoU with the training shapes themselves (at the grid nodes): for thin shapes such as
laptops the 0.5 majority is nearly empty (measured on the `cpu` benchmark laptops: 6 of 64^3
nodes, IoU 0.0), which makes a floor no method can fail to beat. ``tune_level=false`` keeps
``level``. The average is taken on an R^3 grid of the reconstruction volume, from the
ground-truth meshes recomputed from the stored parts (inside by winding number,
:mod:`benchmark.ground_truth`):

- ``setting="canonical"``: over every training instance at its canonical articulation,
  in the padded NOCS cube;
- ``setting="input"``: over every training (instance, pose) shape, in the category's posed
  volume (it cannot see the articulation, so it predicts the average pose).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from benchmark.ground_truth import canonical_mesh, posed_mesh
from benchmark.meshing import grid_points, mesh_from_grid
from benchmark.methods import Method, Prediction, TrainData, View, register_method
from benchmark.metrics.iou import inside

FIT_FILE = "mean_shape.npz"
#: The mean occupancy is a multiple of 1/n over n training shapes, so with an even n many grid
#: nodes sit exactly on the 0.5 level, which marching cubes counts as outside. A node is inside when
#: AT LEAST ``level`` of the shapes are (a majority vote with ties inside): the surface is extracted
#: this far below ``level``. Measured on a 6-instance laptop set: IoU 24.8% with ties inside, 4.2%
#: with ties outside (a few slivers of the base survive).
TIE_EPSILON = 1e-6
#: Levels tried with ``tune_level``.
LEVELS = tuple(round(0.05 * k, 2) for k in range(1, 11))


@dataclass(frozen=True)
class MeanShapeConfig:
    """resolution: grid nodes per axis over the volume (>= 2; 64 = ~0.017 NOCS units in the padded cube);
    level: a node is inside where at least this fraction (0..1) of the training shapes are inside;
    tune_level: instead choose the level of :data:`LEVELS` that fits the training shapes best."""

    resolution: int = 64
    level: float = 0.5
    tune_level: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.resolution, bool) or not isinstance(self.resolution, int) or self.resolution < 2:
            raise ValueError(f"resolution must be an integer >= 2, got {self.resolution!r}")
        if not 0.0 < float(self.level) < 1.0:
            raise ValueError(f"level must be in (0, 1), got {self.level!r}")


@register_method("mean-shape")
class MeanShape(Method):
    """The category's mean training shape, whatever the views."""

    config_class = MeanShapeConfig
    uses_images = False
    setting_specific_fit = True
    description = "floor baseline: the category's mean training occupancy, images ignored"

    def __init__(self) -> None:
        self.level: float | None = None
        self.mean: np.ndarray | None = None
        self.volume: tuple[np.ndarray, np.ndarray] | None = None
        self.mesh = None
        self.shapes = 0

    def fit(self, train_data: TrainData, config: MeanShapeConfig, out_dir: Path) -> None:
        dataset, category = train_data.dataset, train_data.category
        keys = dataset.instances(category, train_data.split)
        if not keys:
            raise ValueError(f"{dataset.root}: no {train_data.split} instances of {category!r} to average")
        volume = dataset.volume(category, posed=train_data.setting == "input")
        points = grid_points(volume, config.resolution)
        total = np.zeros(len(points))
        packed = []  # every shape's inside nodes, bit-packed, to tune the level on
        for key in keys:
            record = dataset.instance(*key)
            meshes = ([canonical_mesh(record)] if train_data.setting == "canonical"
                      else [posed_mesh(record, t) for t in range(record.num_poses)])
            for mesh in meshes:
                occupied = inside(mesh, points)
                total += occupied
                packed.append(np.packbits(occupied))
        shapes = len(packed)
        mean = (total / shapes).astype(np.float32)
        level = tune_level(mean, packed, config.level) if config.tune_level else config.level
        mean = mean.reshape((config.resolution,) * 3)
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        tmp = out_dir / f".{FIT_FILE}.tmp-{os.getpid()}.npz"
        np.savez_compressed(tmp, mean=mean, low=volume[0], high=volume[1], shapes=shapes, level=level,
                            config=json.dumps(asdict(config)))
        os.replace(tmp, out_dir / FIT_FILE)
        self._set(mean, volume, level, shapes)

    def load(self, train_data: TrainData, config: MeanShapeConfig, out_dir: Path) -> None:
        path = Path(out_dir) / FIT_FILE
        try:
            with np.load(path) as data:
                mean, low, high = data["mean"], data["low"], data["high"]
                shapes, saved, level = int(data["shapes"]), json.loads(str(data["config"])), float(data["level"])
        except FileNotFoundError:
            raise ValueError(f"{path}: missing; the fit in {out_dir} is incomplete (delete the folder to refit)") from None
        except (OSError, KeyError, ValueError, EOFError) as error:
            raise ValueError(f"{path}: corrupt mean-shape fit ({type(error).__name__}: {error}); "
                             f"delete {out_dir} to refit") from error
        if saved != asdict(config) or mean.shape != (config.resolution,) * 3:
            raise ValueError(f"{path}: fitted with config {saved}, not {asdict(config)}; delete {out_dir} to refit")
        self._set(mean, (low, high), level, shapes)

    @property
    def fitted(self) -> dict:
        return {"level": self.level, "shapes": self.shapes}

    def _set(self, mean: np.ndarray, volume, level: float, shapes: int) -> None:
        self.mean, self.volume, self.shapes, self.level = mean, volume, shapes, level
        self.mesh = mesh_from_grid(mean, volume, level - TIE_EPSILON)

    def predict(self, views: list[View]) -> Prediction:
        if self.mesh is None:
            raise RuntimeError("mean-shape: predict() before fit() or load()")
        return Prediction(mesh=self.mesh.copy())


def tune_level(mean: np.ndarray, packed: list[np.ndarray], default: float) -> float:
    """The level of :data:`LEVELS` whose inside nodes (mean >= level) have the best mean IoU with
    the shapes' inside nodes (``packed``: np.packbits of each shape's nodes); ties go to the level
    nearest ``default``."""
    scores = np.zeros(len(LEVELS))
    predictions = [mean >= level - TIE_EPSILON for level in LEVELS]
    for bits in packed:
        shape = np.unpackbits(bits, count=len(mean)).astype(bool)
        for i, pred in enumerate(predictions):
            union = np.count_nonzero(pred | shape)
            scores[i] += np.count_nonzero(pred & shape) / union if union else 0.0
    best = scores.max()
    tied = [level for level, score in zip(LEVELS, scores, strict=True) if score >= best - 1e-12]
    return float(min(tied, key=lambda level: abs(level - default)))
