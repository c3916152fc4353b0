"""End-to-end tests of ``datagen render`` on the analytic box_lid category."""

import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from datagen.config import COMPRESSIONS, RenderConfig, image_filters
from datagen.frames import NocsFrame
from datagen.kinematics import joint_motion
from datagen.render.job import _pool_units, plan_dataset, run
from datagen.verify import sha256_of

from .conftest import dataset_arrays, tiny_config


def _instance(out, split="train", shard=0):
    f = h5py.File(out / f"box_lid/{split}/shard-{shard:05d}.h5", "r")
    return f, f[f.attrs["instances"][0]]


def _box_distance(points, low, high):
    """Unsigned distance of points (N, 3) to the surface of the box [low, high]."""
    inside = np.all((points > low) & (points < high), axis=1)
    outside = np.linalg.norm(np.maximum(np.maximum(low - points, points - high), 0), axis=1)
    to_face = np.minimum(points - low, high - points).min(axis=1)
    return np.where(inside, to_face, outside)


@pytest.fixture
def dataset(box_lid_manifests, tmp_path):
    out = tmp_path / "data"
    result = run(tiny_config(), out, progress=False)
    return out, result


def test_manifest_lists_complete_shards(dataset):
    out, result = dataset
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest == json.loads(json.dumps(result.manifest))
    assert [s["path"] for s in manifest["shards"]] == [
        "box_lid/train/shard-00000.h5", "box_lid/train/shard-00001.h5", "box_lid/test/shard-00000.h5"]
    assert manifest["totals"]["views"] == 3 * 2 * 2
    assert manifest["splits"]["box_lid"] == {"train": ["train_00000", "train_00001"], "test": ["test_00000"]}
    assert (out / "DATASET_CARD.md").read_text().count("views/naocs") == 1
    assert not list(out.rglob("*.partial-*"))


def _part_boxes(inst):
    """Analytic box bounds of each part at zero configuration, object frame."""
    boxes = {}
    for name in ("box", "lid"):
        v = inst[f"parts/{name}/vertices"][:]
        boxes[name] = (v.min(0).astype(np.float64), v.max(0).astype(np.float64))
    return boxes


def test_nocs_and_naocs_lie_on_the_analytic_boxes(dataset):
    out, _ = dataset
    f, inst = _instance(out)
    frame = NocsFrame(inst.attrs["nocs_rotation"], inst.attrs["nocs_center"], float(inst.attrs["nocs_diagonal"]))
    boxes = _part_boxes(inst)
    origin_lower = inst.attrs["joint_lower"]
    assert origin_lower[0] == 0.0
    hinge_origin = np.array([0.0, boxes["lid"][0][1], boxes["box"][0][2]])
    seen_lid = 0
    for t in range(2):
        q = inst["poses/joint_values"][t]
        lid_motion = joint_motion("revolute", hinge_origin, [-1, 0, 0], q[0])
        for v in range(2):
            ids = inst["views/part_ids"][t, v]
            nocs = inst["views/nocs"][t, v].astype(np.float64)
            naocs = inst["views/naocs"][t, v].astype(np.float64)
            assert np.all(nocs[ids == 0] == 0)
            for part, pid in (("box", 1), ("lid", 2)):
                mask = ids == pid
                if not mask.any():
                    continue
                posed = frame.from_nocs(nocs[mask])
                if part == "lid":
                    posed = posed @ np.linalg.inv(lid_motion)[:3, :3].T + np.linalg.inv(lid_motion)[:3, 3]
                    seen_lid += mask.sum()
                low, high = boxes[part]
                # float16 NOCS storage: 1e-3 NOCS units (times the diagonal in metres)
                assert np.percentile(_box_distance(posed, low, high), 99) < 1e-3 * frame.diagonal
                # canonical articulation is closed (0 deg): NAOCS = zero-configuration geometry
                canonical = frame.from_nocs(naocs[mask])
                assert np.percentile(_box_distance(canonical, low, high), 99) < 1e-3 * frame.diagonal
    assert seen_lid > 0
    f.close()


def test_part_ids_match_the_links(dataset):
    out, _ = dataset
    f, inst = _instance(out)
    frame = NocsFrame(inst.attrs["nocs_rotation"], inst.attrs["nocs_center"], float(inst.attrs["nocs_diagonal"]))
    boxes = _part_boxes(inst)
    naocs = inst["views/naocs"][:].reshape(-1, 3).astype(np.float64)
    ids = inst["views/part_ids"][:].reshape(-1)
    points = frame.from_nocs(naocs[ids > 0])
    d_box = _box_distance(points, *boxes["box"])
    d_lid = _box_distance(points, *boxes["lid"])
    nearest = np.where(d_box < d_lid, 1, 2)
    assert np.mean(nearest == ids[ids > 0]) > 0.99
    f.close()


