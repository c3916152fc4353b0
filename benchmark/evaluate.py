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

Joints and parts (METHOD.md), for methods that predict them (``Method.predicts_joints`` /
``predicts_parts``; for the others they are absent: null, never zero): each predicted joint
against the instance's true joint at the canonical articulation (axis error in degrees, axis-line
distance for revolute joints) and the first view's estimated joint value against pose t's
(degrees / NOCS units and metres); the part CD of every true part, from the same surface samples
as the CD, labelled by predicted and true part (``benchmark.metrics.parts``).

Aggregation (METHOD.md): failures score IoU 0 and the worst CD / CD-L1 of the whole run (over
all categories of this evaluation); a joint or part metric a sample lacks (a failed prediction,
a part with no predicted face) likewise takes the run's worst value of that metric; mean and
population std per category, n counts failures; the means are unweighted means over categories
(of the means over each category's joints or parts).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import trimesh

from benchmark.ground_truth import canonical_joint_labels, target_parts
from benchmark.meshing import mesh_from_occupancy
from benchmark.methods import Method, MethodUnavailableError, Prediction
from benchmark.metrics import (
    MetricsConfig,
    SampleScore,
    TargetSamples,
    score_joints,
    score_prediction,
    target_samples,
)
from benchmark.profiles import Profile
from datagen.reader import Dataset, MultiViewDataset
from datagen.seeding import derive_seed, rng_for

METRICS = ("cd", "cd_l1", "iou")
#: Joint metrics of a sample (see ``benchmark.metrics.joints.JointError``): axis_deg (degrees),
#: pivot (NOCS units, revolute), state (degrees revolute / NOCS units prismatic), state_m (metres, prismatic).
JOINT_METRICS = ("axis_deg", "pivot", "state", "state_m")
#: Means over categories of the joint and part metrics (units: degrees, NOCS units, degrees, NOCS
#: units, CD-L2 x1000).
JOINT_MEANS = ("axis_deg", "pivot", "state_deg", "state_nocs", "part_cd")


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
    joints: dict[str, dict] | None = None
    parts: dict[str, float | None] | None = None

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
    joints: dict[str, list] = {}
    results = []
    for index in sample_indices(items, profile.max_samples, seed, category):
        key, t0 = items.item_key(index)
        poses, views = items.choose(index)
        start = time.perf_counter()
        record = items.record(items.instance_keys.index(key))
        target = -1 if setting == "canonical" else int(t0)  # the canonical shape is one target per instance
        if (key.name, target) not in targets:
            gt, face_parts = target_parts(record, setting, t0)
            rng = rng_for(seed, "benchmark-target", category, key.name, "canonical" if target < 0 else target)
            targets[key.name, target] = gt, target_samples(gt, volume, profile.metrics, rng=rng, face_parts=face_parts)
        gt, samples = targets[key.name, target]
        if key.name not in joints:
            joints[key.name] = canonical_joint_labels(record)
        if method.uses_images:
            rgb = items[index]["rgb"]
            view_list = [{"rgb": rgb[q]} for q in range(num_views)]
        else:
            view_list = [{} for _ in range(num_views)]
        score, prediction = _predict_and_score(method, view_list, samples, volume, profile.metrics,
                                               rng_for(seed, "benchmark-sample", category, key.name, t0))
        true_values = [label.value for label in record.joint_labels(int(t0))]
        result = SampleResult(category, key.name, int(t0), [int(p) for p in poses], [int(v) for v in views],
                              score.iou, score.cd, score.cd_l1, score.failed, score.error,
                              time.perf_counter() - start,
                              _joint_errors(method, prediction, joints[key.name], true_values,
                                            record.nocs_frame.diagonal, log, f"{category}/{key.name} pose {t0}"),
                              _part_errors(method, score, record.part_names))
        if result.failed:
            log(f"  {category}/{key.name} pose {t0}: FAILED ({result.error})")
        if on_prediction is not None and prediction is not None:
            on_prediction(result, prediction, gt)
        results.append(result)
    return results


def _joint_errors(method: Method, prediction: Prediction | None, truth: list, true_values: list[float],
                  diagonal: float, log: Callable[[str], None], where: str) -> dict[str, dict] | None:
    """name -> {type, axis_deg, pivot, state, state_m} of each true joint; None when the method predicts
    no joints. A prediction without (usable) joints gives every value None (failures)."""
    if not method.predicts_joints:
        return None
    failed = {j.name: {"type": j.type, **dict.fromkeys(JOINT_METRICS)} for j in truth}
    if prediction is None or prediction.joints is None:
        return failed
    try:
        errors = score_joints(prediction.joints, prediction.joint_values, truth, true_values, diagonal)
    except ValueError as error:
        log(f"  {where}: joints not scored ({error})")
        return failed
    return {name: e.to_dict() for name, e in errors.items()}


def _part_errors(method: Method, score: SampleScore, part_names: list[str]) -> dict[str, float | None] | None:
    """part name -> part CD x1000 (None: no predicted point of that part, or no prediction); None when
    the method predicts no parts."""
    if not method.predicts_parts:
        return None
    values = score.parts or {}
    return {name: values.get(part_id) for part_id, name in enumerate(part_names, start=1)}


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
        mesh, parts = prediction.mesh, prediction.parts
        if mesh is None:
            mesh = mesh_from_occupancy(prediction.occupancy, volume, metrics.mesh_resolution)
        return score_prediction(prediction.occupancy, target, metrics, rng=rng, pred_mesh=mesh,
                                pred_parts=parts), prediction
    return score_prediction(prediction.mesh, target, metrics, rng=rng, pred_parts=prediction.parts), prediction


# ------------------------------------------------------------------ aggregation
def _stat(values: list[float]) -> dict:
    if not values:
        return {"mean": None, "std": None, "n": 0, "failures": 0}
    array = np.asarray(values, dtype=np.float64)
    return {"mean": float(array.mean()), "std": float(array.std()), "n": len(values), "failures": 0}


def summarize(samples: list[SampleResult]) -> tuple[dict, dict]:
    """(per category {cd, cd_l1, iou: {mean, std, n, failures}, joints, parts}, means over categories
    {cd, cd_l1, iou, axis_deg, pivot, state_deg, state_nocs, part_cd}).

    Failed samples count in n and failures; their CD / CD-L1 are the worst of the run
    (None when no sample of the run succeeded), their IoU is what was scored (0 when empty).
    joints: None when the method predicts none, else joint name -> {type, axis_deg, pivot, state,
    state_unit ("deg" | "nocs"), state_m}, each a stat (pivot None for prismatic joints, state_m None
    for revolute ones); parts: None, or part name -> stat of the part CD. A missing joint or part
    value takes the run's worst of that metric (:func:`_worst_joint_values`).
    """
    worst = {}
    for metric in ("cd", "cd_l1"):
        values = [getattr(s, metric) for s in samples if getattr(s, metric) is not None]
        worst[metric] = max(values) if values else None
    worst_joint = _worst_joint_values(samples)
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
        stats["joints"] = _joint_stats(mine, worst_joint)
        stats["parts"] = _part_stats(mine, worst_joint["part_cd"])
        categories[category] = stats
    means = {}
    for metric in METRICS:
        values = [c[metric]["mean"] for c in categories.values()]
        means[metric] = float(np.mean(values)) if values and all(v is not None for v in values) else None
    means.update(joint_means(categories))
    return categories, means


def _filled_stat(values: list[float | None], worst: float | None) -> dict:
    """Stat of ``values`` with each None (a failure) replaced by ``worst`` (left out where that is None too)."""
    stat = _stat([v if v is not None else worst for v in values if v is not None or worst is not None])
    stat["n"], stat["failures"] = len(values), sum(v is None for v in values)
    return stat


def _state_key(joint_type: str) -> str:
    return "state_deg" if joint_type == "revolute" else "state_nocs"


def _worst_joint_values(samples: list[SampleResult]) -> dict[str, float | None]:
    """The run's worst (largest) value of each joint metric over every category and joint (the
    joint state per unit: state_deg, state_nocs, state_m) and of the part CD over every part."""
    found: dict[str, list[float]] = {k: [] for k in ("axis_deg", "pivot", "state_deg", "state_nocs", "state_m",
                                                     "part_cd")}
    for sample in samples:
        for joint in (sample.joints or {}).values():
            for metric in ("axis_deg", "pivot", "state_m"):
                if joint.get(metric) is not None:
                    found[metric].append(joint[metric])
            if joint.get("state") is not None:
                found[_state_key(joint["type"])].append(joint["state"])
        found["part_cd"] += [v for v in (sample.parts or {}).values() if v is not None]
    return {k: max(v) if v else None for k, v in found.items()}


def _joint_stats(samples: list[SampleResult], worst: dict) -> dict | None:
    if any(s.joints is None for s in samples):
        return None
    out = {}
    for name, first in samples[0].joints.items():
        kind = first["type"]
        revolute = kind == "revolute"
        entry = {"type": kind, "state_unit": "deg" if revolute else "nocs"}
        entry["axis_deg"] = _filled_stat([s.joints[name]["axis_deg"] for s in samples], worst["axis_deg"])
        entry["pivot"] = _filled_stat([s.joints[name]["pivot"] for s in samples], worst["pivot"]) if revolute \
            else None
        entry["state"] = _filled_stat([s.joints[name]["state"] for s in samples], worst[_state_key(kind)])
        entry["state_m"] = None if revolute else \
            _filled_stat([s.joints[name]["state_m"] for s in samples], worst["state_m"])
        out[name] = entry
    return out


def _part_stats(samples: list[SampleResult], worst: float | None) -> dict | None:
    if any(s.parts is None for s in samples):
        return None
    return {name: _filled_stat([s.parts[name] for s in samples], worst) for name in samples[0].parts}


def joint_means(categories: dict[str, dict]) -> dict[str, float | None]:
    """Unweighted means over categories of each category's mean over its joints (axis_deg; pivot and
    state_deg over revolute joints, state_nocs over prismatic ones) and over its parts (part_cd);
    categories without such joints do not count; None when no category has a value, or one that
    should have one has none (absent or only failures)."""
    per_category: dict[str, list[float | None]] = {k: [] for k in JOINT_MEANS}
    for stats in categories.values():
        joints, parts = stats.get("joints"), stats.get("parts")
        if joints is None:
            for k in ("axis_deg", "pivot", "state_deg", "state_nocs"):
                per_category[k].append(None)
        else:
            groups = {"axis_deg": [j["axis_deg"] for j in joints.values()],
                      "pivot": [j["pivot"] for j in joints.values() if j["type"] == "revolute"],
                      "state_deg": [j["state"] for j in joints.values() if j["type"] == "revolute"],
                      "state_nocs": [j["state"] for j in joints.values() if j["type"] != "revolute"]}
            for k, group in groups.items():
                if group:
                    per_category[k].append(_mean_of_means(group))
        per_category["part_cd"].append(None if parts is None else _mean_of_means(list(parts.values())))
    return {k: float(np.mean(v)) if v and all(x is not None for x in v) else None
            for k, v in per_category.items()}


def _mean_of_means(stats: list[dict]) -> float | None:
    means = [s["mean"] for s in stats]
    return float(np.mean(means)) if means and all(m is not None for m in means) else None
