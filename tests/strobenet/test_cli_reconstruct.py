import json

import numpy as np
import pytest
import torch
import trimesh
import yourdfpy
from click.testing import CliRunner
from PIL import Image

from datagen.reader import open_dataset
from strobenet.cli import main


@pytest.fixture(scope="module")
def photos(tiny_dataset, tmp_path_factory):
    """Two test views of the tiny dataset as PNG/JPEG files, at another size than the model's, and masks."""
    folder = tmp_path_factory.mktemp("photos")
    dataset = open_dataset(tiny_dataset)
    record = dataset.instance(*dataset.instances("laptop", "test")[0])
    paths, masks = [], []
    for t, v, ext in ((0, 0, "png"), (1, 1, "jpg")):
        view = record.view(t, v, ("rgb", "mask"))
        Image.fromarray(view["rgb"]).resize((64, 48)).save(folder / f"view{t}.{ext}")
        Image.fromarray(view["mask"] * 255).resize((64, 48), Image.NEAREST).save(folder / f"mask{t}.png")
        paths.append(str(folder / f"view{t}.{ext}"))
        masks.append(str(folder / f"mask{t}.png"))
    return paths, masks


@pytest.fixture(scope="module")
def reconstruction(smoke_run, photos, tmp_path_factory):
    out = tmp_path_factory.mktemp("rec")
    paths, masks = photos
    result = CliRunner().invoke(main, ["reconstruct", "--checkpoint", str(smoke_run / "model.pt"), *paths,
                                       "--mask", masks[0], "--mask", masks[1], "--out", str(out),
                                       "--articulation", "lid=45deg", "--articulation", "lid=2.5rad"])
    assert result.exit_code == 0, result.output
    return out


def test_reconstruct_writes_every_output(reconstruction):
    out = reconstruction
    for name in ("mesh_canonical.obj", "mesh_canonical.glb", "points_canonical.ply", "joints.json", "sheet.png",
                 "reconstruction.json", "urdf/laptop.urdf", "reposed/lid=45deg.obj", "reposed/lid=45deg_network.obj",
                 "reposed/lid=2.5rad.obj"):
        assert (out / name).is_file(), name
    joints = json.loads((out / "joints.json").read_text())["joints"]
    assert [j["name"] for j in joints] == ["lid"] and len(joints[0]["view_values"]) == 2
    assert abs(np.linalg.norm(joints[0]["axis"]) - 1) < 1e-5
    summary = json.loads((out / "reconstruction.json").read_text())
    assert summary["category"] == "laptop" and summary["points"] > 0
    assert Image.open(out / "sheet.png").size[0] > 500
    cloud = trimesh.load(out / "points_canonical.ply")
    assert len(cloud.vertices) == summary["points"]


def test_urdf_loads_in_yourdfpy_and_moves(reconstruction):
    robot = yourdfpy.URDF.load(str(reconstruction / "urdf" / "laptop.urdf"))
    assert robot.joint_names == ["lid"]
    joint = robot.joint_map["lid"]
    np.testing.assert_allclose([joint.limit.lower, joint.limit.upper], np.radians([-70, 70]), atol=1e-9)
    rest = robot.get_transform("lid", "base").copy()
    robot.update_cfg({"lid": 0.5})
    moved = robot.get_transform("lid", "base")
    assert np.abs(moved[:3, :3] - rest[:3, :3]).max() > 0.1
    angle = np.degrees(np.arccos((np.trace(moved[:3, :3] @ rest[:3, :3].T) - 1) / 2))
    assert abs(angle - np.degrees(0.5)) < 1e-4


def test_python_api_reconstruct_and_repose(smoke_run, tiny_dataset):
    from strobenet.api import load_model

    model = load_model(smoke_run)
    dataset = open_dataset(tiny_dataset)
    record = dataset.instance(*dataset.instances("laptop", "test")[0])
    views = []
    for t in range(2):
        view = record.view(t, 0, ("rgb", "mask"))
        views.append({"rgb": torch.from_numpy(view["rgb"]).permute(2, 0, 1).float() / 255,
                      "mask": view["mask"].astype(np.float32)})
    rec = model.reconstruct(views)
    assert rec.points.shape[1] == 3 and len(rec.part_ids) == len(rec.points)
    assert set(np.unique(rec.part_ids)) <= {1, 2}
    assert rec.joints[0].name == "lid" and rec.view_values.shape == (2, 1)
    if len(rec.mesh_canonical.vertices):
        np.testing.assert_allclose(rec.repose([0.0]).vertices, rec.mesh_canonical.vertices, atol=1e-12)
        there = rec.repose({"lid": 0.6})
        assert there.vertices.shape == rec.mesh_canonical.vertices.shape
    np.testing.assert_allclose(rec.network_points([0.0]).numpy(), rec.points, atol=1e-6)
    with pytest.raises(ValueError, match="Unknown joint"):
        rec.repose({"hinge": 0.1})


@pytest.fixture
def bad_files(tmp_path):
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "text.jpg").write_text("not an image")
    Image.new("L", (64, 48), 0).save(tmp_path / "blank_mask.png")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    (tmp_path / "corrupt.pt").write_bytes(b"\x00garbage")
    return tmp_path


@pytest.mark.parametrize("extra, message", [
    (["{bad}/empty.png"], "cannot read image"),
    (["{bad}/text.jpg"], "cannot read image"),
    (["{bad}/missing.png"], "does not exist"),
    (["{photo}", "--articulation", "hinge=10deg"], "Unknown joint 'hinge'. Valid values are: lid"),
    (["{photo}", "--articulation", "lid=170deg"], "outside its limits [20, 160] deg"),
    (["{photo}", "--articulation", "lid=45"], None),  # bare numbers are the manifest's unit: fine
    (["{photo}", "--articulation", "lid=0.5m"], "joint 'lid' takes deg"),
    (["{photo}", "--articulation", "lid45"], "expected joint=value"),
    (["{photo}", "--category", "oven"], "is a 'laptop' model, not 'oven'"),
    (["{photo}", "--mask", "{bad}/blank_mask.png"], "is empty (no foreground pixel)"),
    (["{photo}", "{photo}", "--mask", "{bad}/blank_mask.png"], "give one mask per image"),
])
def test_bad_input_is_one_line_and_exit_2(smoke_run, photos, bad_files, tmp_path, extra, message):
    args = [a.format(bad=bad_files, photo=photos[0][0]) for a in extra]
    result = CliRunner().invoke(main, ["reconstruct", "--checkpoint", str(smoke_run / "model.pt"), *args,
                                       "--out", str(tmp_path / "o"), "--no-sheet"])
    if message is None:
        assert result.exit_code == 0, result.output
        return
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert len(result.output.strip().splitlines()) == 1


@pytest.mark.parametrize("name, message", [("other.pt", "not a strobenet checkpoint"),
                                           ("corrupt.pt", "corrupted or not a checkpoint"),
                                           ("nothing.pt", "does not exist")])
def test_wrong_checkpoints_are_refused(photos, bad_files, tmp_path, name, message):
    result = CliRunner().invoke(main, ["reconstruct", "--checkpoint", str(bad_files / name), photos[0][0],
                                       "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and message in result.output


def test_a_harness_checkpoint_of_another_method_is_refused(photos, tmp_path):
    from training.loop import save_checkpoint

    save_checkpoint(tmp_path / "occnet.pt", {"model": {}, "config": {"train": {}, "method": "occnet-c"}, "step": 1})
    result = CliRunner().invoke(main, ["reconstruct", "--checkpoint", str(tmp_path / "occnet.pt"), photos[0][0],
                                       "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "not a strobenet checkpoint" in result.output