def test_joint_pivot_lies_on_the_hinge_and_projects_into_the_image(dataset):
    out, _ = dataset
    f, inst = _instance(out)
    boxes = _part_boxes(inst)
    hinge_origin = np.array([0.0, boxes["lid"][0][1], boxes["box"][0][2]])
    for t in range(2):
        object_pose = inst["poses/object_pose"][t]
        for v in range(2):
            extrinsics = inst["views/extrinsics"][t, v]
            pivot_cam = inst["views/joint_pivot_cam"][t, v, 0].astype(np.float64)
            axis_cam = inst["views/joint_axis_cam"][t, v, 0].astype(np.float64)
            to_object = np.linalg.inv(extrinsics @ object_pose)
            pivot = to_object[:3, :3] @ pivot_cam + to_object[:3, 3]
            axis = to_object[:3, :3] @ axis_cam
            # the hinge line is x-parallel through hinge_origin (object frame)
            assert abs(abs(axis[0]) - 1) < 1e-5
            assert np.linalg.norm((pivot - hinge_origin)[1:]) < 1e-5
            uv = inst["views/intrinsics"][t, v] @ pivot_cam
            col, row = uv[:2] / uv[2]
            assert 0 <= col < 64 and 0 <= row < 48
    f.close()


def test_occupancy_agrees_with_analytic_boxes(dataset):
    out, _ = dataset
    f, inst = _instance(out)
    frame = NocsFrame(inst.attrs["nocs_rotation"], inst.attrs["nocs_center"], float(inst.attrs["nocs_diagonal"]))
    boxes = _part_boxes(inst)
    points = frame.from_nocs(inst["canonical/occ_points"][:].astype(np.float64))
    labels = inst["canonical/occ_labels"][:]
    analytic = np.zeros(len(points), dtype=bool)
    for low, high in boxes.values():
        analytic |= np.all((points > low) & (points < high), axis=1)
    # float16 storage moves points by <= 1e-3 NOCS units: ignore points that close to a face
    clear = np.minimum.reduce([_box_distance(points, *b) for b in boxes.values()]) > 1e-3 * frame.diagonal
    assert np.mean(labels[clear] == analytic[clear]) == 1.0
    assert 0.05 < labels.mean() < 0.95
    f.close()


def test_plan_is_deterministic_and_splits_disjoint(box_lid_manifests):
    a, b = plan_dataset(tiny_config()), plan_dataset(tiny_config())
    assert a.shards == b.shards and a.volumes == b.volumes
    train = {r.asset_index for s in a.shards if s.split == "train" for r in s.instances}
    test = {r.asset_index for s in a.shards if s.split == "test" for r in s.instances}
    assert train and test and not train & test


def test_identical_arrays_whatever_the_worker_count(box_lid_manifests, tmp_path):
    run(tiny_config(), tmp_path / "one", workers=1, progress=False)
    run(tiny_config(), tmp_path / "two", workers=2, progress=False)
    one, two = dataset_arrays(tmp_path / "one"), dataset_arrays(tmp_path / "two")
    assert one.keys() == two.keys() and len(one) > 20
    for key in one:
        np.testing.assert_array_equal(one[key], two[key], err_msg=key)


def test_the_last_instances_are_split_into_pose_ranges_for_every_worker(box_lid_manifests):
    plan = plan_dataset(tiny_config(train_instances=3, instances_per_shard=2, poses=5))
    units = _pool_units(plan.shards, 5, workers=2)
    assert [(s.relpath, r.name, p) for s, r, p in units] == [
        ("box_lid/train/shard-00000.h5", "train_00000", None), ("box_lid/train/shard-00000.h5", "train_00001", None),
        ("box_lid/train/shard-00001.h5", "train_00002", (0, 2)), ("box_lid/train/shard-00001.h5", "train_00002", (2, 5)),
        ("box_lid/test/shard-00000.h5", "test_00000", (0, 2)), ("box_lid/test/shard-00000.h5", "test_00000", (2, 5))]
    assert [p for *_, p in _pool_units(plan.shards, 1, workers=2)] == [None] * 4


