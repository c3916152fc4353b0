"""The surface level of a trained model's occupancy function, chosen on training instances.

The paper meshes at probability 0.5. A model trained briefly (the ``cpu`` profile) is
under-confident on thin parts: on the default laptop dataset its probability inside the
2-3 mm lid peaked near 0.36, so the 0.5 surface dropped the lid altogether (measured with
``runs/laptop_cpu``; see strobenet/README.md). :func:`calibrate_threshold` reconstructs a few
*training* items, scores the occupancy function against their ground truth at uniform points
of the canonical cube for each candidate level, and returns the best; ``strobenet calibrate``
stores it as the model's ``mesh_threshold``. Test data is never looked at.
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import torch

from datagen.cli_common import user_errors

#: Candidate surface levels (the paper's 0.5 among them).
LEVELS = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
#: Training items and uniform points per item the level is chosen on.
DEFAULT_ITEMS = 16
DEFAULT_POINTS = 20_000


def calibrate_threshold(model, dataset, category: str, views: int = 2, items: int = DEFAULT_ITEMS,
                        points: int = DEFAULT_POINTS, mode: str = "stroboscope", seed: int = 0,
                        progress: bool = False) -> dict:
    """Mean canonical IoU over ``items`` evenly spaced training items for each of :data:`LEVELS`;
    ``best`` is the level of the highest (the lowest such level on ties)."""
    from tqdm import tqdm

    from datagen.occupancy import inside_parts
    from strobenet.data import StrobeNetDataset
    from strobenet.evaluate import iou, truth_shape, uniform_points

    config = model.config
    data = StrobeNetDataset(dataset, category, "train", views, config.image_size, occupancy_points=None, mode=mode,
                            seed=seed, deterministic=True)
    count = min(items, data.num_items)
    indices = [int(i * data.num_items / count) for i in range(count)]
    scores = np.zeros(len(LEVELS))
    model.eval()
    for index in tqdm(indices, desc="calibrate", disable=not progress):
        item = data[index]
        instance = int(item["instance"])
        record = data.base.record(instance)
        queries = uniform_points(config.category.canonical_volume, points, np.random.default_rng([seed, instance, 11]))
        truth = inside_parts(truth_shape(record).meshes, queries)
        inference = model.infer(torch.from_numpy(item["rgb"]))
        if len(inference.points) == 0:
            continue  # an empty prediction scores 0 at every level
        prob = model.occupancy_function(inference.points, inference.point_features)
        values = prob(torch.from_numpy(queries.astype(np.float32))).numpy()
        scores += [iou(values > level, truth) for level in LEVELS]
    scores /= max(count, 1)
    best = int(np.argmax(scores))
    return {"levels": list(LEVELS), "iou": [round(float(s), 4) for s in scores], "best": float(LEVELS[best]),
            "items": count, "points": points, "split": "train", "views": views}


def calibrate_model(checkpoint: str | Path, data: str | Path, *, views: int = 2, items: int = DEFAULT_ITEMS,
                    points: int = DEFAULT_POINTS, out: str | Path | None = None, progress: bool = False) -> dict:
    """Calibrate ``checkpoint`` on ``data``'s training split and write the model with the chosen
    ``mesh_threshold`` to ``out`` (default: over the checkpoint, atomically). Returns the result."""
    from datagen.reader import open_dataset
    from strobenet.api import load_model, resolve_checkpoint, save_model

    path = resolve_checkpoint(checkpoint)
    model = load_model(path)
    dataset = open_dataset(data)
    category = model.config.category.name
    if category not in dataset.categories:
        raise ValueError(f"{data}: has no category {category!r} (the model's); it has {', '.join(dataset.categories)}")
    run = dict(getattr(model, "run_info", {}) or {})
    mode = run.get("profile", {}).get("mode", "stroboscope")
    result = calibrate_threshold(model, dataset, category, views, items, points, mode=mode, progress=progress)
    result["previous"] = model.config.mesh_threshold
    result["data"] = str(Path(data).resolve())
    model.config = model.config.replace(mesh_threshold=result["best"])
    run["calibration"] = result
    save_model(Path(out) if out else path, model, run)
    return result


@click.command("calibrate")
@click.option("--checkpoint", required=True, type=click.Path(path_type=Path), help="model.pt or a run folder.")
@click.option("--data", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="The dataset the model was trained on (its train split is used).")
@click.option("--views", default=2, show_default=True, type=click.IntRange(1))
@click.option("--items", default=DEFAULT_ITEMS, show_default=True, type=click.IntRange(1), help="Training items.")
@click.option("--points", default=DEFAULT_POINTS, show_default=True, type=click.IntRange(1000),
              help="Uniform points per item.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the calibrated model here [default: over the checkpoint].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def calibrate_command(checkpoint, data, views, items, points, out, progress):
    """Choose the mesh surface level (occupancy probability) on training items and store it in the model.

    \b
    Examples:
      strobenet calibrate --checkpoint runs/laptop/model.pt --data /tmp/laptop_default
    """
    result = calibrate_model(checkpoint, data, views=views, items=items, points=points, out=out, progress=progress)
    table = "  ".join(f"{level:.2f}: {score:.3f}" for level, score in zip(result["levels"], result["iou"], strict=True))
    click.echo(f"train IoU per level  {table}")
    click.echo(f"mesh_threshold {result['previous']} -> {result['best']}")
