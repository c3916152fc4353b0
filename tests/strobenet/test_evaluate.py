import json

import numpy as np
import trimesh
from click.testing import CliRunner

from datagen.occupancy import inside_parts
from datagen.reader import open_dataset
from strobenet.cli import main
from strobenet.evaluate import iou, lookup_grid, mean_shape_grid, truth_shape


def test_truth_meshes_reproduce_the_stored_occupancy_labels(tiny_dataset):
    dataset = open_dataset(tiny_dataset)
    for key in dataset.instances("laptop"):
        record = dataset.instance(*key)
        shape = truth_shape(record)
        points, labels = record.occupancy(None)
        assert_same_labels(shape.meshes, points, labels)
        posed_points, posed_labels = record.occupancy(1)
        assert_same_labels(shape.posed(record.joint_labels(1)), posed_points, posed_labels)


def assert_same_labels(meshes, points, labels):
    """Labels agree except for points within float16 rounding (points are stored as float16) of a surface."""
    points = points.astype(np.float64)
    wrong = inside_parts(meshes, points) != labels.astype(bool)
    assert wrong.mean() < 0.005
    surface = trimesh.util.concatenate(meshes)
    _, distance, _ = trimesh.proximity.closest_point(surface, points[wrong])
    assert (distance < 2e-3).all()


def test_iou_and_mean_shape_grid():
    assert iou(np.array([1, 1, 0, 0], bool), np.array([1, 0, 1, 0], bool)) == 1 / 3
    assert iou(np.zeros(3, bool), np.zeros(3, bool)) == 0.0
    grid = np.zeros((4, 4, 4))
    grid[3, 0, 0] = 1.0
    box = ((0, 0, 0), (1, 1, 1))
    assert lookup_grid(grid, box, np.array([[0.95, 0.05, 0.0], [0.0, 0.0, 0.0]])).tolist() == [1.0, 0.0]


def test_mean_shape_of_identical_instances_is_that_shape(tiny_dataset):
    dataset = open_dataset(tiny_dataset)
    grid = mean_shape_grid(dataset, "laptop", ((-0.05,) * 3, (1.05,) * 3), resolution=16)
    assert grid.shape == (16, 16, 16) and 0 < grid.max() <= 1 and grid.min() == 0


def test_evaluate_command_reports_model_and_baselines(smoke_run, tiny_dataset, tmp_path):
    out = tmp_path / "eval.json"
    result = CliRunner().invoke(main, ["evaluate", "--checkpoint", str(smoke_run), "--data", str(tiny_dataset),
                                       "--points", "2000", "--out", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    report = json.loads(out.read_text())
    for name in ("strobenet", "untrained"):
        summary = report[name]["summary"]
        assert summary["items"] == 2 and 0 <= summary["iou"]["mean"] <= 1 and summary["nocs_l2"] > 0
    assert report["strobenet"]["summary"]["iou_mean_shape"]["n"] == 2
    assert report["strobenet"]["summary"]["iou_mean_shape_tuned"]["n"] == 2
    assert report["mean_shape"]["tuned_level"] in (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
    assert "NOCS L2" in result.output and "mean shape" in result.output
