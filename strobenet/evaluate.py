"""``strobenet evaluate``: a trained model on a dataset split, against an untrained model and the mean shape.

Metrics (NOCS frame, ``shared/METHOD.md``):

- **NOCS L2**: mean Euclidean distance between predicted and true NOCS over the true
  foreground pixels of every view (at the network's image size).
- **mask IoU**: per view, |pred & true| / |pred | true| with pred = sigmoid(logit) > 0.5; mean.
- **reconstruction IoU** (canonical): ``points`` uniform samples of the padded canonical cube
  (fixed per instance); truth = inside the instance's stored part meshes moved to the canonical
  articulation (per part, ``datagen.occupancy.inside_parts``: ray parity on watertight parts,
  winding number otherwise); prediction = inside the reconstructed mesh by generalised winding
  number (so open meshes work); an empty mesh scores 0. The mesh is the model's surface at its
  ``mesh_threshold`` (0.5 unless calibrated on training items, ``strobenet.calibrate``);
  ``iou_function`` scores the occupancy function itself at that level at the same points and
  ``iou_function_05`` at the paper's 0.5.
- **input-articulation IoU**: the same in the category's posed volume against the shape in the
  first view's articulation, the reconstruction re-posed by rigid skinning with its own joint
  estimate for that view.
- **joints**: angle between predicted and true axis (degrees, sign-free), distance between the
  axis lines' points nearest the cube centre, error of each view's joint value.

Baselines: ``untrained`` (the same architecture, freshly initialised with the run's seed) and
``mean_shape``: the training instances' canonical occupancy averaged on a grid, > 0.5
(``iou_mean_shape``); for thin categories such as laptops the average rarely reaches 0.5 and
that shape is nearly empty, so ``iou_mean_shape_tuned`` also thresholds it at the level that
maximises the mean IoU over the *training* instances (a stronger floor; the level is reported).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np
import torch

from datagen.cli_common import user_errors
from datagen.frames import (
    JointLabel,
    articulate_points,
    canonicalize_points,
    part_motions,
    repose_labels,
)

#: Uniform evaluation points per shape (METHOD.md: 100k by default).
DEFAULT_POINTS = 100_000
#: Samples per axis of the grid the mean shape is averaged on.
MEAN_SHAPE_RESOLUTION = 64
#: Levels tried for the tuned mean shape, and uniform points per training instance to tune it.
MEAN_SHAPE_LEVELS = tuple(round(x, 2) for x in np.arange(0.05, 0.51, 0.05))
MEAN_SHAPE_TUNING_POINTS = 20_000


# --------------------------------------------------------------------------- ground truth
def canonical_labels(labels: Sequence[JointLabel], num_parts: int) -> list[JointLabel]:
    """Joint labels of a pose -> the same joints at the canonical articulation (value 0):
    a child's pivot and axis moved back by its parent's motion."""
    motions = part_motions(labels, num_parts)
    out = []
    for label in labels:
        undo = np.linalg.inv(motions[label.parent - 1])
        pivot = undo[:3, :3] @ label.pivot + undo[:3, 3]
        axis = undo[:3, :3] @ label.axis
        out.append(JointLabel(label.name, label.type, pivot, axis / np.linalg.norm(axis), 0.0, label.parent,
                              label.child))
    return out


@dataclass
class TruthShape:
    """An instance's part meshes in the NOCS frame at the canonical articulation, with the
    canonical joints (to pose them), for inside tests."""

    meshes: list
    joints: list[JointLabel]

    def posed(self, labels: Sequence[JointLabel]) -> list:
        """The part meshes posed as ``labels`` (a pose's joint labels)."""
        out = []
        num = len(self.meshes)
        for pid, mesh in enumerate(self.meshes, start=1):
            moved = mesh.copy()
            moved.vertices = articulate_points(mesh.vertices, np.full(len(mesh.vertices), pid), labels, num)
            out.append(moved)
        return out


def truth_shape(record) -> TruthShape:
    """The stored part meshes of ``record`` (object frame, zero configuration) -> NOCS frame,
    canonical articulation (``datagen.frames``)."""
    frame = record.nocs_frame
    meshes = [m.copy() for m in record.part_meshes().values()]
    num = len(meshes)
    joints = canonical_labels(record.joint_labels(0), num)
    _, _, canonical = record.joint_limits()
    zero = []
    for joint, q0 in zip(joints, canonical, strict=True):
        zero.append(-q0 if joint.type == "revolute" else -q0 / frame.diagonal)
    zero_labels = repose_labels(joints, zero)
    for pid, mesh in enumerate(meshes, start=1):
        vertices = frame.to_nocs(mesh.vertices)
        mesh.vertices = canonicalize_points(vertices, np.full(len(vertices), pid), zero_labels, num)
    return TruthShape(meshes, joints)


def uniform_points(box, count: int, rng: np.random.Generator) -> np.ndarray:
    low, high = (np.asarray(v, dtype=np.float64) for v in box)
    return low + rng.random((count, 3)) * (high - low)


def iou(pred: np.ndarray, truth: np.ndarray) -> float:
    union = np.logical_or(pred, truth).sum()
    return float(np.logical_and(pred, truth).sum() / union) if union else 0.0


def mesh_inside(mesh, points: np.ndarray) -> np.ndarray:
    from datagen.occupancy import inside

    if len(mesh.faces) == 0:
        return np.zeros(len(points), dtype=bool)
    return inside(mesh, points)


# --------------------------------------------------------------------------- mean shape
def mean_shape_grid(dataset, category: str, box, resolution: int = MEAN_SHAPE_RESOLUTION, split: str = "train",
                    progress: bool = False) -> np.ndarray:
    """(R, R, R) float: the fraction of ``split`` instances whose canonical shape holds each grid
    sample (samples at ``mesh.grid_points(box, R)``)."""
    from tqdm import tqdm

    from datagen.occupancy import inside_parts
    from strobenet.mesh import grid_points

    points = grid_points(box, resolution).astype(np.float64)
    keys = dataset.instances(category, split)
    total = np.zeros(len(points))
    for key in tqdm(keys, desc="mean shape", disable=not progress):
        total += inside_parts(truth_shape(dataset.instance(*key)).meshes, points)
    return (total / max(len(keys), 1)).reshape(resolution, resolution, resolution)


def tune_mean_shape_level(grid: np.ndarray, dataset, category: str, box, split: str = "train", seed: int = 0
                          ) -> tuple[float, float]:
    """(level, mean IoU over ``split`` instances) of the best of :data:`MEAN_SHAPE_LEVELS`."""
    from datagen.occupancy import inside_parts

    keys = dataset.instances(category, split)
    scores = np.zeros(len(MEAN_SHAPE_LEVELS))
    for k, key in enumerate(keys):
        points = uniform_points(box, MEAN_SHAPE_TUNING_POINTS, np.random.default_rng([seed, k, 9]))
        truth = inside_parts(truth_shape(dataset.instance(*key)).meshes, points)
        values = lookup_grid(grid, box, points)
        scores += [iou(values > level, truth) for level in MEAN_SHAPE_LEVELS]
    scores /= max(len(keys), 1)
    best = int(np.argmax(scores))
    return float(MEAN_SHAPE_LEVELS[best]), float(scores[best])


def lookup_grid(grid: np.ndarray, box, points: np.ndarray) -> np.ndarray:
    """Nearest-sample values of ``grid`` (samples at grid_points(box, R)) at ``points`` (N, 3)."""
    low, high = (np.asarray(v, dtype=np.float64) for v in box)
    r = grid.shape[0]
    index = np.clip(np.rint((points - low) / (high - low) * (r - 1)).astype(np.int64), 0, r - 1)
    return grid[index[:, 0], index[:, 1], index[:, 2]]


# --------------------------------------------------------------------------- evaluation
def _axis_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = abs(float(np.dot(a, b)) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return math.degrees(math.acos(min(1.0, c)))


def evaluate_model(model, dataset, category: str, split: str = "test", views: int = 2, points: int = DEFAULT_POINTS,
                   items: int | None = None, mode: str = "stroboscope", seed: int = 0,
                   mesh_resolution: int | None = None, mean_grid: np.ndarray | None = None,
                   mean_level: float | None = None, progress: bool = False) -> dict:
    """Metrics of ``model`` on ``split`` (see the module docstring). ``items`` evaluates every
    k-th item to keep about that many (None = all); ``mean_grid`` adds the mean-shape IoU."""
    from tqdm import tqdm

    from datagen.occupancy import inside_parts
    from strobenet.data import StrobeNetDataset
    from strobenet.reconstruction import surface_levels

    config = model.config
    data = StrobeNetDataset(dataset, category, split, views, config.image_size, occupancy_points=None, mode=mode,
                            seed=seed, deterministic=True)
    indices = list(range(data.num_items))
    if items is not None and items < len(indices):
        stride = len(indices) / items
        indices = [indices[int(i * stride)] for i in range(items)]
    model.eval()
    spec = config.category
    truths: dict[int, tuple] = {}
    rows = []
    began = time.perf_counter()
    for index in tqdm(indices, desc=f"evaluate {split}", disable=not progress):
        item = data[index]
        key, t0 = data.item_key(index)
        instance = int(item["instance"])
        if instance not in truths:
            record = data.base.record(instance)
            shape = truth_shape(record)
            rng = np.random.default_rng([seed, instance, 7])
            canonical_points = uniform_points(spec.canonical_volume, points, rng)
            truths[instance] = (record, shape, canonical_points, inside_parts(shape.meshes, canonical_points))
        record, shape, canonical_points, canonical_truth = truths[instance]
        rgb = torch.from_numpy(item["rgb"])
        with torch.no_grad():
            out = model.lift(rgb[None]).reshape(rgb.shape[0])
        fg = torch.from_numpy(item["mask"]) > 0.5
        err = (out.nocs - torch.from_numpy(item["nocs"])).norm(dim=1)
        pred_fg = torch.sigmoid(out.mask_logit) > 0.5
        mask_ious = [iou(p.numpy(), g.numpy()) for p, g in zip(pred_fg, fg, strict=True)]
        t = time.perf_counter()
        rec = model.reconstruct([{"rgb": x} for x in rgb], mesh_resolution=mesh_resolution)
        seconds = time.perf_counter() - t
        row = {"instance": key.name, "pose": int(t0), "views": item["view_index"].tolist(),
               "poses": item["pose_index"].tolist(), "nocs_sum": float(err[fg].sum()), "nocs_pixels": int(fg.sum()),
               "mask_iou": float(np.mean(mask_ious)), "seconds": seconds, "points": len(rec.points),
               "faces": len(rec.mesh_canonical.faces)}
        row["iou"] = iou(mesh_inside(rec.mesh_canonical, canonical_points), canonical_truth)
        if len(rec.points):
            prob = model.occupancy_function(torch.from_numpy(rec.points), rec._features,
                                          torch.from_numpy(rec.point_views), len(rec.images))
            values = prob(torch.from_numpy(canonical_points.astype(np.float32))).numpy()
            levels = surface_levels(config, rec.points, rec.part_ids)
            level = config.mesh_threshold if levels is None else levels(canonical_points)
            row["iou_function"] = iou(values > level, canonical_truth)
            row["iou_function_05"] = iou(values > 0.5, canonical_truth)
        else:
            row["iou_function"] = row["iou_function_05"] = 0.0
        if mean_grid is not None:
            values = lookup_grid(mean_grid, spec.canonical_volume, canonical_points)
            row["iou_mean_shape"] = iou(values > 0.5, canonical_truth)
            if mean_level is not None:
                row["iou_mean_shape_tuned"] = iou(values > mean_level, canonical_truth)
        # input articulation (the first view's), reconstruction re-posed with its own estimate
        labels = record.joint_labels(int(t0))
        posed_points = uniform_points(spec.posed_volume, points, np.random.default_rng([seed, instance, int(t0), 8]))
        posed_truth = inside_parts(shape.posed(labels), posed_points)
        if len(rec.mesh_canonical.faces):
            posed_mesh = rec.repose(rec.view_values[0].tolist())
            row["iou_input"] = iou(mesh_inside(posed_mesh, posed_points), posed_truth)
        else:
            row["iou_input"] = 0.0
        # joints
        for k, (pred, true) in enumerate(zip(rec.joints, shape.joints, strict=True)):
            row[f"joint{k}_axis_deg"] = _axis_angle_deg(pred.axis, true.axis)
            row[f"joint{k}_pivot"] = float(np.linalg.norm(pred.pivot - true.pivot))
            true_values = item["joint_value"][:, k]
            pred_values = rec.view_values[:, k]
            scale = 180.0 / math.pi if pred.type == "revolute" else 1.0
            row[f"joint{k}_value_error"] = float(np.mean(np.abs(pred_values - true_values)) * scale)
        rows.append(row)
    return summarise(rows, time.perf_counter() - began, spec)


def summarise(rows: list[dict], seconds: float, spec) -> dict:
    def stat(key):
        values = np.array([r[key] for r in rows if key in r], dtype=np.float64)
        if not len(values):
            return None
        return {"mean": float(values.mean()), "std": float(values.std()), "n": int(len(values))}

    pixels = sum(r["nocs_pixels"] for r in rows)
    summary = {
        "nocs_l2": sum(r["nocs_sum"] for r in rows) / max(pixels, 1),
        "mask_iou": stat("mask_iou"), "iou": stat("iou"), "iou_function": stat("iou_function"),
        "iou_function_05": stat("iou_function_05"),
        "iou_input": stat("iou_input"), "iou_mean_shape": stat("iou_mean_shape"),
        "iou_mean_shape_tuned": stat("iou_mean_shape_tuned"),
        "empty_meshes": sum(r["faces"] == 0 for r in rows), "items": len(rows),
        "reconstruct_seconds": stat("seconds"), "seconds": round(seconds, 1),
        "joints": {j.name: {"axis_deg": stat(f"joint{k}_axis_deg"), "pivot": stat(f"joint{k}_pivot"),
                            "value_error" + ("_deg" if j.type == "revolute" else ""): stat(f"joint{k}_value_error")}
                   for k, j in enumerate(spec.joints)},
    }
    return {"summary": summary, "items": rows}


def evaluate(checkpoint: str | Path, data: str | Path, *, split: str = "test", views: int = 2,
             points: int = DEFAULT_POINTS, items: int | None = None, baselines: Sequence[str] = ("untrained", "mean_shape"),
             mesh_resolution: int | None = None, seed: int = 0, progress: bool = False) -> dict:
    """The report of ``strobenet evaluate``: the model, and each baseline asked for."""
    from datagen.reader import open_dataset
    from strobenet.api import load_model, resolve_checkpoint
    from strobenet.model import StrobeNet

    unknown = [b for b in baselines if b not in ("untrained", "mean_shape")]
    if unknown:
        raise ValueError(f"Unknown baseline(s) {unknown}. Valid values are: mean_shape, untrained")
    model = load_model(checkpoint)
    dataset = open_dataset(data)
    spec = model.config.category
    if spec.name not in dataset.categories:
        raise ValueError(f"checkpoint {checkpoint} is a {spec.name!r} model; {data} has no {spec.name!r} "
                         f"(it has {', '.join(dataset.categories)})")
    torch.manual_seed(seed)
    report = {"checkpoint": str(resolve_checkpoint(checkpoint)), "data": str(data),
              "dataset_config_hash": dataset.config_hash, "category": spec.name, "split": split, "views": views,
              "points": points, "seed": seed, "threads": torch.get_num_threads(), "model": model.config.to_dict()}
    mean_grid, mean_level = None, None
    if "mean_shape" in baselines:
        t = time.perf_counter()
        mean_grid = mean_shape_grid(dataset, spec.name, spec.canonical_volume, progress=progress)
        mean_level, train_iou = tune_mean_shape_level(mean_grid, dataset, spec.name, spec.canonical_volume, seed=seed)
        report["mean_shape"] = {"resolution": MEAN_SHAPE_RESOLUTION, "max_fraction": float(mean_grid.max()),
                                "tuned_level": mean_level, "tuned_train_iou": train_iou,
                                "seconds": round(time.perf_counter() - t, 1)}
    kwargs = dict(split=split, views=views, points=points, items=items, seed=seed, mesh_resolution=mesh_resolution,
                  progress=progress)
    report["strobenet"] = evaluate_model(model, dataset, spec.name, mean_grid=mean_grid, mean_level=mean_level,
                                         **kwargs)
    if "untrained" in baselines:
        run_seed = int(getattr(model, "run_info", {}).get("seed", seed))
        torch.manual_seed(run_seed)
        fresh = StrobeNet(model.config)
        fresh.axis_prior.copy_(model.axis_prior)
        fresh.unit_scale.copy_(model.unit_scale)
        report["untrained"] = evaluate_model(fresh.eval(), dataset, spec.name, **kwargs)
    return report


def format_report(report: dict) -> str:
    rows = []
    for name in ("strobenet", "untrained"):
        if name not in report:
            continue
        s = report[name]["summary"]
        rows.append(f"{name:10s} NOCS L2 {s['nocs_l2']:.4f}  mask IoU {s['mask_iou']['mean']:.3f}  "
                    f"recon IoU {s['iou']['mean']:.3f} at level {report['model']['mesh_threshold']:g} "
                    f"(function {s['iou_function']['mean']:.3f}; at 0.5 {s['iou_function_05']['mean']:.3f})  "
                    f"input-articulation IoU {s['iou_input']['mean']:.3f}  empty {s['empty_meshes']}/{s['items']}")
        if name == "strobenet" and s["iou_mean_shape"]:
            rows.append(f"{'mean shape':10s} recon IoU {s['iou_mean_shape']['mean']:.3f} at level 0.5")
        if name == "strobenet" and s.get("iou_mean_shape_tuned"):
            level = report["mean_shape"]["tuned_level"]
            rows.append(f"{'mean shape':10s} recon IoU {s['iou_mean_shape_tuned']['mean']:.3f} at level {level:g} "
                        "(tuned on the training instances)")
        for joint, values in s["joints"].items():
            if name == "strobenet":
                parts = ", ".join(f"{k} {v['mean']:.3f}" for k, v in values.items() if v)
                rows.append(f"{'':10s} joint {joint}: {parts}")
    return "\n".join(rows)


@click.command("evaluate")
@click.option("--checkpoint", required=True, type=click.Path(path_type=Path), help="model.pt or a run folder.")
@click.option("--data", required=True, type=click.Path(file_okay=False, path_type=Path), help="Dataset folder.")
@click.option("--split", default="test", show_default=True)
@click.option("--views", default=2, show_default=True, type=click.IntRange(1), help="Views per test item.")
@click.option("--points", default=DEFAULT_POINTS, show_default=True, type=click.IntRange(1000),
              help="Uniform IoU points per shape.")
@click.option("--items", type=click.IntRange(1), default=None, help="Evaluate about this many items [default: all].")
@click.option("--baselines", default="untrained,mean_shape", show_default=True,
              help="Comma-separated: untrained, mean_shape (or 'none').")
@click.option("--mesh-resolution", type=click.IntRange(8, 512), default=None)
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Report JSON [default: next to the checkpoint, eval_<split>_<views>v.json].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def evaluate_command(checkpoint, data, split, views, points, items, baselines, mesh_resolution, out, progress):
    """Evaluate a trained model on a dataset split: NOCS L2, mask IoU, reconstruction IoU, joints.

    Compares with an untrained model and the category's mean shape; writes a JSON report.

    \b
    Examples:
      strobenet evaluate --checkpoint runs/laptop/model.pt --data /tmp/laptop_default --views 2
      strobenet evaluate --checkpoint runs/laptop --data data --items 20 --baselines none
    """
    from strobenet.api import resolve_checkpoint

    names = [] if baselines == "none" else [b.strip() for b in baselines.split(",") if b.strip()]
    report = evaluate(checkpoint, data, split=split, views=views, points=points, items=items, baselines=names,
                      mesh_resolution=mesh_resolution, progress=progress)
    path = out or resolve_checkpoint(checkpoint).parent / f"eval_{split}_{views}v.json"
    path.write_text(json.dumps(report, indent=2) + "\n")
    click.echo(format_report(report))
    click.echo(f"report: {path}")
