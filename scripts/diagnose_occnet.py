"""Does an OccNet baseline's image code say anything about the instance it sees?

    .venv/bin/python scripts/diagnose_occnet.py \\
        --checkpoint runs/benchmark/occnet-c/laptop/<fit key>/model/checkpoint.pt \\
        --data data/benchmark/<cpu dataset>

For evenly spaced samples of a split, the decoder is scored on the stored uniform occupancy
points of the variant's target (canonical for OccNet-C, the first view's articulation for
OccNet-F; what the benchmark's IoU measures) twice: with the code of the sample's own views and
with the code of another instance's views. The same IoU both ways means the decoder ignores its
code and returns the category's average (the "mean-shape floor"). Also printed: the predicted
inside volume over the true one, and the IoU at other mesh levels (a flat probability field
collapses between two of them). A diagnostic behind the quality issue, not a benchmark metric.
"""

from __future__ import annotations

import click
import numpy as np

LEVELS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7)


def _sigmoid(logits: np.ndarray) -> np.ndarray:
    return 1 / (1 + np.exp(-logits))


def _iou(predicted: np.ndarray, truth: np.ndarray) -> float:
    union = np.logical_or(predicted, truth).sum()
    return float(np.logical_and(predicted, truth).sum() / union) if union else 1.0


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--checkpoint", required=True, type=click.Path(exists=True, dir_okay=False),
              help="An OccNet checkpoint (`python -m baselines.train`).")
@click.option("--data", required=True, type=click.Path(exists=True, file_okay=False), help="The dataset it was fitted on.")
@click.option("--category", default="laptop", show_default=True)
@click.option("--samples", default=20, show_default=True, type=click.IntRange(2))
@click.option("--split", default="test", show_default=True, type=click.Choice(["train", "test"]))
def main(checkpoint, data, category, samples, split):
    import torch

    from baselines.api import load_model
    from datagen.reader import MultiViewDataset, open_dataset

    torch.set_num_threads(1)
    model = load_model(checkpoint)
    dataset = open_dataset(data)
    uniform = int(dataset.manifest["config"]["occupancy"]["uniform"])  # stored last (datagen.occupancy)
    fields = ("rgb", f"occ_{model.target}_points", f"occ_{model.target}_labels")
    items = MultiViewDataset(dataset, category, split, model.num_views, mode="stroboscope", occupancy_points=None,
                             seed=0, deterministic=True, fields=fields)
    chosen = sorted({int(i * len(items) / samples) for i in range(min(samples, len(items)))})
    loaded = [items[i] for i in chosen]
    codes = [model.code([{"rgb": rgb} for rgb in item["rgb"]]) for item in loaded]
    instances = [items.item_key(i)[0] for i in chosen]
    own, other, volume, by_level = [], [], [], {level: [] for level in LEVELS}
    for k, item in enumerate(loaded):
        points, truth = item[fields[1]][-uniform:], item[fields[2]][-uniform:] > 0.5
        probability = _sigmoid(model.logits_for_code(codes[k], points))
        inside = probability > model.level
        own.append(_iou(inside, truth))
        volume.append(inside.sum() / max(truth.sum(), 1))
        for level in LEVELS:
            by_level[level].append(_iou(probability > level, truth))
        shifted = [(k + s) % len(loaded) for s in range(len(loaded) // 2, len(loaded) // 2 + len(loaded))]
        j = next((j for j in shifted if instances[j] != instances[k]), None)
        if j is not None:
            other.append(_iou(_sigmoid(model.logits_for_code(codes[j], points)) > model.level, truth))
    click.echo(f"{model.name}, {len(loaded)} {split} samples, {model.num_views} view(s), level {model.level:.2f}; "
               f"IoU % on the {uniform} stored uniform {model.target} points:")
    click.echo(f"  own views' code          {100 * np.mean(own):6.2f}")
    click.echo(f"  another instance's code  {100 * np.mean(other):6.2f}" if other else
               "  another instance's code     n/a (one instance)")
    click.echo(f"  predicted / true inside volume {np.mean(volume):.2f}")
    click.echo("  IoU by level: " + ", ".join(f"{level} {100 * np.mean(v):.1f}" for level, v in by_level.items()))


if __name__ == "__main__":
    main()
