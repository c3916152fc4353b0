"""Choosing the mesh surface level on training items (strobenet.calibrate)."""

import shutil
import types

import torch
import trimesh
from click.testing import CliRunner

import strobenet.evaluate
from strobenet.api import load_model
from strobenet.calibrate import LEVELS, calibrate_threshold
from strobenet.cli import main


class UnderConfident:
    """A model whose occupancy is 0.3 inside a sphere of radius 0.3 at the cube centre, 0.1 outside."""

    def __init__(self, config):
        self.config = config

    def eval(self):
        return self

    def infer(self, rgb):
        return types.SimpleNamespace(points=torch.full((5, 3), 0.5), point_features=torch.zeros(5, 1))

    def occupancy_function(self, points, features):
        return lambda q: torch.where((q - 0.5).norm(dim=-1) < 0.3, 0.3, 0.1)


def test_an_under_confident_model_gets_a_level_below_its_inside_probability(smoke_run, tiny_dataset, monkeypatch):
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.3)
    sphere.apply_translation([0.5, 0.5, 0.5])
    monkeypatch.setattr(strobenet.evaluate, "truth_shape", lambda record: types.SimpleNamespace(meshes=[sphere]))
    model = UnderConfident(load_model(smoke_run).config)
    result = calibrate_threshold(model, tiny_dataset, "laptop", views=2, items=2, points=4000)
    scores = dict(zip(result["levels"], result["iou"], strict=True))
    assert result["best"] == 0.15 and result["items"] == 2  # the lowest of the tied levels in (0.1, 0.3)
    assert scores[0.15] > 0.95 and scores[0.25] > 0.95  # polygonal sphere vs exact ball
    assert scores[0.3] == 0.0 and scores[0.5] == 0.0


def test_calibrate_command_stores_the_level_in_the_model(smoke_run, tiny_dataset, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    result = CliRunner().invoke(main, ["calibrate", "--checkpoint", str(run), "--data", str(tiny_dataset),
                                       "--items", "2", "--points", "2000", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "train IoU per level" in result.output and "mesh_threshold" in result.output
    model = load_model(run / "model.pt")
    calibration = model.run_info["calibration"]
    assert model.config.mesh_threshold == calibration["best"] and calibration["best"] in LEVELS
    assert len(calibration["iou"]) == len(LEVELS) and all(0 <= v <= 1 for v in calibration["iou"])
    # the weights are untouched
    before = load_model(smoke_run)
    for key, value in before.state_dict().items():
        torch.testing.assert_close(model.state_dict()[key], value)


def test_training_with_calibrate_items_records_the_calibration(smoke_run):
    model = load_model(smoke_run)
    calibration = model.run_info["calibration"]
    assert calibration["previous"] == 0.5 and calibration["items"] == 2 and calibration["split"] == "train"
    assert model.config.mesh_threshold == calibration["best"]


def test_calibrate_command_rejects_a_missing_checkpoint(tiny_dataset, tmp_path):
    result = CliRunner().invoke(main, ["calibrate", "--checkpoint", str(tmp_path / "none.pt"), "--data",
                                       str(tiny_dataset)])
    assert result.exit_code == 2 and "does not exist" in result.output
