"""The surface level of a trained OccNet, chosen on training items as StrobeNet's is.

The paper meshes both methods at probability 0.5. A briefly trained OccNet (the ``cpu``
profile, 500 steps) is as under-confident on the thin laptop lid as a briefly trained StrobeNet:
measured on the 2-view OccNet-C of the ``cpu`` suite, its probability peaked at 0.58 on every
training item, and the 0.5 surface kept little more than the base (mean surface F-score 0.47 on
8 training items, against 0.60 at level 0.35). StrobeNet's meshes are cut at a level chosen on
training items (``training.calibration``, the rule StrobeNet uses too); a baseline cut at 0.5 would be compared on another
footing. :func:`calibrate_level` scores the same candidate levels by the same criteria on the
OccNet's own training items, and :func:`write_calibration` stores the choice beside the
checkpoint (``calibration.json``), where ``baselines.api.load_model`` finds it. Test data is
never looked at.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

#: The file beside a checkpoint that holds the chosen level (read by baselines.api.load_model).
CALIBRATION_NAME = "calibration.json"


def calibrate_level(model, dataset, category: str, mode: str = "stroboscope", items: int = 16,
                    points: int = 20_000, criterion: str = "fscore", seed: int = 0,
                    progress: bool = False) -> dict:
    """Mean volumetric IoU and surface F-score over ``items`` evenly spaced training items of
    ``category`` for each of ``training.calibration.LEVELS``, ``model`` (an
    ``baselines.api.OccNetReconstructor``) meshed on its own grid over its own volume; ``best``
    is the level of the highest ``criterion`` score (the lowest such level on ties)."""
    import trimesh
    from tqdm import tqdm

    from baselines.evaluate import ground_truth_parts
    from baselines.mesh import grid_points
    from datagen.occupancy import inside_parts
    from datagen.reader import MultiViewDataset
    from datagen.seeding import rng_for
    from training.calibration import (
        CRITERIA,
        FSCORE_TAU,
        LEVELS,
        SURFACE_POINTS,
        choose_level,
        level_scores,
    )

    if criterion not in CRITERIA:
        raise ValueError(f"Unknown criterion {criterion!r}. Valid values are: {', '.join(CRITERIA)}")
    if items < 1:
        raise ValueError(f"items must be >= 1, got {items}")
    data = MultiViewDataset(dataset, category, "train", model.num_views, mode=mode, occupancy_points=None,
                            seed=seed, deterministic=True, fields=("rgb",))
    count = min(items, len(data))
    low, high = model.volume
    nodes, shape, _ = grid_points(low, high, model.resolution)
    logit_levels = [float(np.log(level / (1 - level))) for level in LEVELS]  # reconstruct() meshes logits
    scores = {"iou": np.zeros(len(LEVELS)), "fscore": np.zeros(len(LEVELS))}
    for index in tqdm([int(i * len(data) / count) for i in range(count)], desc="calibrate", disable=not progress):
        key, pose = data.item_key(index)
        record = data.record(data.instance_keys.index(key))
        parts = ground_truth_parts(record, None if model.target == "canonical" else int(pose))
        rng = rng_for(seed, "occnet-calibrate", category, key.name, int(pose))
        queries = low + rng.random((points, 3)) * (high - low)
        truth = inside_parts(parts, queries)
        surface = trimesh.sample.sample_surface(trimesh.util.concatenate(parts), SURFACE_POINTS, seed=seed)[0]
        rgb = data[index]["rgb"]
        code = model.code([{"rgb": rgb[v]} for v in range(model.num_views)])  # both calls run without gradients
        values = model.logits_for_code(code, queries.astype(np.float32))
        grid = model.logits_for_code(code, nodes).reshape(shape)
        ious, fscores = level_scores(values, truth, grid, (low, high), surface, FSCORE_TAU, seed, logit_levels)
        scores["iou"] += ious
        scores["fscore"] += fscores
    return {**choose_level(scores["iou"], scores["fscore"], count, criterion), "fscore_tau": FSCORE_TAU,
            "resolution": model.resolution, "items": count, "points": points, "split": "train",
            "views": model.num_views, "seed": seed}


def write_calibration(checkpoint: str | Path, result: dict) -> Path:
    """Write ``result`` (of :func:`calibrate_level`) atomically beside ``checkpoint``."""
    path = Path(checkpoint).parent / CALIBRATION_NAME
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(result, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def read_level(checkpoint: str | Path) -> float | None:
    """The level stored beside ``checkpoint``, or None when it was never calibrated."""
    path = Path(checkpoint).parent / CALIBRATION_NAME
    if not path.exists():
        return None
    try:
        level = float(json.loads(path.read_text())["best"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a calibration written by baselines.calibrate ({error}); "
                         "delete it to mesh at 0.5 or calibrate again") from error
    if not 0.0 < level < 1.0:
        raise ValueError(f"{path}: best level must be a probability in (0, 1), got {level}")
    return level


__all__ = ["CALIBRATION_NAME", "calibrate_level", "read_level", "write_calibration"]
