"""IoU of reconstructed meshes against the dataset's ground truth (a check for the baselines'
own runs; the leaderboard's metrics are the benchmark's).

    python -m baselines.cli evaluate --meshes runs/occnet_c_v2/meshes

Follows ``shared/METHOD.md`` "Metrics": N uniform points (default 100k) in the mesh's
volume (the padded NOCS cube for canonical shapes, the category's posed volume for posed
ones), inside tests by generalised winding number for the prediction (right for open meshes;
an empty prediction scores 0), IoU = |both| / |either|.

Ground truth comes from the stored part meshes (object frame, zero configuration), moved
into the NOCS frame and then to the wanted articulation (:func:`ground_truth_parts`), and
tested part by part with ``datagen.occupancy.inside_parts`` (the generator's own labeller:
embree ray parity for watertight parts, winding number otherwise). As a check of that
chain, the same labeller is run on a subset of the stored occupancy samples of the shape
and its agreement with the stored labels is reported (``gt_agreement``, expected ~1).
"""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np
import trimesh

from datagen.cli_common import user_errors

#: Stored occupancy samples relabelled per item to check the ground-truth meshes.
GT_CHECK_POINTS = 4096


def ground_truth_parts(record, pose: int | None) -> list[trimesh.Trimesh]:
    """Part meshes of ``record`` (a ``datagen.reader.InstanceRecord``) in the NOCS frame, in the
    canonical articulation (``pose`` None) or posed as in pose ``pose``.

    The stored meshes are at the zero configuration; the NOCS frame is the canonical one.
    Joint labels of a pose give every part's motion canonical -> pose (NOCS frame); moving the
    axes back by their parent's motion gives the canonical axes, and reposing those to the zero
    configuration (value = -canonical, in label units) gives the motion canonical -> zero.
    """
    from datagen.frames import JointLabel, part_motions, repose_labels
    from datagen.kinematics import transform_points

    frame = record.nocs_frame
    meshes = record.part_meshes()
    parts = [meshes[name] for name in record.part_names]
    P = len(parts)
    labels = record.joint_labels(0 if pose is None else pose)
    posed = part_motions(labels, P)
    canonical_labels = []
    for label in labels:
        back = np.linalg.inv(posed[label.parent - 1])
        canonical_labels.append(JointLabel(label.name, label.type, transform_points(back, label.pivot[None])[0],
                                           back[:3, :3] @ label.axis, 0.0, label.parent, label.child))
    _, _, canonical_native = record.joint_limits()
    zero = [-q if label.type == "revolute" else -q / frame.diagonal
            for q, label in zip(canonical_native, canonical_labels, strict=True)]
    to_zero = part_motions(repose_labels(canonical_labels, zero), P)
    out = []
    for k, part in enumerate(parts):
        motion = np.linalg.inv(to_zero[k]) @ frame.matrix  # object frame (zero config) -> canonical NOCS
        if pose is not None:
            motion = posed[k] @ motion
        out.append(trimesh.Trimesh(transform_points(motion, part.vertices), part.faces, process=False))
    return out


def iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    """|both| / |either| of two (N,) bool arrays; 0 when both are empty."""
    either = int(np.count_nonzero(predicted | truth))
    return float(np.count_nonzero(predicted & truth) / either) if either else 0.0


