"""StrobeNet's mesh level, chosen on training instances with the shared rule (training.calibration).

The paper meshes at probability 0.5. A model trained briefly (the ``cpu`` profile) is
under-confident on thin parts: on the default laptop dataset its probability inside the
2-3 mm lid peaked near 0.36, so the 0.5 surface dropped the lid altogether (measured with
``runs/laptop_cpu``; see strobenet/README.md). :func:`calibrate_threshold` reconstructs a few
*training* items and scores each candidate level against their ground truth; ``strobenet
calibrate`` stores the best as the model's ``mesh_threshold``. Test data is never looked at.

Two criteria are scored, one chooses (``criterion``):

- ``fscore`` (default): the F-score at distance :data:`FSCORE_TAU` between the level's mesh and
  the true surface (precision: mesh samples near the truth; recall: true-surface samples near
  the mesh). It asks "is the surface there", which is what a thin lid needs. Measured on the
  ``cpu`` laptop model's training items: IoU prefers level 0.45 (0.303 against 0.288 at 0.35) and
  drops the lid, Chamfer x1000 36.6; the F-score prefers 0.35 (0.586 against 0.480), whose mesh
  keeps the lid, Chamfer 1.58.
- ``iou``: volumetric IoU at uniform points of the canonical cube.

With ``parts`` each part also gets its own level (``mesh_part_thresholds``), chosen by that
part's F-score against its own true surface and never above the shape's level
(``training.calibration.choose_part_levels`` says why).
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import torch

from datagen.cli_common import user_errors
from training.calibration import (
    CRITERIA,
    DEFAULT_ITEMS,
    DEFAULT_POINTS,
    FSCORE_TAU,
    LEVELS,
    SURFACE_POINTS,
    choose_level,
    choose_part_levels,
    level_meshes,
    level_scores,
    surface_fscore,
)


def calibrate_threshold(model, dataset, category: str, views: int = 2, items: int = DEFAULT_ITEMS,
                        points: int = DEFAULT_POINTS, mode: str = "stroboscope", seed: int = 0,
                        criterion: str = "fscore", resolution: int | None = None, tau: float = FSCORE_TAU,
                        parts: bool = False, progress: bool = False) -> dict:
    """Mean IoU and F-score over ``items`` evenly spaced training items for each of :data:`LEVELS`
    (meshes on a ``resolution``^3 grid, default the model's ``mesh_resolution``); ``best`` is the
    level of the highest ``criterion`` score (the lowest such level on ties). ``parts``: also each
    part's F-score at each level and its chosen level, ``part_levels`` (see the module docstring)."""
    import trimesh
    from tqdm import tqdm

    from datagen.occupancy import inside_parts
    from strobenet.data import StrobeNetDataset
    from strobenet.evaluate import truth_shape, uniform_points
    from strobenet.mesh import grid_points, skin, split_parts

    if criterion not in CRITERIA:
        raise ValueError(f"Unknown criterion {criterion!r}. Valid values are: {', '.join(CRITERIA)}")
    config = model.config
    box = config.category.canonical_volume
    resolution = int(resolution or config.mesh_resolution)
    data = StrobeNetDataset(dataset, category, "train", views, config.image_size, occupancy_points=None, mode=mode,
                            seed=seed, deterministic=True)
    count = min(items, data.num_items)
    indices = [int(i * data.num_items / count) for i in range(count)]
    scores = {"iou": np.zeros(len(LEVELS)), "fscore": np.zeros(len(LEVELS))}
    part_scores = np.zeros((config.num_parts, len(LEVELS)))
    part_samples = SURFACE_POINTS // config.num_parts
    nodes = torch.from_numpy(grid_points(box, resolution))
    model.eval()
    for index in tqdm(indices, desc="calibrate", disable=not progress):
        item = data[index]
        instance = int(item["instance"])
        record = data.base.record(instance)
        meshes = truth_shape(record).meshes
        queries = uniform_points(box, points, np.random.default_rng([seed, instance, 11]))
        truth = inside_parts(meshes, queries)
        surface = trimesh.sample.sample_surface(trimesh.util.concatenate(list(meshes)), SURFACE_POINTS,
                                                seed=seed)[0]
        inference = model.infer(torch.from_numpy(item["rgb"]))
        if len(inference.points) == 0:
            continue  # an empty prediction scores 0 at every level
        prob = model.occupancy_function(inference.points, inference.point_features, inference.point_views,
                                      len(item["rgb"]))
        with torch.no_grad():
            values = prob(torch.from_numpy(queries.astype(np.float32))).numpy()
            grid = prob(nodes).numpy().reshape((resolution,) * 3)
        surfaces = level_meshes(grid, box)
        ious, fscores = level_scores(values, truth, grid, box, surface, tau, seed, meshes=surfaces)
        scores["iou"] += ious
        scores["fscore"] += fscores
        if parts:  # each level's mesh cut by part as the reconstruction skins it, against each true part
            truths = [trimesh.sample.sample_surface(m, part_samples, seed=seed)[0] for m in meshes]
            cloud, ids = inference.points.numpy(), inference.point_parts.numpy()
            for k, mesh in enumerate(surfaces):
                pieces = split_parts(mesh, skin(mesh.vertices, cloud, ids), config.num_parts)
                part_scores[:, k] += [surface_fscore(piece, truth_part, tau, part_samples, seed)
                                      for piece, truth_part in zip(pieces, truths, strict=True)]
    result = {**choose_level(scores["iou"], scores["fscore"], count, criterion), "fscore_tau": tau,
              "resolution": resolution, "items": count, "points": points, "split": "train", "views": views}
    if parts:
        result.update(choose_part_levels(part_scores, count, result["best"]), parts=list(config.category.parts))
    return result


def calibrate_model(checkpoint: str | Path, data: str | Path, *, views: int = 2, items: int = DEFAULT_ITEMS,
                    points: int = DEFAULT_POINTS, criterion: str = "fscore", parts: bool = False,
                    out: str | Path | None = None, progress: bool = False) -> dict:
    """Calibrate ``checkpoint`` on ``data``'s training split and write the model with the chosen
    ``mesh_threshold`` (and with ``parts`` its ``mesh_part_thresholds``; without, none) to ``out``
    (default: over the checkpoint, atomically). Returns the result."""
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
    result = calibrate_threshold(model, dataset, category, views, items, points, mode=mode, criterion=criterion,
                                 parts=parts, progress=progress)
    result["previous"] = model.config.mesh_threshold
    result["data"] = str(Path(data).resolve())
    model.config = apply_calibration(model.config, result)
    run["calibration"] = result
    save_model(Path(out) if out else path, model, run)
    return result


def apply_calibration(config, result: dict):
    """``config`` (a StrobeNetConfig) with the levels of a :func:`calibrate_threshold` ``result``: its
    ``best`` as ``mesh_threshold`` and its ``part_levels`` (none when it has none) as ``mesh_part_thresholds``."""
    return config.replace(mesh_threshold=result["best"], mesh_part_thresholds=tuple(result.get("part_levels", ())))


@click.command("calibrate")
@click.option("--checkpoint", required=True, type=click.Path(path_type=Path), help="model.pt or a run folder.")
@click.option("--data", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="The dataset the model was trained on (its train split is used).")
@click.option("--views", default=2, show_default=True, type=click.IntRange(1))
@click.option("--items", default=DEFAULT_ITEMS, show_default=True, type=click.IntRange(1), help="Training items.")
@click.option("--points", default=DEFAULT_POINTS, show_default=True, type=click.IntRange(1000),
              help="Uniform points per item.")
@click.option("--criterion", type=click.Choice(CRITERIA), default="fscore", show_default=True,
              help="Choose the level by surface F-score or by volumetric IoU (both are printed).")
@click.option("--parts/--no-parts", default=False, show_default=True,
              help="Also give each part its own level (by its own F-score, at most the shape's).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the calibrated model here [default: over the checkpoint].")
@click.option("--progress/--no-progress", default=True, show_default=True)
@user_errors
def calibrate_command(checkpoint, data, views, items, points, criterion, parts, out, progress):
    """Choose the mesh surface level (occupancy probability) on training items and store it in the model.

    \b
    Examples:
      strobenet calibrate --checkpoint runs/laptop/model.pt --data /tmp/laptop_default
      strobenet calibrate --checkpoint runs/laptop/model.pt --data /tmp/laptop_default --parts
    """
    result = calibrate_model(checkpoint, data, views=views, items=items, points=points, criterion=criterion,
                             parts=parts, out=out, progress=progress)
    click.echo(format_calibration(result))
    click.echo(f"mesh_threshold {result['previous']} -> {result['best']} (by {result['criterion']})")
    if parts:
        click.echo("mesh_part_thresholds " + ", ".join(f"{name} {level:g}" for name, level
                                                       in zip(result["parts"], result["part_levels"], strict=True)))


def format_calibration(result: dict) -> str:
    """The per-level scores of a :func:`calibrate_threshold` result as a small table."""
    lines = ["level    " + "  ".join(f"{level:5.2f}" for level in result["levels"])]
    for key, name in (("iou", "IoU"), ("fscore", f"F@{result['fscore_tau']:g}")):
        lines.append(f"{name:<8} " + "  ".join(f"{score:5.3f}" for score in result[key]))
    for part, scores in zip(result.get("parts", ()), result.get("part_fscore", ()), strict=True):
        lines.append(f"F {part:<6} " + "  ".join(f"{score:5.3f}" for score in scores))
    return "\n".join(lines)
