"""datagen.reader on fake datasets written by the test (tests/datagen/fake_dataset.py)."""

import json
import pickle
import subprocess
import sys

import h5py
import numpy as np
import pytest

from datagen import reader
from datagen.reader import ITEM_FIELDS, DatasetError, InstanceKey, MultiViewDataset, open_dataset

from .fake_dataset import truncate, write_fake_dataset


@pytest.fixture
def data(tmp_path):
    return write_fake_dataset(tmp_path / "data", categories=("laptop", "eyeglasses"), train=3, test=1, poses=3,
                              views=4)


def _raw(root, category, split, name):
    """Every array and attribute of one instance, read with plain h5py (the oracle)."""
    manifest = json.loads((root / "manifest.json").read_text())
    shard = next(s for s in manifest["shards"] if s["category"] == category and s["split"] == split
                 and name in s["instances"])
    arrays = {}
    with h5py.File(root / shard["path"], "r") as f:
        g = f[name]
        g.visititems(lambda key, obj: arrays.__setitem__(key, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        attrs = dict(g.attrs)
    return arrays, attrs


# ------------------------------------------------------------------ manifest and instances
def test_open_dataset_lists_categories_splits_and_instances(data):
    ds = open_dataset(data)
    assert ds.format_version == "1.0"
    assert ds.categories == ["laptop", "eyeglasses"]
    assert ds.splits("laptop") == {"train": ["train_00000", "train_00001", "train_00002"], "test": ["test_00000"]}
    assert ds.instances("eyeglasses", "test") == [InstanceKey("eyeglasses", "test", "test_00000")]
    assert len(ds.instances()) == 8
    assert ds.shard_path(("laptop", "train", "train_00002")) == data / "laptop/train/shard-00001.h5"
    assert ds.image_size == (12, 16)
    low, high = ds.volume("laptop", posed=False)
    assert np.allclose(low, -0.05) and np.allclose(high, 1.05)


def test_missing_manifest_names_the_file(tmp_path):
    with pytest.raises(DatasetError, match=r"manifest\.json: not found"):
        open_dataset(tmp_path)


def test_corrupt_manifest_names_the_file(data):
    (data / "manifest.json").write_text('{"format_version": "1.0", ')
    with pytest.raises(DatasetError, match=r"manifest\.json: corrupt manifest, not valid JSON"):
        open_dataset(data)


def test_unknown_format_version_is_refused(data):
    manifest = json.loads((data / "manifest.json").read_text())
    manifest["format_version"] = "2.0"
    (data / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match=r"manifest\.json: field 'format_version': version '2.0' is not supported"):
        open_dataset(data)


@pytest.mark.parametrize("edit, field", [
    (lambda m: m.pop("shards"), "shards"),
    (lambda m: m["shards"][1].pop("sha256"), r"shards\[1\]\.sha256"),
    (lambda m: m["config"].__setitem__("width", "wide"), r"config\.width"),
    (lambda m: m["categories"]["laptop"].__setitem__("posed_volume", [[0, 0], [1, 1]]),
     r"categories\.laptop\.posed_volume"),
])
def test_malformed_manifest_names_the_field(data, edit, field):
    manifest = json.loads((data / "manifest.json").read_text())
    edit(manifest)
    (data / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match=rf"manifest\.json: field '{field}'"):
        open_dataset(data)


def test_unknown_category_and_split_list_valid_values(data):
    ds = open_dataset(data)
    with pytest.raises(DatasetError, match="Unknown category 'oven'.*Valid values are: laptop, eyeglasses"):
        ds.instances("oven")
    with pytest.raises(DatasetError, match="Unknown split 'val'.*Valid values are: test, train"):
        ds.instances("laptop", "val")


def test_instance_round_trips_every_field(data):
    ds = open_dataset(data)
    for key in ds.instances():
        arrays, attrs = _raw(data, *key)
        record = ds.instance(*key)
        assert (record.num_poses, record.num_views) == (3, 4)
        for t in range(record.num_poses):
            for v in range(record.num_views):
                view = record.view(t, v)
                assert set(view) == set(reader.VIEW_FIELDS)
                for name, value in view.items():
                    expected = arrays[f"views/{name}"][t, v]
                    assert value.dtype == expected.dtype and np.array_equal(value, expected), name
            pose = record.pose(t)
            for name, value in pose.items():
                assert np.array_equal(value, arrays[f"poses/{name}"][t]), name
            points, labels = record.occupancy(t)
            assert np.array_equal(points, arrays["poses/occ_points"][t])
            assert np.array_equal(labels, arrays["poses/occ_labels"][t])
            surface, normals = record.surface(t)
            assert np.array_equal(surface, arrays["poses/surface_points"][t])
            assert np.array_equal(normals, arrays["poses/surface_normals"][t])
            labels_t = record.joint_labels(t)
            assert [lab.name for lab in labels_t] == list(attrs["joint_names"])
            for k, lab in enumerate(labels_t):
                assert np.array_equal(lab.pivot, arrays["poses/joint_pivot"][t, k].astype(np.float64))
                assert lab.value == pytest.approx(float(arrays["poses/joint_value"][t, k]))
                assert (lab.parent, lab.child) == (int(attrs["joint_parents"][k]), k + 2)
        points, labels = record.occupancy()
        assert np.array_equal(points, arrays["canonical/occ_points"])
        assert np.array_equal(labels, arrays["canonical/occ_labels"])
        assert np.array_equal(record.surface()[1], arrays["canonical/surface_normals"])
        meshes = record.part_meshes()
        assert list(meshes) == list(attrs["part_names"]) == record.part_names
        for name, mesh in meshes.items():
            assert np.array_equal(mesh.vertices, arrays[f"parts/{name}/vertices"].astype(np.float64))
            assert np.array_equal(mesh.faces, arrays[f"parts/{name}/faces"])
        frame = record.nocs_frame
        assert frame.diagonal == attrs["nocs_diagonal"]
        assert np.array_equal(frame.rotation, attrs["nocs_rotation"])
        lower, upper, canonical = record.joint_limits()
        assert np.array_equal(lower, attrs["joint_lower"]) and np.array_equal(canonical, attrs["joint_canonical"])
        assert record.joint_types == list(attrs["joint_types"])


def test_view_index_out_of_range(data):
    record = open_dataset(data).instance("laptop", "train", "train_00000")
    with pytest.raises(IndexError, match="view 4 out of range 0..3"):
        record.view(0, 4)


def test_truncated_shard_raises_dataset_error_naming_the_shard(data):
    shard = data / "laptop/train/shard-00000.h5"
    truncate(shard)
    record = open_dataset(data).instance("laptop", "train", "train_00000")
    with pytest.raises(DatasetError, match=r"laptop/train/shard-00000\.h5: cannot read shard"):
        record.view(0, 0)


def test_corrupt_chunk_raises_dataset_error_naming_shard_and_field(data):
    shard = data / "laptop/train/shard-00000.h5"
    with h5py.File(shard, "r") as f:
        offset = f["train_00000/views/nocs"].id.get_chunk_info(0).byte_offset
    raw = bytearray(shard.read_bytes())
    raw[offset:offset + 64] = bytes(64)  # zero the start of one lzf-compressed chunk
    shard.write_bytes(bytes(raw))
    record = open_dataset(data).instance("laptop", "train", "train_00000")
    with pytest.raises(DatasetError, match=r"shard-00000\.h5: train_00000/views/nocs: cannot read"):
        record.view(0, 0)


def test_missing_and_incomplete_shards_raise(data):
    with h5py.File(data / "laptop/test/shard-00000.h5", "r+") as f:
        f.attrs["complete"] = False
    ds = open_dataset(data)
    with pytest.raises(DatasetError, match="shard is not complete"):
        ds.instance("laptop", "test", "test_00000").view(0, 0)
    (data / "eyeglasses/test/shard-00000.h5").unlink()
    with pytest.raises(DatasetError, match="shard listed in the manifest is missing"):
        ds.instance("eyeglasses", "test", "test_00000").pose(0)


def test_handles_open_lazily_once_per_process_and_reopen_after_fork(data, monkeypatch):
    ds = open_dataset(data)
    record = ds.instance("laptop", "train", "train_00000")
    assert ds._files._files == {}  # nothing opened by open_dataset or instance()
    record.view(0, 0)
    first = ds.open_shard(record.shard)
    assert ds.open_shard(record.shard) is first
    monkeypatch.setattr(reader.os, "getpid", lambda: -1)  # as seen from a forked child
    again = ds.open_shard(record.shard)
    assert again is not first and again.id.valid
    restored = pickle.loads(pickle.dumps(ds))  # spawn workers: handles never travel
    assert restored._files._files == {}
    assert np.array_equal(restored.instance("laptop", "train", "train_00000").view(0, 0)["rgb"],
                          record.view(0, 0)["rgb"])


# ------------------------------------------------------------------ multi-view items
def test_items_hold_every_field_with_shapes_dtypes_and_values(data):
    ds = MultiViewDataset(data, "eyeglasses", "train", num_views=2, occupancy_points=20)
    item = ds[4]
    Q, H, W, J, N = 2, 12, 16, 2, 20
    shapes = {
        "rgb": ((Q, 3, H, W), np.float32), "mask": ((Q, H, W), np.float32), "nocs": ((Q, 3, H, W), np.float32),
        "naocs": ((Q, 3, H, W), np.float32), "part_ids": ((Q, H, W), np.int64), "depth": ((Q, H, W), np.float32),
        "intrinsics": ((Q, 3, 3), np.float32), "extrinsics": ((Q, 4, 4), np.float32),
        "object_pose": ((Q, 4, 4), np.float32), "joint_pivot": ((Q, J, 3), np.float32),
        "joint_axis": ((Q, J, 3), np.float32), "joint_value": ((Q, J), np.float32),
        "joint_pivot_cam": ((Q, J, 3), np.float32), "joint_axis_cam": ((Q, J, 3), np.float32),
        "joint_type": ((J,), np.int64), "occ_canonical_points": ((N, 3), np.float32),
        "occ_canonical_labels": ((N,), np.float32), "occ_posed_points": ((N, 3), np.float32),
        "occ_posed_labels": ((N,), np.float32), "pose_index": ((Q,), np.int64), "view_index": ((Q,), np.int64),
        "instance": ((), np.int64),
    }
    assert set(item) == set(shapes) == set(ITEM_FIELDS) | {"pose_index", "view_index", "instance"}
    for name, (shape, dtype) in shapes.items():
        assert item[name].shape == shape and item[name].dtype == dtype, name
    key, t0 = ds.item_key(4)
    assert key == InstanceKey("eyeglasses", "train", "train_00001") and t0 == 1
    assert int(item["instance"]) == 1 and np.all(item["pose_index"] == t0)
    arrays, _ = _raw(data, *key)
    for q, (t, v) in enumerate(zip(item["pose_index"], item["view_index"], strict=True)):
        assert np.array_equal(item["rgb"][q], arrays["views/rgb"][t, v].transpose(2, 0, 1) / np.float32(255))
        assert np.array_equal(item["nocs"][q], arrays["views/nocs"][t, v].transpose(2, 0, 1).astype(np.float32))
        assert np.array_equal(item["naocs"][q], arrays["views/naocs"][t, v].transpose(2, 0, 1).astype(np.float32))
        assert np.array_equal(item["part_ids"][q], arrays["views/part_ids"][t, v])
        assert np.array_equal(item["mask"][q], arrays["views/mask"][t, v])
        assert np.array_equal(item["depth"][q], arrays["views/depth"][t, v])
        assert np.allclose(item["intrinsics"][q], arrays["views/intrinsics"][t, v])
        assert np.array_equal(item["joint_pivot"][q], arrays["poses/joint_pivot"][t])
        assert np.array_equal(item["joint_value"][q], arrays["poses/joint_value"][t])
        assert np.array_equal(item["joint_axis_cam"][q], arrays["views/joint_axis_cam"][t, v])
    assert 0 <= item["rgb"].min() and item["rgb"].max() <= 1
    assert item["joint_type"].tolist() == [0, 0]
    # occupancy: N distinct stored points with their labels; posed = the first view's pose
    for shape, stored_points, stored_labels in (
            ("canonical", arrays["canonical/occ_points"], arrays["canonical/occ_labels"]),
            ("posed", arrays["poses/occ_points"][t0], arrays["poses/occ_labels"][t0])):
        stored = {tuple(p): lab for p, lab in zip(stored_points.astype(np.float32).tolist(), stored_labels, strict=True)}
        chosen = [tuple(p) for p in item[f"occ_{shape}_points"].tolist()]
        assert len(set(chosen)) == N
        assert [stored[p] for p in chosen] == item[f"occ_{shape}_labels"].tolist()


def test_length_is_one_item_per_instance_and_pose(data):
    for mode in ("same_pose", "stroboscope"):
        ds = MultiViewDataset(data, "laptop", "train", num_views=2, mode=mode, occupancy_points=8)
        assert len(ds) == 3 * 3
        assert [ds.item_key(i)[1] for i in range(len(ds))] == [0, 1, 2] * 3
        with pytest.raises(IndexError):
            ds[len(ds)]
        assert ds[-1]["instance"] == 2


def test_same_pose_items_show_distinct_views_of_one_pose(data):
    ds = MultiViewDataset(data, "laptop", "train", num_views=4, occupancy_points=8)
    for i in range(len(ds)):
        item = ds[i]
        assert np.all(item["pose_index"] == ds.item_key(i)[1])
        assert sorted(item["view_index"].tolist()) == [0, 1, 2, 3]


def test_stroboscope_items_come_from_distinct_poses(data):
    ds = MultiViewDataset(data, "laptop", "train", num_views=3, mode="stroboscope", occupancy_points=8)
    for i in range(len(ds)):
        item = ds[i]
        poses = item["pose_index"].tolist()
        assert poses[0] == ds.item_key(i)[1]
        assert sorted(poses) == [0, 1, 2]  # T = Q = 3: every pose once
        # labels follow each view's pose
        record = ds.record(int(item["instance"]))
        for q, t in enumerate(poses):
            assert np.array_equal(item["joint_value"][q], record.pose(t)["joint_value"])


def test_stroboscope_with_more_views_than_poses_repeats_poses_not_images(data):
    ds = MultiViewDataset(data, "laptop", "train", num_views=7, mode="stroboscope", occupancy_points=8)
    for i in range(len(ds)):
        item = ds[i]
        pairs = list(zip(item["pose_index"].tolist(), item["view_index"].tolist(), strict=True))
        assert set(item["pose_index"].tolist()) == {0, 1, 2}
        assert len(set(pairs)) == 7


def test_deterministic_mode_gives_the_same_views_every_epoch(data):
    ds = MultiViewDataset(data, "laptop", "train", num_views=2, mode="stroboscope", deterministic=True,
                          occupancy_points=8)
    first = [ds[i] for i in range(len(ds))]
    ds.set_epoch(5)
    again = MultiViewDataset(data, "laptop", "train", num_views=2, mode="stroboscope", deterministic=True,
                             occupancy_points=8)
    for i, item in enumerate(first):
        for other in (ds[i], again[i]):
            for name in ("pose_index", "view_index", "occ_canonical_points", "occ_posed_points"):
                assert np.array_equal(item[name], other[name]), name


def _choices(ds):
    return [(tuple(ds.choose(i)[0]), tuple(ds.choose(i)[1])) for i in range(len(ds))]


def test_random_mode_is_seeded_and_varies_with_epoch(data):
    ds = MultiViewDataset(data, "laptop", "train", num_views=2, mode="stroboscope", seed=3, occupancy_points=8)
    twin = MultiViewDataset(data, "laptop", "train", num_views=2, mode="stroboscope", seed=3, occupancy_points=8)
    other_seed = MultiViewDataset(data, "laptop", "train", num_views=2, mode="stroboscope", seed=4,
                                  occupancy_points=8)
    epoch0 = _choices(ds)
    assert epoch0 == _choices(twin)
    assert epoch0 != _choices(other_seed)
    assert np.array_equal(ds[0]["occ_posed_points"], twin[0]["occ_posed_points"])
    ds.set_epoch(1)
    epoch1 = _choices(ds)
    assert epoch1 != epoch0
    ds.set_epoch(0)
    assert _choices(ds) == epoch0
    with pytest.raises(ValueError, match="epoch must be a non-negative integer"):
        ds.set_epoch(-1)


def test_fields_restrict_the_item(data):
    ds = MultiViewDataset(data, "laptop", "test", num_views=1, fields=("nocs", "joint_axis"), occupancy_points=8)
    assert set(ds[0]) == {"nocs", "joint_axis", "pose_index", "view_index", "instance"}


@pytest.mark.parametrize("kwargs, message", [
    (dict(mode="flipbook"), "Unknown mode 'flipbook'. Valid values are: same_pose, stroboscope"),
    (dict(num_views=5), "num_views=5 > 4 views per pose"),
    (dict(num_views=0), "num_views must be an integer >= 1"),
    (dict(fields=("rgb", "normals")), r"Unknown item field\(s\) \['normals'\]"),
    (dict(occupancy_points=65), "occupancy_points=65 > 64 stored"),
    (dict(category="oven"), "Unknown category 'oven'"),
    (dict(split="val"), "Unknown split 'val'"),
])
def test_invalid_arguments_say_what_is_valid(data, kwargs, message):
    args = dict(category="laptop", split="train", num_views=2, occupancy_points=8)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        MultiViewDataset(data, **args)


def test_dataloader_with_two_workers(data):
    torch = pytest.importorskip("torch")
    ds = MultiViewDataset(data, "laptop", "train", num_views=2, mode="stroboscope", deterministic=True,
                          occupancy_points=16)
    expected = [ds[i] for i in range(len(ds))]  # opens shards in the parent before the workers fork
    loader = torch.utils.data.DataLoader(ds, batch_size=3, num_workers=2, shuffle=False)
    batches = list(loader)
    assert len(batches) == 3
    batch = batches[1]
    assert batch["rgb"].shape == (3, 2, 3, 12, 16) and batch["rgb"].dtype == torch.float32
    assert batch["part_ids"].dtype == torch.int64
    assert batch["instance"].tolist() == [1, 1, 1]
    for b, batch in enumerate(batches):
        for j in range(3):
            item = expected[3 * b + j]
            for name in ("rgb", "nocs", "pose_index", "view_index", "occ_posed_points", "joint_pivot"):
                assert np.array_equal(batch[name][j].numpy(), item[name]), name


def test_datagen_never_imports_torch():
    code = ("import sys, datagen.reader, datagen.verify, datagen.info, datagen.export, datagen.preview; "
            "sys.exit('torch' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
