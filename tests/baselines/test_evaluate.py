"""``baselines.evaluate``: ground truth from the stored part meshes, IoU, and the reconstruct -> evaluate CLI."""

import json

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from baselines.cli import main
from baselines.evaluate import evaluate_meshes, ground_truth_parts, iou
from datagen.occupancy import inside_parts
from datagen.reader import open_dataset


def test_iou_against_a_naive_count():
    rng = np.random.default_rng(0)
    a, b = rng.random(1000) > 0.5, rng.random(1000) > 0.3
    both = sum(1 for x, y in zip(a, b, strict=True) if x and y)
    either = sum(1 for x, y in zip(a, b, strict=True) if x or y)
    assert iou(a, b) == pytest.approx(both / either)
    assert iou(np.zeros(5, bool), np.zeros(5, bool)) == 0.0


def test_ground_truth_meshes_reproduce_the_stored_labels(tiny_laptops):
    dataset = open_dataset(tiny_laptops)
    for key in dataset.instances("laptop"):
        record = dataset.instance(*key)
        for pose in (None, 0, 1):
            points, labels = record.occupancy(pose)
            agree = np.mean(inside_parts(ground_truth_parts(record, pose), points.astype(np.float64)) == (labels > 0))
            assert agree > 0.99, (key, pose, agree)


def _index(folder, data, target, entries, volume):
    folder.mkdir(parents=True, exist_ok=True)
    index = {"method": "test", "target": target, "num_views": 1, "volume": volume, "resolution": 0, "step": 0,
             "untrained": False, "data": str(data), "split": "test", "items": entries}
    (folder / "index.json").write_text(json.dumps(index))


def test_the_truth_scores_one_and_nothing_scores_zero(tiny_laptops, tmp_path):
    dataset = open_dataset(tiny_laptops)
    key = dataset.instances("laptop", "test")[0]
    record = dataset.instance(*key)
    truth = trimesh.util.concatenate(ground_truth_parts(record, 1))
    truth.export(tmp_path / "truth.ply")
    entry = {"category": "laptop", "split": "test", "instance": key.name, "pose": 1}
    volume = [v.tolist() for v in dataset.volume("laptop", posed=True)]
    _index(tmp_path, tiny_laptops, "posed", [{**entry, "mesh": "truth.ply", "faces": len(truth.faces)},
                                             {**entry, "mesh": "none.ply", "faces": 0}], volume)
    metrics = evaluate_meshes(tmp_path, points=20_000, progress=False)
    assert metrics["per_item"][0]["iou"] > 0.99
    assert metrics["per_item"][1]["iou"] == 0.0
    assert metrics["gt_agreement_min"] > 0.99


def test_reconstruct_then_evaluate_from_the_command_line(smoke_run, tmp_path):
    data, out = smoke_run
    meshes = tmp_path / "meshes"
    result = CliRunner().invoke(main, ["reconstruct", "--checkpoint", str(out / "checkpoint.pt"), "--data", str(data),
                                       "--out", str(meshes), "--no-progress"])
    assert result.exit_code == 0, result.output
    index = json.loads((meshes / "index.json").read_text())
    assert [(e["instance"], e["pose"]) for e in index["items"]] == [("test_00000", 0), ("test_00000", 1)]
    assert all(e["pose_index"][0] == e["pose"] and len(e["view_index"]) == 2 for e in index["items"])
    assert index["target"] == "posed" and index["step"] == 3
    result = CliRunner().invoke(main, ["evaluate", "--meshes", str(meshes), "--points", "5000", "--no-progress"])
    assert result.exit_code == 0, result.output
    metrics = json.loads((meshes / "metrics.json").read_text())
    assert metrics["items"] == 2 and all(0 <= r["iou"] <= 1 for r in metrics["per_item"])
    assert "occnet-f (step 3): IoU" in result.output
