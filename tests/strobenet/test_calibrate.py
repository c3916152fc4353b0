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
from training.calibration import CRITERIA, LEVELS, choose_part_levels, surface_fscore


class FixedOccupancy:
    """A model whose occupancy function is ``field`` (queries (M, 3) -> probabilities), whatever the images."""

    def __init__(self, config, field, points=None, parts=None):
        self.config, self.field = config, field
        self.points = torch.full((5, 3), 0.5) if points is None else torch.as_tensor(points, dtype=torch.float32)
        self.parts = torch.ones(len(self.points), dtype=torch.int64) if parts is None else torch.as_tensor(parts)

    def eval(self):
        return self

    def infer(self, rgb):
        n = len(self.points)
        return types.SimpleNamespace(points=self.points, point_parts=self.parts, point_features=torch.zeros(n, 1),
                                     point_views=torch.zeros(n, dtype=torch.int64))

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


def test_a_thin_part_gets_its_own_lower_level_and_no_part_a_higher_one(smoke_run, tiny_dataset, monkeypatch):
    """The block-and-plate model above, the block's canonical points part 1 (base), the plate's
    part 2 (lid). By IoU the shape's level drops the plate; the plate's own F-score lowers its
    level to one that keeps it, and the block, whose own best level may be higher, keeps the shape's."""
    block, plate = ([0.2, 0.2, 0.2], [0.8, 0.8, 0.4]), ([0.2, 0.78, 0.4], [0.8, 0.82, 0.9])
    blurred = ([0.2, 0.74, 0.4], [0.8, 0.86, 0.9])
    meshes = [_box(*block), _box(*plate)]
    monkeypatch.setattr(strobenet.evaluate, "truth_shape", lambda record: types.SimpleNamespace(meshes=meshes))
    points = [[0.5, 0.5, 0.3], [0.3, 0.3, 0.3], [0.5, 0.8, 0.6], [0.5, 0.8, 0.8]]
    model = FixedOccupancy(load_model(smoke_run).config, lambda q: torch.where(
        _inside(q, *block), 0.6, torch.where(_inside(q, *blurred), 0.35, 0.1)), points, [1, 1, 2, 2])
    result = calibrate_threshold(model, tiny_dataset, "laptop", views=2, items=1, points=20000, criterion="iou",
                                 resolution=64, tau=0.06, parts=True)
    base, lid = result["part_levels"]
    assert result["parts"] == ["base", "lid"] and result["best"] >= 0.35  # the shape's level drops the plate
    assert lid <= 0.3 and base == result["best"]
    assert result["part_best"][0] >= result["best"]  # the block alone would go higher: capped
    lid_scores = dict(zip(LEVELS, result["part_fscore"][1], strict=True))
    assert lid_scores[0.3] > 0.9 > lid_scores[0.4]
    assert result["part_fscore"][0][LEVELS.index(0.5)] > 0.9  # the block's surface at every level below 0.6


def test_part_levels_are_capped_at_the_shapes_level():
    sums = [[0.1, 0.2, 0.9, 0.3, 0.2, 0.1, 0.0, 0.0], [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8]]
    chosen = choose_part_levels(sums, 1, cap=0.4)
    assert chosen["part_best"] == [LEVELS[2], 0.5] and chosen["part_levels"] == [LEVELS[2], 0.4]
    assert chosen["part_fscore"] == sums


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


def test_calibrate_parts_stores_a_level_per_part_and_a_plain_calibration_drops_them(smoke_run, tiny_dataset,
                                                                                     tmp_path):
    run = tmp_path / "run"
    shutil.copytree(smoke_run, run)
    args = ["calibrate", "--checkpoint", str(run), "--data", str(tiny_dataset), "--items", "2", "--points", "2000",
            "--no-progress"]
    result = CliRunner().invoke(main, [*args, "--parts"])
    assert result.exit_code == 0, result.output
    assert "F base" in result.output and "mesh_part_thresholds base " in result.output
    model = load_model(run / "model.pt")
    levels = model.config.mesh_part_thresholds
    assert len(levels) == 2 and all(level in LEVELS and level <= model.config.mesh_threshold for level in levels)
    assert list(levels) == model.run_info["calibration"]["part_levels"]
    assert CliRunner().invoke(main, args).exit_code == 0
    assert load_model(run / "model.pt").config.mesh_part_thresholds == ()


def test_reconstructions_mesh_at_the_models_part_levels(smoke_run, tiny_dataset):
    from strobenet.data import StrobeNetDataset
    from strobenet.mesh import grid_points

    model = load_model(smoke_run)
    item = StrobeNetDataset(tiny_dataset, "laptop", "test", 2, model.config.image_size, deterministic=True)[0]
    views = [{"rgb": rgb} for rgb in item["rgb"]]
    level = model.config.mesh_threshold
    one = model.reconstruct(views)
    model.config = model.config.replace(mesh_part_thresholds=(level, level))
    same = model.reconstruct(views)
    assert len(one.mesh_canonical.faces) > 0
    assert same.mesh_canonical.vertices.shape == one.mesh_canonical.vertices.shape
    # levels the field does not reach (which part a node takes is tested in test_mesh: part_levels)
    field = model.occupancy_function(torch.from_numpy(one.points), one._features, torch.from_numpy(one.point_views), 2)
    top = float(field(torch.from_numpy(grid_points(model.config.category.canonical_volume, 24))).max())
    out_of_reach = (1 + top) / 2
    model.config = model.config.replace(mesh_part_thresholds=(out_of_reach, out_of_reach))
    high = model.reconstruct(views)
    assert len(high.mesh_canonical.faces) == 0 and len(one.mesh_canonical.faces) > 0
    # network re-posing meshes at the model's levels as they are when it is called
    assert len(high.repose(list(one.view_values[0]), method="network").faces) == 0
    model.config = model.config.replace(mesh_part_thresholds=(level, level))
    assert len(high.repose(list(one.view_values[0]), method="network").faces) > 0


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
