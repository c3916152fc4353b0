"""Ground truth rebuilt from stored part meshes agrees with what datagen stored beside them."""

import h5py
import numpy as np
import pytest
import trimesh

from benchmark.ground_truth import (
    canonical_joint_labels,
    canonical_mesh,
    canonical_part_meshes,
    posed_mesh,
    posed_part_meshes,
    target_mesh,
    zero_to_canonical,
)
from benchmark.metrics.iou import inside
from datagen.frames import repose_labels
from datagen.kinematics import joint_motion
from datagen.reader import open_dataset
from tests.datagen.fake_dataset import DIAGONAL, write_fake_dataset

#: Stored occupancy points are float16 (spacing ~5e-4 near 1): a label may flip only that close
#: to the surface; stored surface points lie within that rounding of it.
FLOAT16_SLACK = 1e-3


def records(root):
    dataset = open_dataset(root)
    return [dataset.instance(*key) for key in dataset.instances()]


def test_the_canonical_shape_fills_the_nocs_box(rendered_data):
    # NOCS frame (METHOD.md): the canonical shape's tight box is centred at 0.5 with diagonal 1.
    for record in records(rendered_data):
        low, high = canonical_mesh(record).bounds
        np.testing.assert_allclose((low + high) / 2, 0.5, atol=1e-6)
        assert np.linalg.norm(high - low) == pytest.approx(1.0, abs=1e-6)


def test_canonical_and_posed_shapes_match_the_stored_samples(rendered_data):
    for record in records(rendered_data):
        for t, mesh in [(None, canonical_mesh(record))] + [(t, posed_mesh(record, t)) for t in range(record.num_poses)]:
            points, labels = record.occupancy(t)
            points = points.astype(np.float64)
            wrong = inside(mesh, points) != (labels == 1)
            assert wrong.mean() < 0.005, (record.key, t)
            if wrong.any():
                _, distance, _ = trimesh.proximity.closest_point(mesh, points[wrong])
                assert distance.max() < FLOAT16_SLACK, (record.key, t)
            surface, _ = record.surface(t)
            _, distance, _ = trimesh.proximity.closest_point(mesh, surface.astype(np.float64))
            assert distance.max() < FLOAT16_SLACK, (record.key, t)


def test_the_laptop_canonical_lid_is_not_the_stored_zero_configuration(rendered_data):
    # The laptop's canonical lid is open 90 degrees; its stored part mesh is closed (0 degrees).
    dataset = open_dataset(rendered_data)
    record = dataset.instance("laptop", "train", "train_00000")
    assert record.joint_limits()[2] == pytest.approx([np.pi / 2])
    zero = record.nocs_frame.to_nocs(record.part_meshes()["lid"].vertices)
    canonical = canonical_part_meshes(record)[1].vertices
    assert np.abs(canonical - zero).max() > 0.1
    base_zero = record.nocs_frame.to_nocs(record.part_meshes()["base"].vertices)
    np.testing.assert_allclose(canonical_part_meshes(record)[0].vertices, base_zero, atol=1e-12)


def test_posed_parts_follow_the_joint_labels(rendered_data):
    for record in records(rendered_data):
        canonical = canonical_part_meshes(record)
        labels = record.joint_labels(0)
        posed = posed_part_meshes(record, 0)
        np.testing.assert_allclose(posed[0].vertices, canonical[0].vertices)  # the base never moves
        for label in labels:
            expected = trimesh.transform_points(canonical[label.child - 1].vertices, label.motion())
            np.testing.assert_allclose(posed[label.child - 1].vertices, expected, atol=1e-9)


def test_canonical_joint_lines_repose_to_the_stored_labels(rendered_data):
    for record in records(rendered_data):
        for t in range(record.num_poses):
            stored = record.joint_labels(t)
            again = repose_labels(canonical_joint_labels(record, t), [lab.value for lab in stored])
            for a, b in zip(again, stored, strict=True):
                np.testing.assert_allclose(a.pivot, b.pivot, atol=1e-5)
                np.testing.assert_allclose(a.axis, b.axis, atol=1e-6)


def _set_canonical(root, category, value):
    """Overwrite every ``joint_canonical`` of ``category`` in the fake shards (native units)."""
    for path in (root / category).rglob("*.h5"):
        with h5py.File(path, "r+") as f:
            for name in f.attrs["instances"]:
                f[name].attrs["joint_canonical"] = [value]


@pytest.mark.parametrize(("category", "value"), [("laptop", 0.15), ("drawer", 0.02)])
def test_zero_to_canonical_moves_by_the_canonical_value(tmp_path, category, value):
    root = write_fake_dataset(tmp_path / "fake", categories=(category,), train=1, test=0, poses=1, views=1)
    _set_canonical(root, category, value)
    record = open_dataset(root).instance(category, "train", "train_00000")
    label = record.joint_labels(0)[0]
    # revolute: rotate by +value about the joint line; prismatic: slide by value / diagonal (NOCS units)
    native = value / DIAGONAL if label.type == "prismatic" else value
    expected = joint_motion(label.type, label.pivot, label.axis, native)
    np.testing.assert_allclose(zero_to_canonical(record)[1], expected, atol=1e-6)
    np.testing.assert_allclose(zero_to_canonical(record)[0], np.eye(4))


def test_target_mesh_picks_the_setting(rendered_data):
    record = records(rendered_data)[0]
    np.testing.assert_allclose(target_mesh(record, "canonical", 1).vertices, canonical_mesh(record).vertices)
    np.testing.assert_allclose(target_mesh(record, "input", 1).vertices, posed_mesh(record, 1).vertices)
    with pytest.raises(ValueError, match="Unknown setting 'posed'. Valid values are: canonical, input"):
        target_mesh(record, "posed", 0)
