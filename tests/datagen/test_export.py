"""datagen.export and ``datagen export`` on a fake dataset: files, lossless round trips, errors."""

import json

import numpy as np
import OpenEXR
import pytest
from click.testing import CliRunner
from PIL import Image

from datagen.cli import main
from datagen.export import ExportConfig, export_subset, read_exr, write_exr
from datagen.reader import open_dataset

from .fake_dataset import write_fake_dataset

VIEW_FILES = ("rgb.png", "parts.png", "mask.png", "depth.exr", "nocs.exr", "naocs.exr", "camera.json")


@pytest.fixture
def data(tmp_path):
    return write_fake_dataset(tmp_path / "data", categories=("laptop", "eyeglasses"), train=2, test=1, poses=3,
                              views=2)


def _files(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file())


def test_export_writes_the_selected_files(data, tmp_path):
    out = tmp_path / "out"
    result = export_subset(ExportConfig(data, out, categories=("eyeglasses",), splits=("train",),
                                        instances=("train_00001",), poses=(0, 2), views=(1,)))
    base = "eyeglasses/train/train_00001"
    expected = ["export.json", f"{base}/instance.json", f"{base}/parts/frame.obj", f"{base}/parts/left.obj",
                f"{base}/parts/right.obj"]
    for t in (0, 2):
        expected.append(f"{base}/pose_{t:03d}/joints.json")
        expected += [f"{base}/pose_{t:03d}/view_01_{name}" for name in VIEW_FILES]
    assert _files(out) == sorted(expected)
    assert (result.instances, result.views, result.files) == (1, 2, len(expected))
    provenance = json.loads((out / "export.json").read_text())
    assert provenance["config_hash"] == open_dataset(data).config_hash
    assert provenance["selection"]["poses"] == [0, 2]


def test_export_round_trips_every_map_exactly(data, tmp_path):
    out = tmp_path / "out"
    export_subset(ExportConfig(data, out, categories=("laptop",), splits=("test",)))
    record = open_dataset(data).instance("laptop", "test", "test_00000")
    folder = out / "laptop/test/test_00000"
    for t in range(3):
        pose = record.pose(t)
        joints = json.loads((folder / f"pose_{t:03d}/joints.json").read_text())["joints"]
        for v in range(2):
            view = record.view(t, v)
            stem = folder / f"pose_{t:03d}/view_{v:02d}"
            assert np.array_equal(np.asarray(Image.open(f"{stem}_rgb.png")), view["rgb"])
            assert np.array_equal(np.asarray(Image.open(f"{stem}_parts.png")), view["part_ids"])
            assert np.array_equal(np.asarray(Image.open(f"{stem}_mask.png")), view["mask"] * 255)
            with OpenEXR.File(str(f"{stem}_nocs.exr")) as exr:  # channels are freed on exit
                assert exr.header()["compression"] == OpenEXR.ZIP_COMPRESSION
                pixels = exr.channels()["RGB"].pixels
                assert pixels.dtype == np.float32
                assert np.array_equal(pixels, view["nocs"].astype(np.float32))
            assert np.array_equal(read_exr(f"{stem}_naocs.exr")["RGB"], view["naocs"].astype(np.float32))
            assert np.array_equal(read_exr(f"{stem}_depth.exr")["Z"], view["depth"])
            camera = json.loads(open(f"{stem}_camera.json").read())
            assert np.array_equal(camera["intrinsics"], view["intrinsics"])
            assert np.array_equal(camera["extrinsics_world_to_camera"], view["extrinsics"])
            assert np.array_equal(camera["object_pose_object_to_world"], pose["object_pose"])
            assert camera["seed"] == int(view["seed"])
            assert np.array_equal(np.float32(joints[0]["camera"][f"view_{v:02d}"]["pivot"]), view["joint_pivot_cam"][0])
        assert np.array_equal(np.float32(joints[0]["pivot_nocs"]), pose["joint_pivot"][0])
        assert joints[0]["native_value"] == pose["joint_values"][0]
        assert joints[0]["value"] == pytest.approx(float(pose["joint_value"][0]))
    instance = json.loads((folder / "instance.json").read_text())
    assert [p["name"] for p in instance["parts"]] == ["base", "lid"]
    assert instance["joints"][0]["child"] == 2
    assert np.allclose(instance["nocs_frame"]["object_to_nocs"], record.nocs_frame.matrix)


def test_obj_meshes_round_trip(data, tmp_path):
    out = tmp_path / "out"
    export_subset(ExportConfig(data, out, instances=("test_00000",), poses=(0,), views=(0,)))
    meshes = open_dataset(data).instance("laptop", "test", "test_00000").part_meshes()
    for name, mesh in meshes.items():
        lines = (out / f"laptop/test/test_00000/parts/{name}.obj").read_text().splitlines()
        vertices = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
        faces = np.array([[int(i) - 1 for i in ln.split()[1:]] for ln in lines if ln.startswith("f ")])
        assert np.array_equal(vertices.astype(np.float32), mesh.vertices.astype(np.float32))
        assert np.array_equal(faces, mesh.faces)


def test_write_exr_makes_non_contiguous_arrays_contiguous(tmp_path):
    image = np.random.default_rng(0).random((6, 9, 3), dtype=np.float32)
    flipped = image[:, ::-1]  # a view with negative strides: OpenEXR would scramble it
    assert not flipped.flags.c_contiguous
    write_exr(tmp_path / "a.exr", {"RGB": flipped})
    write_exr(tmp_path / "z.exr", {"Z": image[..., 1]})
    assert np.array_equal(read_exr(tmp_path / "a.exr")["RGB"], flipped)
    assert np.array_equal(read_exr(tmp_path / "z.exr")["Z"], image[..., 1])


@pytest.mark.parametrize("config, message", [
    (dict(categories=("oven",)), "--category: unknown category oven. Valid values are: laptop, eyeglasses"),
    (dict(splits=("val",)), "--split: unknown split val. Valid values are: test, train"),
    (dict(instances=("train_00042",)), "--instances: unknown instance train_00042"),
    (dict(poses=(3,)), "--poses: unknown pose 3. Valid values are: 0, 1, 2"),
    (dict(views=(0, 5)), "--views: unknown view 5. Valid values are: 0, 1"),
])
def test_bad_selection_names_the_option(data, tmp_path, config, message):
    with pytest.raises(ValueError, match=message):
        export_subset(ExportConfig(data, tmp_path / "out", **config))
    assert not (tmp_path / "out").exists()  # nothing written


def test_cli_export(data, tmp_path):
    out = tmp_path / "out"
    runner = CliRunner()
    result = runner.invoke(main, ["export", str(data), str(out), "--category", "laptop", "--split", "train",
                                  "--instances", "train_00000,train_00001", "--poses", "1", "--views", "0,1",
                                  "--no-progress"])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == f"wrote {1 + 2 * (1 + 2 + 1 + 2 * 7)} files (2 instances, 4 views) under {out}"
    assert (out / "laptop/train/train_00001/pose_001/view_01_naocs.exr").is_file()
    result = runner.invoke(main, ["export", str(data), str(out), "--poses", "one"])
    assert result.exit_code == 2 and "expected comma-separated indices" in result.output
    result = runner.invoke(main, ["export", str(data), str(out), "--instances", "nope"])
    assert result.exit_code == 2
    assert "Error: --instances: unknown instance nope. Valid values are: test_00000, train_00000" in result.output
