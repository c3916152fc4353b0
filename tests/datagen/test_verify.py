"""datagen.verify and ``datagen verify`` on fake datasets, intact and broken on purpose."""

import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from datagen.cli import main
from datagen.reader import DatasetError
from datagen.verify import verify_dataset

from .fake_dataset import (
    FAKE_CATEGORIES,
    flip_byte,
    rewrite_manifest_entry,
    truncate,
    write_fake_dataset,
)

SHARD = "laptop/train/shard-00000.h5"


@pytest.fixture
def data(tmp_path):
    return write_fake_dataset(tmp_path / "data", categories=("laptop",), train=2, test=1, poses=2, views=2)


def _edit(root, edit, relpath=SHARD, instance="train_00000"):
    """Apply ``edit(group)`` to one instance group, then re-record the shard's size and sha256
    so that only the content check can catch it."""
    with h5py.File(root / relpath, "r+") as f:
        edit(f[instance])
    rewrite_manifest_entry(root, relpath)


def _replace(group, name, value):
    del group[name]
    group.create_dataset(name, data=value)


def _set(name, index, value):
    def edit(group):
        array = group[name][()]
        array[index] = value
        group[name][...] = array
    return edit


def _lines(report):
    return [str(p) for p in report.problems]


@pytest.mark.parametrize("category", sorted(FAKE_CATEGORIES))
def test_intact_dataset_passes(tmp_path, category):
    root = write_fake_dataset(tmp_path / category, categories=(category,), poses=2, views=3)
    report = verify_dataset(root)
    assert report.ok, _lines(report)
    assert (report.shards, report.instances, report.views) == (2, 3, 18)
    assert report.summary().endswith("OK, 2 shards, 3 instances, 18 views, 0.1 MB checked")


def test_flipped_byte_is_a_checksum_mismatch(data):
    flip_byte(data / SHARD)
    lines = _lines(verify_dataset(data))
    assert f"{data / SHARD}: sha256: checksum" in lines[0]
    assert "does not match the manifest" in lines[0]
    assert all(line.startswith(str(data / SHARD)) for line in lines)


def test_missing_shard(data):
    (data / SHARD).unlink()
    assert _lines(verify_dataset(data)) == [f"{data / SHARD}: file: missing (listed in the manifest)"]


def test_truncated_shard(data):
    truncate(data / SHARD)
    lines = _lines(verify_dataset(data))
    assert any(line.startswith(f"{data / SHARD}: file: size ") for line in lines)
    assert any(line.startswith(f"{data / SHARD}: file: cannot open as HDF5 (truncated or corrupt)") for line in lines)


def test_incomplete_shard_and_wrong_config_hash(data):
    def edit(group):
        group.file.attrs["complete"] = False
        group.file.attrs["config_hash"] = "0123"
    _edit(data, edit)
    lines = _lines(verify_dataset(data))
    assert f"{data / SHARD}: attrs/complete: is False: the shard was not finished" in lines
    assert any(line.startswith(f"{data / SHARD}: attrs/config_hash: is '0123', the manifest says 'fake") for line in lines)


