import numpy as np
import pytest
import torch

from datagen.frames import (
    articulate_points,
    canonicalize_points,
    joint_labels,
    nocs_frame,
    repose_labels,
)
from datagen.kinematics import rotation_matrix
from strobenet.canonicalize import (
    CanonicalJoints,
    Kinematics,
    aggregate_votes,
    articulate,
    axis_angle_matrix,
    canonical_joints,
    canonicalize,
    fit_joint_value,
    part_weights_from_ids,
    repose_votes,
)
from strobenet.data import StrobeNetDataset
from strobenet.evaluate import canonical_labels
from tests.datagen.conftest import make_chain_object

#: float64 agreement with datagen.frames (the brief: 1e-5).
TOL = 1e-5
#: Stored NOCS/NAOCS maps are float16: 2^-11 relative, i.e. <= 5e-4 at coordinates up to 1.1.
FLOAT16_TOL = 1.5e-3


def chain_case(rng, n=500):
    """Random points on every part of a 4-part chain (revolute and prismatic joints, a child of a child)."""
    obj = make_chain_object()
    canonical = np.array([0.5, 0.02, 0.2])
    frame = nocs_frame(obj, canonical)
    low = np.array([j.lower for j in obj.joints])
    high = np.array([j.upper for j in obj.joints])
    values = low + rng.random(3) * (high - low)
    labels = joint_labels(obj, values, canonical, frame)
    points = rng.random((n, 3))
    ids = rng.integers(0, 5, n)
    kin = Kinematics(tuple(j.type for j in obj.joints), tuple(j.parent for j in obj.joints), len(obj.parts))
    return kin, labels, points, ids


def votes(labels):
    pivot = torch.tensor(np.array([lab.pivot for lab in labels]), dtype=torch.float64)
    motion = torch.tensor(np.array([lab.axis * lab.value for lab in labels]), dtype=torch.float64)
    return pivot, motion


@pytest.mark.parametrize("seed", range(5))
def test_canonicalize_matches_datagen_frames_on_a_chain(seed):
    rng = np.random.default_rng(seed)
    kin, labels, points, ids = chain_case(rng)
    expected = canonicalize_points(points, ids, labels, kin.num_parts)
    pivot, motion = votes(labels)
    weights = part_weights_from_ids(torch.from_numpy(ids), kin.num_parts, torch.float64)
    got = canonicalize(kin, torch.from_numpy(points), weights, pivot, motion).numpy()
    np.testing.assert_allclose(got, expected, atol=TOL)
    # background (0) and base (1) points never move
    still = ids <= 1
    np.testing.assert_array_equal(got[still], points[still])


@pytest.mark.parametrize("seed", range(3))
def test_articulate_is_the_inverse_and_matches_datagen(seed):
    rng = np.random.default_rng(seed)
    kin, labels, points, ids = chain_case(rng)
    pivot, motion = votes(labels)
    weights = part_weights_from_ids(torch.from_numpy(ids), kin.num_parts, torch.float64)
    x = torch.from_numpy(points)
    posed = articulate(kin, x, weights, pivot, motion)
    np.testing.assert_allclose(posed.numpy(), articulate_points(points, ids, labels, kin.num_parts), atol=TOL)
    back = canonicalize(kin, posed, weights, pivot, motion)
    np.testing.assert_allclose(back.numpy(), points, atol=1e-10)


def test_canonicalize_batches_over_items_and_views():
    rng = np.random.default_rng(0)
    cases = [chain_case(rng, 50) for _ in range(6)]
    kin = cases[0][0]
    points = torch.from_numpy(np.stack([c[2] for c in cases])).reshape(2, 3, 50, 3)
    ids = torch.from_numpy(np.stack([c[3] for c in cases])).reshape(2, 3, 50)
    pivot = torch.stack([votes(c[1])[0] for c in cases]).reshape(2, 3, 3, 3)
    motion = torch.stack([votes(c[1])[1] for c in cases]).reshape(2, 3, 3, 3)
    got = canonicalize(kin, points, part_weights_from_ids(ids, 4, torch.float64), pivot, motion)
    for k, (_, labels, p, i) in enumerate(cases):
        np.testing.assert_allclose(got.reshape(6, 50, 3)[k].numpy(), canonicalize_points(p, i, labels, 4), atol=TOL)


