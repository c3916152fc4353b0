"""Score a fitted method on a dataset's test split: samples, predictions, metrics, aggregation.

Samples: one per test (instance, pose) of the category, as ``MultiViewDataset`` makes them
(``deterministic=True``): the item's FIRST view shows pose t (the target of the ``input``
setting), the other views are drawn by the profile's ``view_mode`` (``stroboscope``: other
poses, the paper's setting). With ``max_samples`` > 0 a fixed subset is taken: the first
``max_samples`` of a permutation seeded by (seed, category) — the same subset for every method
and view count. Each target shape (an instance's canonical shape, or its shape in pose t) gets
its IoU points, their ground-truth labels and its surface samples once, seeded by (seed, category,
instance, target), so every method and view count is scored at the same points; the prediction's
surface samples are seeded by (seed, category, instance, first view's pose).

Aggregation (METHOD.md): failures score IoU 0 and the worst CD / CD-L1 of the whole run (over
all categories of this evaluation); mean and population std per category, n counts failures;
the means are unweighted means over categories.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import trimesh

from benchmark.ground_truth import canonical_mesh, posed_mesh
from benchmark.meshing import mesh_from_occupancy
from benchmark.methods import Method, MethodUnavailableError, Prediction
from benchmark.metrics import (
    MetricsConfig,
    SampleScore,
    TargetSamples,
    score_prediction,
    target_samples,
)
from benchmark.profiles import Profile
from datagen.reader import Dataset, MultiViewDataset
from datagen.seeding import derive_seed, rng_for

METRICS = ("cd", "cd_l1", "iou")


@dataclass
class SampleResult:
    """One scored sample (see the report schema's ``sample``)."""

    category: str
    instance: str
    pose: int
    view_poses: list[int]
    view_indices: list[int]
    iou: float
    cd: float | None
    cd_l1: float | None
    failed: bool
    error: str | None
    seconds: float

    def to_dict(self) -> dict:
        return asdict(self)


def sample_indices(items: MultiViewDataset, max_samples: int, seed: int, category: str) -> list[int]:
    """Indices of the items to score: all, or a fixed seeded subset of ``max_samples``."""
    indices = list(range(len(items)))
    if 0 < max_samples < len(indices):
        order = np.random.default_rng(derive_seed(seed, "benchmark-subset", category)).permutation(len(indices))
        indices = sorted(int(i) for i in order[:max_samples])
    return indices


def evaluate_category(method: Method, dataset: Dataset, category: str, setting: str, num_views: int,
                      profile: Profile, seed: int, log: Callable[[str], None] = lambda s: None,
                      on_prediction: Callable[[SampleResult, Prediction, trimesh.Trimesh], None] | None = None,
                      ) -> list[SampleResult]:
    """Predict and score every sample of ``category``'s test split with ``num_views`` views."""
    items = MultiViewDataset(dataset, category, "test", num_views, mode=profile.view_mode, occupancy_points=None,
                             seed=seed, deterministic=True, fields=("rgb",) if method.uses_images else ())
    if len(items) == 0:
        raise ValueError(f"{dataset.root}: no test samples of {category!r}")
    volume = dataset.volume(category, posed=setting == "input")
    targets: dict[tuple[str, int], tuple[trimesh.Trimesh, TargetSamples]] = {}
    results = []
    for index in sample_indices(items, profile.max_samples, seed, category):
        key, t0 = items.item_key(index)
        poses, views = items.choose(index)
        start = time.perf_counter()
        target = -1 if setting == "canonical" else int(t0)  # the canonical shape is one target per instance
        if (key.name, target) not in targets:
            record = items.record(items.instance_keys.index(key))
            gt = canonical_mesh(record) if setting == "canonical" else posed_mesh(record, t0)
            rng = rng_for(seed, "benchmark-target", category, key.name, "canonical" if target < 0 else target)
            targets[key.name, target] = gt, target_samples(gt, volume, profile.metrics, rng=rng)
        gt, samples = targets[key.name, target]
        if method.uses_images:
            rgb = items[index]["rgb"]
            view_list = [{"rgb": rgb[q]} for q in range(num_views)]
        else:
            view_list = [{} for _ in range(num_views)]
        score, prediction = _predict_and_score(method, view_list, samples, volume, profile.metrics,
                                               rng_for(seed, "benchmark-sample", category, key.name, t0))
        result = SampleResult(category, key.name, int(t0), [int(p) for p in poses], [int(v) for v in views],
                              score.iou, score.cd, score.cd_l1, score.failed, score.error,
                              time.perf_counter() - start)
        if result.failed:
            log(f"  {category}/{key.name} pose {t0}: FAILED ({result.error})")
        if on_prediction is not None and prediction is not None:
            on_prediction(result, prediction, gt)
        results.append(result)
    return results


def _predict_and_score(method: Method, views: list[dict], target: TargetSamples, volume,
                       metrics: MetricsConfig, rng: np.random.Generator) -> tuple[SampleScore, Prediction | None]:
    try:
        prediction = method.predict(views)
    except (MethodUnavailableError, KeyboardInterrupt):
        raise
    except Exception as error:  # noqa: BLE001 - a failed prediction is scored and counted, never skipped
        return SampleScore.failure(f"predict raised {type(error).__name__}: {error}"), None
    if not isinstance(prediction, Prediction):
        return SampleScore.failure(f"predict returned {type(prediction).__name__}, not a Prediction"), None
    if prediction.empty:
        return SampleScore.failure("empty prediction"), prediction
    if prediction.occupancy is not None:
        mesh = prediction.mesh
        if mesh is None:
            mesh = mesh_from_occupancy(prediction.occupancy, volume, metrics.mesh_resolution)
        return score_prediction(prediction.occupancy, target, metrics, rng=rng, pred_mesh=mesh), prediction
    return score_prediction(prediction.mesh, target, metrics, rng=rng), prediction


# ------------------------------------------------------------------ aggregation
def _stat(values: list[float]) -> dict:
    if not values:
        return {"mean": None, "std": None, "n": 0, "failures": 0}
    array = np.asarray(values, dtype=np.float64)
    return {"mean": float(array.mean()), "std": float(array.std()), "n": len(values), "failures": 0}


def summarize(samples: list[SampleResult]) -> tuple[dict, dict]:
    """(per category {cd, cd_l1, iou: {mean, std, n, failures}}, means over categories {cd, cd_l1, iou}).

    Failed samples count in n and failures; their CD / CD-L1 are the worst of the run
    (None when no sample of the run succeeded), their IoU is what was scored (0 when empty).
    """
    worst = {}
    for metric in ("cd", "cd_l1"):
        values = [getattr(s, metric) for s in samples if getattr(s, metric) is not None]
        worst[metric] = max(values) if values else None
    categories: dict[str, dict] = {}
    for category in dict.fromkeys(s.category for s in samples):
        mine = [s for s in samples if s.category == category]
        failures = sum(s.failed for s in mine)
        stats = {}
        for metric in METRICS:
            if metric == "iou":
                values = [s.iou for s in mine]
            else:
                filled = [getattr(s, metric) if getattr(s, metric) is not None else worst[metric] for s in mine]
                values = [v for v in filled if v is not None]
            stat = _stat(values)
            stat["n"], stat["failures"] = len(mine), failures
            stats[metric] = stat
        categories[category] = stats
    means = {}
    for metric in METRICS:
        values = [c[metric]["mean"] for c in categories.values()]
        means[metric] = float(np.mean(values)) if values and all(v is not None for v in values) else None
    return categories, means