@pytest.mark.parametrize("edit, field, message", [
    (lambda g: _replace(g, "views/depth", g["views/depth"][()].astype(np.float64)),
     "views/depth", "expected dtype float32, got float64"),
    (lambda g: _replace(g, "views/rgb", g["views/rgb"][()][:, :, :8]),
     "views/rgb", "expected shape (2, 2, 12, 16, 3) (TxVxHxWx3), got (2, 2, 8, 16, 3)"),
    (lambda g: g.__delitem__("poses/joint_axis"), "poses/joint_axis", "missing field"),
    (_set("views/nocs", (1, 0, 6, 8, 0), 5.0), "views/nocs",
     "foreground values outside the posed volume or non-finite in 1 place(s), first at pose 1 view 0"),
    (_set("views/nocs", (0, 1, 0, 0, 2), 0.5), "views/nocs", "non-zero on background"),
    (_set("views/naocs", (0, 0, 6, 10, 1), np.nan), "views/naocs", "foreground values outside the padded cube"),
    (_set("views/mask", (0, 1, 0, 0), 1), "views/mask", "mask != (part_ids > 0) in 1 place(s), first at pose 0 view 1"),
    (_set("views/mask", (0, 0, 6, 8), 3), "views/mask", "values other than 0 and 1"),
    (_set("views/part_ids", (0, 0, 6, 8), 7), "views/part_ids", "part ids above P = 2"),
    (_set("views/depth", (1, 1, 0, 0), 2.0), "views/depth", "non-zero depth on background"),
    (_set("views/depth", (1, 1, 6, 8), -1.0), "views/depth", "negative or non-finite depth"),
    (_set("views/depth", (1, 1, 6, 5), 1.7), "views/nocs", "differs from the depth back-projected"),
    (_set("views/naocs", (0, 0, 6, 10, 1), 0.9), "views/naocs", "differs from nocs moved back"),
    (_set("views/naocs", (0, 0, 6, 5, 1), 0.9), "views/naocs", "differs from nocs on the base part"),
    (_set("views/intrinsics", (0, 0, 0, 0), -10.0), "views/intrinsics", "positive focal lengths"),
    (_set("views/joint_axis_cam", (0, 0, 0, 0), 3.0), "views/joint_axis_cam", "axes not of unit length"),
    (_set("views/joint_pivot_cam", (0, 1, 0, 0), 3.0), "views/joint_pivot_cam", "differs from extrinsics"),
    (_set("poses/joint_axis", (1, 0, 1), 0.5), "poses/joint_axis", "axes not of unit length"),
    (_set("poses/joint_values", (0, 0), 2.0), "poses/joint_values", "joint values outside the joint limits"),
    (_set("poses/joint_value", (0, 0), 0.7), "poses/joint_value", "differs from joint_values relative to canonical"),
    (_set("poses/object_pose", (0, 0, 0), 2.0), "poses/object_pose", "not a rigid transform"),
    (_set("poses/occ_labels", (1, 3), 2), "poses/occ_labels", "labels other than 0 and 1 in 1 place(s), first at pose 1"),
    # every label 0: what the winding number gave on double-sided real parts
    (_set("poses/occ_labels", (1, slice(None)), 0), "poses/occ_labels",
     "almost no inside labels in 1 place(s), first at pose 1 (0 of 64 points inside, fewer than 2%)"),
    (_set("canonical/occ_labels", slice(None), 1), "canonical/occ_labels",
     "inside fraction of the uniform points implausible for the part volumes in 1 place(s), first at the canonical "
     "shape (1 inside, the part meshes fill 0.1623..0.1671 of the sampled box)"),
    (_set("canonical/occ_points", (-1, 0), 1.5), "canonical/occ_points", "uniform points outside the volume"),
    (_set("canonical/surface_normals", (0, 1), 0.5), "canonical/surface_normals", "normals not of unit length"),
    (_set("parts/lid/faces", (0, 0), 99), "parts/lid/faces", "vertex indices outside 0..7"),
])
def test_broken_field_is_named(data, edit, field, message):
    _edit(data, edit)
    lines = _lines(verify_dataset(data))
    assert any(line.startswith(f"{data / SHARD}: train_00000/{field}: ") and message in line for line in lines), lines


def test_labels_of_a_shape_too_small_for_its_volume(tmp_path):
    # more uniform points make the bound tight: a shape labelled as its base alone (the lid's
    # box left out) still passes, one labelled half its volume does not
    root = write_fake_dataset(tmp_path / "big", categories=("laptop",), train=1, test=0, poses=1, views=1,
                              n_uniform=4000)
    assert verify_dataset(root).ok

    def halve(group):
        labels = group["canonical/occ_labels"][()]
        labels[np.flatnonzero(labels)[::2]] = 0
        group["canonical/occ_labels"][...] = labels
    _edit(root, halve)
    lines = _lines(verify_dataset(root))
    assert any("train_00000/canonical/occ_labels: inside fraction of the uniform points implausible" in line
               for line in lines), lines


def test_bad_attribute_is_named(data):
    def edit(group):
        group.attrs["part_names"] = ["base", "screen"]
        group.attrs["joint_types"] = ["hinge"]
    _edit(data, edit)
    lines = _lines(verify_dataset(data))
    assert any("train_00000/attrs/part_names: ['base', 'screen'] differ from the manifest's" in line for line in lines)
    assert any("train_00000/attrs/joint_types: unknown joint type(s) ['hinge']" in line for line in lines)