def test_instance_tasks_assemble_the_same_shards_as_one_process(box_lid_manifests, tmp_path):
    # 3 train instances in shards of 2 (one shard assembled from two workers' instances) + 1 test
    # (the last two instances rendered in pose ranges by both workers and merged)
    config = tiny_config(train_instances=3, instances_per_shard=2, poses=3)
    single = run(config, tmp_path / "one", workers=1, progress=False)
    result = run(config, tmp_path / "two", workers=2, progress=False)
    assert [s["instances"] for s in result.manifest["shards"]] == [["train_00000", "train_00001"], ["train_00002"],
                                                                   ["test_00000"]]
    one, two = dataset_arrays(tmp_path / "one"), dataset_arrays(tmp_path / "two")
    assert one.keys() == two.keys() and len(one) > 40
    for key in one:
        np.testing.assert_array_equal(one[key], two[key], err_msg=key)
    # Every array and attribute is identical (above and below). The files are too, except that in
    # about 1 of 12 runs a shard came out one byte larger (HDF5's layout; seen on 2-worker runs,
    # arrays identical, not explained yet): sizes and checksums are left out of this comparison.
    def without_checksums(manifest):
        shards = [{k: v for k, v in s.items() if k not in ("bytes", "sha256")} for s in manifest["shards"]]
        totals = {k: v for k, v in manifest["totals"].items() if k != "bytes"}
        return {**manifest, "shards": shards, "totals": totals}

    assert without_checksums(result.manifest) == without_checksums(single.manifest)
    # the pool hashes each shard right after assembling it: still the file's checksum at the end
    for entry in result.manifest["shards"]:
        assert entry["sha256"] == sha256_of(tmp_path / "two" / entry["path"])
    for relpath in ("box_lid/train/shard-00000.h5", "box_lid/test/shard-00000.h5"):
        with h5py.File(tmp_path / "one" / relpath, "r") as a, h5py.File(tmp_path / "two" / relpath, "r") as b:
            assert list(a) == list(b)
            for x, y in [(a, b)] + [(a[name], b[name]) for name in a]:
                assert sorted(x.attrs) == sorted(y.attrs)
                for key in x.attrs:
                    np.testing.assert_array_equal(x.attrs[key], y.attrs[key], err_msg=key)
            for name in a:
                assert a[f"{name}/views/rgb"].compression == b[f"{name}/views/rgb"].compression
    assert not list((tmp_path / "two").rglob("*.partial-*"))


@pytest.fixture(scope="module")
def uncompressed(tmp_path_factory):
    """A one-instance dataset without compression: the arrays every filter must give back."""
    return tmp_path_factory.mktemp("none")


def _filter_pipeline(dataset: h5py.Dataset) -> list[tuple[int, tuple]]:
    """The HDF5 filters of ``dataset``: (filter id, client values) in pipeline order."""
    plist = dataset.id.get_create_plist()
    return [plist.get_filter(i)[:3:2] for i in range(plist.get_nfilters())]


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_every_compression_round_trips(box_lid_manifests, uncompressed, tmp_path, compression):
    small = dict(train_instances=1, test_instances=0)
    if not (uncompressed / "manifest.json").exists():
        run(tiny_config(compression="none", **small), uncompressed, progress=False)
    result = run(tiny_config(compression=compression, **small), tmp_path / "d", progress=False)
    assert f"compressed with {compression}" in (tmp_path / "d" / "DATASET_CARD.md").read_text()
    with h5py.File("expected.h5", "w", driver="core", backing_store=False) as memory:
        expected = _filter_pipeline(memory.create_dataset("x", shape=(1, 8), dtype=np.float32, chunks=(1, 8),
                                                          **image_filters(compression)))
    assert bool(expected) == (compression != "none")
    with h5py.File(tmp_path / "d" / result.manifest["shards"][0]["path"], "r") as f:
        for key in ("rgb", "depth", "nocs", "part_ids"):
            dataset = f[f"train_00000/views/{key}"]
            assert [i for i, _ in _filter_pipeline(dataset)] == [i for i, _ in expected]
            assert dataset.chunks == (1, 1, *dataset.shape[2:])
    plain, packed = dataset_arrays(uncompressed), dataset_arrays(tmp_path / "d")
    assert plain.keys() == packed.keys()
    for key in plain:
        np.testing.assert_array_equal(plain[key], packed[key], err_msg=key)