def test_soft_part_weights_blend_and_are_differentiable():
    rng = np.random.default_rng(1)
    kin, labels, points, _ = chain_case(rng, 20)
    pivot, motion = votes(labels)
    logits = torch.randn(20, 4, dtype=torch.float64, requires_grad=True)
    out = canonicalize(kin, torch.from_numpy(points), torch.softmax(logits, -1), pivot.requires_grad_(),
                       motion.requires_grad_())
    out.sum().backward()
    assert logits.grad.abs().sum() > 0 and pivot.grad.abs().sum() > 0 and motion.grad.abs().sum() > 0


def test_real_item_gt_nocs_parts_joints_reproduce_naocs(tiny_dataset, laptop_spec):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 2, (24, 32), deterministic=True)
    kin = Kinematics.from_category(laptop_spec)
    for index in range(data.num_items):
        item = data[index]
        nocs = torch.from_numpy(item["nocs"]).double().flatten(-2).transpose(-1, -2)  # (Q, HW, 3)
        ids = torch.from_numpy(item["part_ids"]).flatten(-2)
        pivot = torch.from_numpy(item["joint_pivot"]).double()
        motion = torch.from_numpy(item["joint_axis"] * item["joint_value"][..., None]).double()
        got = canonicalize(kin, nocs, part_weights_from_ids(ids, kin.num_parts, torch.float64), pivot, motion)
        record = data.base.record(int(item["instance"]))
        for q in range(2):
            labels = record.joint_labels(int(item["pose_index"][q]))
            fg = ids[q].numpy() > 0
            expected = canonicalize_points(nocs[q].numpy()[fg], ids[q].numpy()[fg], labels, kin.num_parts)
            np.testing.assert_allclose(got[q].numpy()[fg], expected, atol=TOL)
            naocs = item["naocs"][q].reshape(3, -1).T[fg]
            np.testing.assert_allclose(got[q].numpy()[fg], naocs, atol=FLOAT16_TOL)


def test_axis_angle_matrix_matches_rodrigues_and_is_smooth_at_zero():
    rng = np.random.default_rng(2)
    for _ in range(10):
        r = rng.normal(size=3) * rng.choice([1e-6, 1e-3, 1.0, 3.0])
        got = axis_angle_matrix(torch.from_numpy(r)).numpy()
        np.testing.assert_allclose(got, rotation_matrix(r, np.linalg.norm(r)), atol=1e-12)
    zero = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    axis_angle_matrix(zero).sum().backward()
    assert torch.isfinite(zero.grad).all()
    np.testing.assert_allclose(axis_angle_matrix(zero).detach().numpy(), np.eye(3))


