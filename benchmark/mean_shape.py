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

It is the floor of the joint and part metrics too: its joints are the training instances'
mean canonical joints (axes sign-aligned with the first instance's and averaged, pivots averaged
and moved to the point of the mean axis nearest the cube centre), its joint values the mean of
every training (instance, pose) value, and each face of its mesh is labelled with the part that
most training shapes have at the nearest grid node inside them (a node inside a shape votes for
the part whose surface is nearest).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from benchmark.ground_truth import (
    canonical_joint_labels,
    canonical_part_meshes,
    merge,
    posed_part_meshes,
)
from benchmark.meshing import grid_points, mesh_from_grid
from benchmark.methods import Method, Prediction, TrainData, View, register_method
from benchmark.metrics.chamfer import sample_surface
from benchmark.metrics.iou import inside
from benchmark.metrics.parts import face_parts_from_vertices
from datagen.frames import JointLabel
from datagen.kinematics import closest_point_on_line
from datagen.seeding import rng_for

FIT_FILE = "mean_shape.npz"
#: Version of what FIT_FILE holds: 2 adds the part votes and the mean joints. An older fit is
#: fitted again (``load`` raises NotImplementedError, which the harness answers by refitting).
FIT_FORMAT = 2
#: Surface points sampled per part of each training shape to find the part nearest a grid node
#: (~0.015 NOCS units apart on a laptop lid, the 64^3 grid's spacing).
PART_LABEL_POINTS = 5000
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
    predicts_joints = True
    predicts_parts = True
    description = "floor baseline: the category's mean training occupancy, images ignored"

    def __init__(self) -> None:
        self.level: float | None = None
        self.mean: np.ndarray | None = None
        self.volume: tuple[np.ndarray, np.ndarray] | None = None
        self.mesh = None
        self.shapes = 0
        self.part_votes: np.ndarray | None = None
        self.face_parts: np.ndarray | None = None
        self.joints: list[JointLabel] = []
        self.joint_values = np.zeros(0)

    def fit(self, train_data: TrainData, config: MeanShapeConfig, out_dir: Path) -> None:
        dataset, category = train_data.dataset, train_data.category
        keys = dataset.instances(category, train_data.split)
        if not keys:
            raise ValueError(f"{dataset.root}: no {train_data.split} instances of {category!r} to average")
        volume = dataset.volume(category, posed=train_data.setting == "input")
        points = grid_points(volume, config.resolution)
        total = np.zeros(len(points))
        packed = []  # every shape's inside nodes, bit-packed, to tune the level on
        first = dataset.instance(*keys[0])
        votes = np.zeros((len(points), first.num_parts), dtype=np.uint16)
        rng = rng_for(train_data.seed, "mean-shape-parts", category)
        canonical_joints, values = [], []
        for key in keys:
            record = dataset.instance(*key)
            canonical_joints.append(canonical_joint_labels(record))
            values += [[label.value for label in record.joint_labels(t)] for t in range(record.num_poses)]
            shapes = ([canonical_part_meshes(record)] if train_data.setting == "canonical"
                      else [posed_part_meshes(record, t) for t in range(record.num_poses)])
            for parts in shapes:
                occupied = inside(merge(parts), points)
                total += occupied
                packed.append(np.packbits(occupied))
                votes[np.flatnonzero(occupied), nearest_part(parts, points[occupied], rng)] += 1
        shapes = len(packed)
        mean = (total / shapes).astype(np.float32)
        level = tune_level(mean, packed, config.level) if config.tune_level else config.level
        mean = mean.reshape((config.resolution,) * 3)
        joints = mean_joints(canonical_joints)
        joint_values = np.mean(np.asarray(values, dtype=np.float64).reshape(len(values), -1), axis=0)
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        tmp = out_dir / f".{FIT_FILE}.tmp-{os.getpid()}.npz"
        np.savez_compressed(tmp, mean=mean, low=volume[0], high=volume[1], shapes=shapes, level=level,
                            config=json.dumps(asdict(config)), format=FIT_FORMAT, part_votes=votes,
                            joint_pivot=np.array([j.pivot for j in joints]).reshape(-1, 3),
                            joint_axis=np.array([j.axis for j in joints]).reshape(-1, 3), joint_values=joint_values,
                            joints=json.dumps([[j.name, j.type, j.parent, j.child] for j in joints]))
        os.replace(tmp, out_dir / FIT_FILE)
        self._set(mean, volume, level, shapes, votes, joints, joint_values)

    def load(self, train_data: TrainData, config: MeanShapeConfig, out_dir: Path) -> None:
        path = Path(out_dir) / FIT_FILE
        try:
            with np.load(path) as data:
                if "format" not in data or int(data["format"]) < FIT_FORMAT:
                    raise NotImplementedError(f"{path}: a mean-shape fit without part votes and joints "
                                              f"(before format {FIT_FORMAT})")
                mean, low, high = data["mean"], data["low"], data["high"]
                shapes, saved, level = int(data["shapes"]), json.loads(str(data["config"])), float(data["level"])
                votes, values = data["part_votes"], data["joint_values"]
                joints = [JointLabel(name, kind, pivot, axis, 0.0, int(parent), int(child))
                          for (name, kind, parent, child), pivot, axis in zip(
                              json.loads(str(data["joints"])), data["joint_pivot"], data["joint_axis"], strict=True)]
        except FileNotFoundError:
            raise ValueError(f"{path}: missing; the fit in {out_dir} is incomplete (delete the folder to refit)") from None
        except (OSError, KeyError, ValueError, EOFError) as error:
            raise ValueError(f"{path}: corrupt mean-shape fit ({type(error).__name__}: {error}); "
                             f"delete {out_dir} to refit") from error
        if saved != asdict(config) or mean.shape != (config.resolution,) * 3:
            raise ValueError(f"{path}: fitted with config {saved}, not {asdict(config)}; delete {out_dir} to refit")
        self._set(mean, (low, high), level, shapes, votes, joints, values)

    @property
    def fitted(self) -> dict:
        return {"level": self.level, "shapes": self.shapes}

    def _set(self, mean: np.ndarray, volume, level: float, shapes: int, part_votes: np.ndarray | None = None,
             joints: list[JointLabel] | None = None, joint_values: np.ndarray | None = None) -> None:
        self.mean, self.volume, self.shapes, self.level = mean, volume, shapes, level
        self.mesh = mesh_from_grid(mean, volume, level - TIE_EPSILON)
        self.part_votes = part_votes
        self.joints = list(joints or [])
        self.joint_values = np.zeros(len(self.joints)) if joint_values is None else np.asarray(joint_values)
        self.face_parts = None
        if part_votes is not None:
            vertex_parts = vertex_parts_from_votes(self.mesh.vertices, part_votes, volume, mean.shape[0])
            self.face_parts = face_parts_from_vertices(self.mesh.faces, vertex_parts)

    def predict(self, views: list[View]) -> Prediction:
        if self.mesh is None:
            raise RuntimeError("mean-shape: predict() before fit() or load()")
        return Prediction(mesh=self.mesh.copy(), parts=None if self.face_parts is None else self.face_parts.copy(),
                          joints=list(self.joints), joint_values=self.joint_values.copy())