def test_the_default_compression_reads_in_plain_h5py_with_hdf5plugin(box_lid_manifests, tmp_path):
    """As the dataset card says: a reader outside this package needs ``import hdf5plugin``, no more."""
    assert RenderConfig(categories=("box_lid",)).compression == "blosc-lz4"
    result = run(tiny_config(train_instances=1, test_instances=0), tmp_path / "d", progress=False)
    shard = tmp_path / "d" / result.manifest["shards"][0]["path"]
    with h5py.File(shard, "r") as f:
        expected = float(f["train_00000/views/depth"][0, 0].sum())
    read = f"import h5py; f = h5py.File(r'{shard}'); print(float(f['train_00000/views/depth'][0, 0].sum()))"
    # no plugin folder HDF5 could find a Blosc filter in by itself
    (tmp_path / "no-plugins").mkdir()
    env = {**os.environ, "HDF5_PLUGIN_PATH": str(tmp_path / "no-plugins")}
    without = subprocess.run([sys.executable, "-c", read], capture_output=True, text=True, env=env)
    assert without.returncode != 0 and "plugin" in without.stderr  # the plugin is what it takes
    done = subprocess.run([sys.executable, "-c", "import hdf5plugin; " + read], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert float(done.stdout) == pytest.approx(expected) and expected > 0


def test_unknown_compression_lists_the_valid_ones():
    with pytest.raises(ValueError, match="Unknown compression 'zstd'. Valid values are: blosc-lz4, blosc-zstd1, shuffle-lzf"):
        tiny_config(compression="zstd")


def test_antialias_changes_the_colour_only(box_lid_manifests, tmp_path):
    small = dict(train_instances=1, test_instances=0)
    run(tiny_config(**small), tmp_path / "plain", progress=False)
    run(tiny_config(antialias=True, **small), tmp_path / "msaa", progress=False)
    plain, msaa = dataset_arrays(tmp_path / "plain"), dataset_arrays(tmp_path / "msaa")
    assert plain.keys() == msaa.keys()
    for key in plain:
        if key.endswith("views/rgb"):
            assert not np.array_equal(plain[key], msaa[key])
        else:
            np.testing.assert_array_equal(plain[key], msaa[key], err_msg=key)


def test_rerun_skips_complete_shards_and_other_config_refuses(box_lid_manifests, tmp_path):
    out = tmp_path / "data"
    run(tiny_config(), out, progress=False)
    again = run(tiny_config(), out, progress=False)
    assert again.rendered == [] and len(again.skipped) == 3
    with pytest.raises(ValueError, match="another config.*--overwrite"):
        run(tiny_config(poses=3), out, progress=False)
    replaced = run(tiny_config(poses=3), out, progress=False, overwrite=True)
    assert replaced.manifest["totals"]["views"] == 3 * 3 * 2


def test_shard_jobs_split_the_work_and_the_last_writes_the_manifest(box_lid_manifests, tmp_path):
    out = tmp_path / "data"
    first = run(tiny_config(), out, shard=(0, 2), progress=False)
    assert first.manifest is None and len(first.rendered) == 2
    assert not (out / "manifest.json").exists()
    second = run(tiny_config(), out, shard=(1, 2), progress=False)
    assert second.manifest is not None and len(second.rendered) == 1


def test_closing_one_renderer_leaves_the_others_working():
    import trimesh

    from datagen.render.base import Appearance, Light
    from datagen.render.cameras import orbit_camera
    from datagen.render.pyrender_backend import PyrenderRenderer

    camera = orbit_camera(32, 24, np.radians(45), np.zeros(3), 1.5, 0.3, 0.3)
    look = Appearance(((0.8, 0.2, 0.2),), (0.0,), (0.5,), (Light(np.array([0.0, -1.0, -1.0])),))
    keep, other = PyrenderRenderer(32, 24), PyrenderRenderer(32, 24)
    for r in (keep, other):
        r.load([trimesh.creation.box((0.4, 0.2, 0.3))])
    other.render(np.eye(4)[None], camera, look)
    other.close()
    view = keep.render(np.eye(4)[None], camera, look)
    assert (view.part_ids > 0).sum() > 20
    keep.close()


def test_an_instance_that_verify_rejects_never_completes_a_shard(tmp_path, monkeypatch):
    """The original bug: sampled joint values outside the category's range (real laptops' lids
    through their base) rendered and exited 0, and only `datagen verify` said so afterwards."""
    import dataclasses

    import datagen.render.job as job

    real = job.sample_pose

    def beyond_the_range(*args, **kwargs):
        pose = real(*args, **kwargs)
        return dataclasses.replace(pose, values=pose.values + 3.0)

    monkeypatch.setattr(job, "sample_pose", beyond_the_range)
    config = tiny_config(categories=("laptop",), train_instances=1, test_instances=0)
    out = tmp_path / "data"
    with pytest.raises(ValueError, match=r"procedural laptop instance 0: the rendered instance fails datagen verify, "
                                         r"so shard laptop/train/shard-00000\.h5 is not marked complete: "
                                         r"train_00000/poses/joint_values: joint values outside"):
        run(config, out, progress=False)
    assert not (out / "laptop/train/shard-00000.h5").exists()
    assert not list(out.rglob("*.partial-*"))