def test_joint_values_outside_the_sampling_range(data):
    manifest = json.loads((data / "manifest.json").read_text())
    manifest["categories"]["laptop"]["joints"][0]["range"] = [0.0, 0.001]  # radians
    (data / "manifest.json").write_text(json.dumps(manifest))
    lines = _lines(verify_dataset(data))
    assert any("train_00000/poses/joint_values: joint values outside the category's sampling range" in line
               for line in lines)


def test_unforeseen_content_is_reported_not_raised(data):
    _edit(data, lambda g: g.attrs.__setitem__("nocs_diagonal", "long"))
    lines = _lines(verify_dataset(data))
    assert f"{data / SHARD}: train_00000: cannot check the instance (ValueError: could not convert string to " \
           "float: 'long')" in lines


def test_missing_and_unlisted_instances(data):
    with h5py.File(data / SHARD, "r+") as f:
        f.move("train_00001", "train_00009")
    rewrite_manifest_entry(data, SHARD)
    lines = _lines(verify_dataset(data))
    assert f"{data / SHARD}: train_00001: instance group missing (listed in the manifest)" in lines
    assert f"{data / SHARD}: train_00009: group not listed in the manifest" in lines


def test_missing_manifest_raises(tmp_path):
    with pytest.raises(DatasetError, match="manifest.json: not found"):
        verify_dataset(tmp_path)


# ------------------------------------------------------------------ CLI
def test_cli_exit_0_with_a_summary(data):
    result = CliRunner().invoke(main, ["verify", str(data), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert result.output.strip() == f"{data}: OK, 2 shards, 3 instances, 12 views, 0.1 MB checked"


def test_cli_exit_1_lists_each_problem_without_traceback(data):
    flip_byte(data / SHARD)
    (data / "laptop/test/shard-00000.h5").unlink()
    result = CliRunner().invoke(main, ["verify", str(data), "--no-progress"])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert any(line.startswith(f"{data / SHARD}: sha256: ") for line in lines)
    assert f"{data}/laptop/test/shard-00000.h5: file: missing (listed in the manifest)" in lines
    assert lines[-1].startswith(f"{data}: ") and "problem(s) in 2 of 2 shard(s)" in lines[-1]
    assert "Traceback" not in result.output


def test_cli_exit_2_on_a_folder_without_manifest(tmp_path):
    result = CliRunner().invoke(main, ["verify", str(tmp_path)])
    assert result.exit_code == 2
    assert "manifest.json: not found" in result.output
    assert "Traceback" not in result.output


def test_cli_exit_2_on_a_missing_folder(tmp_path):
    result = CliRunner().invoke(main, ["verify", str(tmp_path / "nope")])
    assert result.exit_code == 2
    assert "does not exist" in result.output


# ------------------------------------------------------------------ parallel
def test_workers_find_the_same_problems_in_the_same_order(tmp_path):
    root = write_fake_dataset(tmp_path / "many", categories=("laptop",), train=4, test=1, poses=2, views=2,
                              instances_per_shard=1)
    _edit(root, _set("views/mask", (0, 1, 3, 3), 7), relpath="laptop/train/shard-00001.h5", instance="train_00001")
    _edit(root, _set("views/nocs", (1, 0, 10, 10), 0.9), relpath="laptop/train/shard-00003.h5",
          instance="train_00003")
    flip_byte(root / "laptop/test/shard-00000.h5")
    one = verify_dataset(root, workers=1)
    seen = []
    two = verify_dataset(root, workers=2, on_problem=seen.append)
    assert len({p.shard for p in one.problems}) == 3
    assert _lines(two) == _lines(one) and [str(p) for p in seen] == _lines(one)
    assert (two.shards, two.instances, two.views, two.bytes, two.summary()) == \
        (one.shards, one.instances, one.views, one.bytes, one.summary())
    outputs = [CliRunner().invoke(main, ["verify", str(root), "--no-progress", "--workers", n]) for n in ("1", "2")]
    assert [r.exit_code for r in outputs] == [1, 1] and outputs[0].output == outputs[1].output


def test_cli_workers_must_be_positive(data):
    result = CliRunner().invoke(main, ["verify", str(data), "--workers", "0"])
    assert result.exit_code == 2 and "--workers" in result.output