def test_aggregate_votes_weights_confidence_and_mask():
    pivot = torch.zeros(1, 1, 3, 2, 2)
    pivot[0, 0, :, 0, 0] = 1.0  # the only masked-in pixel with high confidence votes 1
    pivot[0, 0, :, 1, 1] = 5.0  # masked out: must not count
    motion = pivot.clone()
    confidence = torch.full((1, 1, 2, 2), -20.0)
    confidence[0, 0, 0, 0] = 20.0
    mask = torch.tensor([[1.0, 1.0], [1.0, 0.0]])
    p, m = aggregate_votes(pivot, motion, confidence, mask)
    np.testing.assert_allclose(p.numpy().ravel(), [1.0, 1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(m.numpy().ravel(), [1.0, 1.0, 1.0], atol=1e-6)
    # an empty mask gives zeros, not NaN
    p, _ = aggregate_votes(pivot, motion, confidence, torch.zeros(2, 2))
    assert torch.isfinite(p).all()


def test_canonical_joints_align_signs_with_the_prior_and_recover_values():
    kin = Kinematics(("revolute",), (1,), 2)
    axis = torch.tensor([-1.0, 0.0, 0.0])
    pivot = torch.tensor([[[0.5, 0.3, 0.2]]]).repeat(3, 1, 1)
    values = torch.tensor([0.7, -0.4, 0.0])
    motion = axis[None, None] * values[:, None, None]  # view 2 sits at canonical (vote 0)
    joints = canonical_joints(kin, pivot, motion, axis_prior=torch.tensor([[-0.9, 0.1, 0.0]]))
    np.testing.assert_allclose(joints.axis.numpy(), [[-1.0, 0.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(joints.values.numpy().ravel(), values.numpy(), atol=1e-6)
    np.testing.assert_allclose(joints.pivot.numpy(), [[0.5, 0.3, 0.2]], atol=1e-6)
    # every view canonical: the prior's direction is used
    joints = canonical_joints(kin, pivot, torch.zeros_like(motion), axis_prior=torch.tensor([[0.0, 0.0, 2.0]]))
    np.testing.assert_allclose(joints.axis.numpy(), [[0.0, 0.0, 1.0]], atol=1e-6)


def test_repose_votes_match_datagen_repose_labels_on_a_chain():
    rng = np.random.default_rng(3)
    kin, labels, points, ids = chain_case(rng)
    # canonical axes of the chain: the posed child axis moved back by its parent's motion
    canonical = canonical_labels(labels, kin.num_parts)
    values = [0.3, 0.02, -0.5]
    expected = repose_labels(canonical, values)
    joints = CanonicalJoints(torch.tensor(np.array([c.pivot for c in canonical])),
                             torch.tensor(np.array([c.axis for c in canonical])), torch.zeros(1, 3))
    pivot, motion = repose_votes(kin, joints, torch.tensor(values, dtype=torch.float64))
    weights = part_weights_from_ids(torch.from_numpy(ids), kin.num_parts, torch.float64)
    got = articulate(kin, torch.from_numpy(points), weights, pivot, motion).numpy()
    np.testing.assert_allclose(got, articulate_points(points, ids, expected, kin.num_parts), atol=TOL)
    # and there and back again
    back = canonicalize(kin, torch.from_numpy(got), weights, pivot, motion).numpy()
    np.testing.assert_allclose(back, points, atol=1e-10)


@pytest.mark.parametrize("value", [-2.9, -0.4, 0.0, 0.7, 3.0])
def test_fit_joint_value_recovers_a_rotation_about_an_off_centre_line_and_a_slide(value):
    rng = np.random.default_rng(3)
    axis = torch.tensor(rng.normal(size=3))
    axis = axis / axis.norm()
    pivot = torch.tensor([0.3, 0.8, 0.1], dtype=torch.float64)
    canonical = torch.tensor(rng.random((40, 3)))
    rot = torch.from_numpy(rotation_matrix(axis.numpy(), value))
    posed = (canonical - pivot) @ rot.T + pivot
    assert abs(float(fit_joint_value("revolute", canonical, posed, axis, pivot)) - value) < 1e-9
    # The line matters: a parallel line through another point does not explain the motion.
    assert value == 0.0 or abs(float(fit_joint_value("revolute", canonical, posed, axis, pivot + 0.5)) - value) > 1e-3
    slid = canonical + value * axis
    assert abs(float(fit_joint_value("prismatic", canonical, slid, axis, pivot)) - value) < 1e-9
    with pytest.raises(ValueError, match="Unknown joint type 'screw'"):
        fit_joint_value("screw", canonical, posed, axis, pivot)


def test_fit_joint_value_weights_out_stray_points():
    axis = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    pivot = torch.zeros(3, dtype=torch.float64)
    canonical = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.5], [1.0, 1.0, 0.0]], dtype=torch.float64)
    rot = torch.from_numpy(rotation_matrix(axis.numpy(), 0.5))
    posed = canonical @ rot.T
    posed[2] = torch.tensor([-1.0, -1.0, 0.0])  # a stray point, half a turn off
    weights = torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64)
    assert abs(float(fit_joint_value("revolute", canonical, posed, axis, pivot, weights)) - 0.5) < 1e-9
    assert abs(float(fit_joint_value("revolute", canonical, posed, axis, pivot)) - 0.5) > 0.1


def test_fit_joint_value_reads_a_rendered_items_state_off_its_nocs_and_naocs(tiny_dataset):
    data = StrobeNetDataset(tiny_dataset, "laptop", "train", 2, (24, 32), deterministic=True)
    for index in range(data.num_items):
        item = data[index]
        for q in range(2):
            lid = item["part_ids"][q] == 2
            nocs = torch.from_numpy(item["nocs"][q][:, lid].T).double()
            naocs = torch.from_numpy(item["naocs"][q][:, lid].T).double()
            got = fit_joint_value("revolute", naocs, nocs, torch.from_numpy(item["joint_axis"][q, 0]).double(),
                                  torch.from_numpy(item["joint_pivot"][q, 0]).double())
            assert abs(float(got) - float(item["joint_value"][q, 0])) < 5e-3  # float16 maps
