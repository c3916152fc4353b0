"""Is stage 2 or stage 1 what keeps a StrobeNet's reconstructions near the category's average?

    .venv/bin/python scripts/diagnose_stage2.py \\
        --model runs/benchmark/strobenet/laptop/<fit key>/model --data data/benchmark/<cpu dataset>

For evenly spaced test samples (the first ``--views`` of 6 stroboscopic views), the fitted IF-Net
(stage 2) is scored on the stored canonical occupancy samples with three inputs:

- ``predicted``: the union the model builds from its own stage-1 maps (what the benchmark scores);
- ``true points``: the true canonical (NAOCS) points of the true foreground pixels, with the
  network's own per-pixel features at those pixels: a perfect stage 1, the same stage 2;
- ``true points, view-mean features``: as above with every point's feature replaced by its
  view's mean feature, to see how much the per-pixel features carry.

Printed: mean occupancy IoU (%) over the samples at the model's mesh level, on all stored points
(mostly near the surface) and on the uniform ones alone (what the benchmark's IoU measures), and
the IoU of the benchmark's mean-shape floor on the same points (``benchmark.mean_shape``, fitted
on the training split). A diagnostic behind the quality issue, not a benchmark metric.
"""

from __future__ import annotations

import click
import numpy as np


def _iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--model", "model_path", required=True, type=click.Path(exists=True), help="A strobenet run folder.")
@click.option("--data", required=True, type=click.Path(exists=True, file_okay=False), help="The dataset it was fitted on.")
@click.option("--category", default="laptop", show_default=True)
@click.option("--samples", default=20, show_default=True, type=click.IntRange(1))
@click.option("--views", "num_views", default=2, show_default=True, type=click.IntRange(1, 6))
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]),
              help="Score training items instead, to tell under- from overfitting.")
def main(model_path, data, category, samples, num_views, split):
    import torch

    from datagen.reader import MultiViewDataset, open_dataset
    from strobenet.api import load_model

    torch.set_num_threads(1)
    model = load_model(model_path)
    level = float(model.config.mesh_threshold)
    dataset = open_dataset(data)
    uniform = int(dataset.manifest["config"]["occupancy"]["uniform"])  # stored last (datagen.occupancy)
    fields = ("rgb", "mask", "naocs", "occ_canonical_points", "occ_canonical_labels")
    items = MultiViewDataset(dataset, category, split, num_views, mode="stroboscope", occupancy_points=None,
                             seed=0, deterministic=True, fields=fields)
    floor = _mean_shape_floor(dataset, category)
    rows = []
    for index in [int(i * len(items) / samples) for i in range(min(samples, len(items)))]:
        item = items[index]
        queries = torch.from_numpy(item["occ_canonical_points"]).float()
        truth = item["occ_canonical_labels"] > 0.5
        rgb = torch.from_numpy(item["rgb"]).float()
        inference = model.infer(rgb)
        q = rgb.shape[0]
        predicted = model.occupancy_function(inference.points, inference.point_features, inference.point_views, q)
        features = inference.stage1.features.flatten(-2).transpose(-1, -2)  # (Q, HW, C)
        keep = torch.from_numpy(item["mask"]).flatten(-2) > 0.5
        true_points = torch.from_numpy(item["naocs"]).flatten(-2).transpose(-1, -2)[keep].float()
        views = torch.arange(q)[:, None].expand_as(keep)[keep]
        oracle = model.occupancy_function(true_points, features[keep], views, q)
        means = torch.stack([features[v][keep[v]].mean(0) for v in range(q)])[views]
        oracle_mean = model.occupancy_function(true_points, means, views, q)
        inside = [f(queries).numpy() > level for f in (predicted, oracle, oracle_mean)]
        inside.append(floor(item["occ_canonical_points"]))
        rows.append([[_iou(p, truth), _iou(p[-uniform:], truth[-uniform:])] for p in inside])
    means = 100 * np.mean(rows, axis=0)
    click.echo(f"{len(rows)} {split} samples, {num_views} view(s), level {level:.2f}; occupancy IoU % on the stored "
               f"canonical samples (all of them; the {uniform} uniform ones alone, as the benchmark's IoU):")
    for name, (every, alone) in zip(("predicted union", "true points", "true points, view-mean features",
                                     "mean-shape floor (the benchmark's)"), means, strict=True):
        click.echo(f"  {name:36s} {every:6.2f} {alone:6.2f}")


def _mean_shape_floor(dataset, category: str):
    """A function points (N, 3) -> inside (N,) of the benchmark's own mean-shape floor
    (``benchmark.mean_shape.MeanShape``, fitted on the training split in a temporary folder):
    its mean occupancy grid, trilinear between nodes, at its tuned level."""
    import tempfile

    from scipy.interpolate import RegularGridInterpolator

    from benchmark.mean_shape import TIE_EPSILON, MeanShape, MeanShapeConfig
    from benchmark.methods import TrainData

    floor = MeanShape()
    with tempfile.TemporaryDirectory() as folder:
        floor.fit(TrainData(dataset, category, "canonical", None, 0, "cpu"), MeanShapeConfig(), folder)
    low, high = floor.volume
    axes = [np.linspace(low[i], high[i], floor.mean.shape[i]) for i in range(3)]
    field = RegularGridInterpolator(axes, floor.mean, bounds_error=False, fill_value=0.0)
    return lambda points: field(points) >= floor.level - TIE_EPSILON


if __name__ == "__main__":
    main()
