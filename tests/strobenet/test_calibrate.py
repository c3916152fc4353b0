"""Choosing the mesh surface level on training items (strobenet.calibrate)."""

import shutil
import types

import pytest
import torch
import trimesh
from click.testing import CliRunner

import strobenet.evaluate
from strobenet.api import load_model
from strobenet.calibrate import calibrate_threshold
from strobenet.cli import main
from training.calibration import CRITERIA, LEVELS, surface_fscore


class FixedOccupancy:
    """A model whose occupancy function is ``field`` (queries (M, 3) -> probabilities), whatever the images."""

    def __init__(self, config, field):
        self.config, self.field = config, field

    def eval(self):
        return self

    def infer(self, rgb):
        return types.SimpleNamespace(points=torch.full((5, 3), 0.5), point_features=torch.zeros(5, 1),
                                     point_views=torch.zeros(5, dtype=torch.int64))

    def occupancy_function(self, points, features, views=None, num_views=None):
        return self.field


def _box(low, high):
    return trimesh.creation.box(bounds=[low, high])


def _inside(q, low, high):
    return ((q >= torch.tensor(low)) & (q <= torch.tensor(high))).all(dim=-1)


def test_an_under_confident_model_gets_a_level_below_its_inside_probability(smoke_run, tiny_dataset, monkeypatch):
    """Occupancy 0.29 inside a sphere of radius 0.3 at the cube centre, 0.1 outside."""
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.3)
    sphere.apply_translation([0.5, 0.5, 0.5])
    monkeypatch.setattr(strobenet.evaluate, "truth_shape", lambda record: types.SimpleNamespace(meshes=[sphere]))
    model = FixedOccupancy(load_model(smoke_run).config,
                           lambda q: torch.where((q - 0.5).norm(dim=-1) < 0.3, 0.29, 0.1))
    for criterion in CRITERIA:
        result = calibrate_threshold(model, tiny_dataset, "laptop", views=2, items=2, points=4000,
                                     criterion=criterion, resolution=32)
        assert result["criterion"] == criterion and result["items"] == 2
        assert result["best"] in (0.15, 0.2, 0.25)  # the levels whose surface is the sphere
        for key in CRITERIA:
            scores = dict(zip(result["levels"], result[key], strict=True))
            assert scores[0.15] > 0.9 and scores[0.25] > 0.9  # polygonal sphere vs exact ball
            assert scores[0.3] == 0.0 and scores[0.5] == 0.0  # nothing inside: empty


def test_the_fscore_keeps_a_blurred_thin_part_that_iou_drops(smoke_run, tiny_dataset, monkeypatch):
    """A block with a thin plate on it; the model is sure of the block (0.6) but gives the plate
    only 0.35, spread over three times its thickness: IoU is better without the plate, the
    surface F-score (and the picture) better with it."""
    block, plate = ([0.2, 0.2, 0.2], [0.8, 0.8, 0.4]), ([0.2, 0.78, 0.4], [0.8, 0.82, 0.9])
    blurred = ([0.2, 0.74, 0.4], [0.8, 0.86, 0.9])
    meshes = [_box(*block), _box(*plate)]
    monkeypatch.setattr(strobenet.evaluate, "truth_shape", lambda record: types.SimpleNamespace(meshes=meshes))
    model = FixedOccupancy(load_model(smoke_run).config, lambda q: torch.where(
        _inside(q, *block), 0.6, torch.where(_inside(q, *blurred), 0.35, 0.1)))
    by = {c: calibrate_threshold(model, tiny_dataset, "laptop", views=2, items=1, points=20000, criterion=c,
                                 resolution=64, tau=0.06) for c in CRITERIA}
    assert by["iou"]["best"] >= 0.35 and by["fscore"]["best"] <= 0.3
    fscore = dict(zip(by["fscore"]["levels"], by["fscore"]["fscore"], strict=True))
    assert fscore[0.3] > 0.9 > fscore[0.4]  # measured 0.99 vs 0.8
    assert by["iou"]["iou"] == by["fscore"]["iou"]  # both criteria score the same levels alike


def test_an_unknown_criterion_is_refused(smoke_run, tiny_dataset):
    with pytest.raises(ValueError, match="Unknown criterion 'chamfer'. Valid values are: fscore, iou"):
        calibrate_threshold(load_model(smoke_run), tiny_dataset, "laptop", criterion="chamfer")


def test_surface_fscore_of_identical_near_and_far_surfaces():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    truth = trimesh.sample.sample_surface(sphere, 5000, seed=1)[0]
    assert surface_fscore(sphere, truth) > 0.99
    assert surface_fscore(sphere.copy().apply_translation([0.01, 0, 0]), truth) > 0.9  # within tau 0.02
    assert surface_fscore(sphere.copy().apply_translation([1.0, 0, 0]), truth) == 0.0
    assert surface_fscore(trimesh.Trimesh(), truth) == 0.0


def test_calibrate_command_stores_the_level_in_the_model(smoke_run, tiny_dataset, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    result = CliRunner().invoke(main, ["calibrate", "--checkpoint", str(run), "--data", str(tiny_dataset),
                                       "--items", "2", "--points", "2000", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "IoU" in result.output and "F@0.02" in result.output and "(by fscore)" in result.output
    model = load_model(run / "model.pt")
    calibration = model.run_info["calibration"]
    assert model.config.mesh_threshold == calibration["best"] and calibration["best"] in LEVELS
    for key in CRITERIA:
        assert len(calibration[key]) == len(LEVELS) and all(0 <= v <= 1 for v in calibration[key])
    # the weights are untouched
    before = load_model(smoke_run)
    for key, value in before.state_dict().items():
        torch.testing.assert_close(model.state_dict()[key], value)


def test_training_with_calibrate_items_records_the_calibration(smoke_run):
    model = load_model(smoke_run)
    calibration = model.run_info["calibration"]
    assert calibration["previous"] == 0.5 and calibration["items"] == 2 and calibration["split"] == "train"
    assert calibration["criterion"] == "fscore"  # the profile's default
    assert model.config.mesh_threshold == calibration["best"]


def test_calibrate_command_rejects_a_missing_checkpoint(tiny_dataset, tmp_path):
    result = CliRunner().invoke(main, ["calibrate", "--checkpoint", str(tmp_path / "none.pt"), "--data",
                                       str(tiny_dataset)])
    assert result.exit_code == 2 and "does not exist" in result.output