def evaluate_meshes(meshes: str | Path, data: str | Path | None = None, points: int = 100_000,
                    seed: int = 0, progress: bool = True) -> dict:
    """IoU of every mesh listed in ``meshes/index.json`` (from ``reconstruct_split``); writes and
    returns ``meshes/metrics.json`` (per item, mean and std). ``data`` defaults to the index's."""
    from tqdm import tqdm

    from baselines.reconstruct import INDEX_NAME
    from datagen.occupancy import inside, inside_parts
    from datagen.reader import open_dataset
    from datagen.seeding import rng_for

    if points < 1:
        raise ValueError(f"points must be >= 1, got {points}")
    folder = Path(meshes)
    try:
        index = json.loads((folder / INDEX_NAME).read_text())
    except FileNotFoundError:
        raise ValueError(f"{folder / INDEX_NAME}: not found; run `python -m baselines.cli reconstruct` first") from None
    dataset = open_dataset(data or index["data"])
    low, high = (np.asarray(v, dtype=np.float64) for v in index["volume"])
    posed = index["target"] == "posed"
    rows = []
    for entry in tqdm(index["items"], desc="iou", unit="mesh", disable=not progress):
        record = dataset.instance(entry["category"], entry["split"], entry["instance"])
        pose = entry["pose"] if posed else None
        truth_parts = ground_truth_parts(record, pose)
        rng = rng_for(seed, "iou", entry["category"], entry["split"], entry["instance"], entry["pose"])
        samples = low + rng.random((points, 3)) * (high - low)
        truth = inside_parts(truth_parts, samples)
        if entry["faces"] == 0:
            predicted = np.zeros(points, dtype=bool)
        else:
            mesh = trimesh.load(folder / entry["mesh"], force="mesh", process=False)
            predicted = inside(mesh, samples)
        stored_points, stored_labels = record.occupancy(pose)
        check = rng.choice(len(stored_points), min(GT_CHECK_POINTS, len(stored_points)), replace=False)
        agreement = float(np.mean(inside_parts(truth_parts, stored_points[check].astype(np.float64))
                                  == (stored_labels[check] > 0)))
        rows.append({"instance": entry["instance"], "pose": entry["pose"], "iou": iou(predicted, truth),
                     "predicted_fraction": float(predicted.mean()), "truth_fraction": float(truth.mean()),
                     "gt_agreement": agreement})
    values = np.array([r["iou"] for r in rows], dtype=np.float64)
    metrics = {
        "method": index["method"], "target": index["target"], "untrained": index["untrained"], "step": index["step"],
        "num_views": index["num_views"], "split": index["split"], "points": points, "seed": seed,
        "volume": index["volume"], "resolution": index["resolution"], "items": len(rows),
        "iou_mean": float(values.mean()) if len(values) else float("nan"),
        "iou_std": float(values.std()) if len(values) else float("nan"),
        "gt_agreement_min": min((r["gt_agreement"] for r in rows), default=float("nan")),
        "method_note": "uniform points in the volume; prediction inside by winding number > 0.5; ground truth by "
                       "datagen.occupancy.inside_parts on the stored part meshes posed in the NOCS frame",
        "per_item": rows,
    }
    (folder / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


@click.command("evaluate", context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.option("--meshes", type=click.Path(exists=True, file_okay=False), required=True,
              help="A folder written by `reconstruct` (holds index.json).")
@click.option("--data", type=click.Path(exists=True, file_okay=False), default=None,
              help="The dataset [default: the one named in index.json].")
@click.option("--points", type=click.IntRange(min=1), default=100_000, show_default=True,
              help="Uniform points in the volume per mesh.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def main(meshes, data, points, seed, progress):
    """IoU of reconstructed meshes against the ground truth; writes metrics.json beside them.

    \b
    Examples:
      python -m baselines.cli evaluate --meshes runs/c2/meshes
      python -m baselines.cli evaluate --meshes runs/c2/meshes --points 1000000
    """
    metrics = evaluate_meshes(meshes, data, points, seed, progress)
    label = " (untrained)" if metrics["untrained"] else f" (step {metrics['step']})"
    click.echo(f"{metrics['method']}{label}: IoU {metrics['iou_mean']:.4f} +- {metrics['iou_std']:.4f} over "
               f"{metrics['items']} {metrics['target']} meshes ({points} points each); ground-truth check "
               f"agreement >= {metrics['gt_agreement_min']:.4f}")


if __name__ == "__main__":
    main()