def nearest_part(parts: list, points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N,) index (0-based) of the part mesh of ``parts`` whose surface is nearest each point (N, 3)."""
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    samples, owners = [], []
    for k, mesh in enumerate(parts):
        if len(mesh.faces):
            samples.append(sample_surface(mesh, PART_LABEL_POINTS, rng))
            owners.append(np.full(PART_LABEL_POINTS, k))
    _, nearest = cKDTree(np.concatenate(samples)).query(points)
    return np.concatenate(owners)[nearest]


def vertex_parts_from_votes(vertices: np.ndarray, votes: np.ndarray, volume, resolution: int) -> np.ndarray:
    """(V,) part id (1 = base) of each vertex: the most-voted part of the nearest grid node that has votes."""
    from scipy.spatial import cKDTree

    voted = np.flatnonzero(votes.sum(axis=1) > 0)
    if len(vertices) == 0 or len(voted) == 0:
        return np.ones(len(vertices), dtype=np.int64)
    nodes = grid_points(volume, resolution)[voted]
    _, nearest = cKDTree(nodes).query(np.asarray(vertices, dtype=np.float64))
    return votes[voted[nearest]].argmax(axis=1).astype(np.int64) + 1


def mean_joints(instances: list[list[JointLabel]]) -> list[JointLabel]:
    """The mean of each joint over ``instances`` (each a list of canonical joints in the same order):
    axes sign-aligned with the first instance's, averaged and normalised; pivots averaged, and for
    revolute joints moved to the mean axis's point nearest the cube centre."""
    out = []
    for k, first in enumerate(instances[0]):
        axes = np.array([joints[k].axis for joints in instances], dtype=np.float64)
        axes *= np.where(axes @ first.axis < 0, -1.0, 1.0)[:, None]
        axis = axes.mean(axis=0)
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.asarray(first.axis, dtype=np.float64)
        pivot = np.mean([joints[k].pivot for joints in instances], axis=0)
        if first.type == "revolute":
            pivot = closest_point_on_line(pivot, axis, np.full(3, 0.5))
        out.append(JointLabel(first.name, first.type, pivot, axis, 0.0, first.parent, first.child))
    return out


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
