import numpy as np
import pytest

from datagen.frames import (
    NOCS_CENTER,
    NocsFrame,
    articulate_points,
    canonical_rotation,
    canonicalize_points,
    joint_labels,
    nocs_frame,
    repose_labels,
)

CANONICAL = [np.pi / 2, 0.0, 0.0]


def _posed_points(obj, q):
    meshes = obj.posed_part_meshes(q)
    points = np.concatenate([m.vertices for m in meshes])
    ids = np.concatenate([np.full(len(m.vertices), i + 1) for i, m in enumerate(meshes)])
    return points, ids


def test_nocs_frame_normalises_canonical_shape(chain_object):
    frame = nocs_frame(chain_object, CANONICAL)
    nocs = frame.to_nocs(chain_object.posed_mesh(CANONICAL).vertices)
    low, high = nocs.min(0), nocs.max(0)
    assert np.allclose((low + high) / 2, NOCS_CENTER)
    assert np.linalg.norm(high - low) == pytest.approx(1.0)
    assert np.allclose(frame.from_nocs(nocs), chain_object.posed_mesh(CANONICAL).vertices)
    assert np.allclose(frame.inverse @ frame.matrix, np.eye(4))
    again = NocsFrame.from_dict(frame.to_dict())
    assert np.allclose(again.matrix, frame.matrix)


def test_canonical_rotation_maps_axes():
    r = canonical_rotation("+z", "-y")
    assert np.allclose(r @ [0, 0, 1], [0, 1, 0])
    assert np.allclose(r @ [0, -1, 0], [0, 0, 1])
    assert np.isclose(np.linalg.det(r), 1.0)
    with pytest.raises(ValueError, match="different axes"):
        canonical_rotation("+z", "-z")


def test_canonicalize_recovers_canonical_shape_and_round_trips(chain_object):
    frame = nocs_frame(chain_object, CANONICAL)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = [rng.uniform(0, 3.0), rng.uniform(0, 0.08), rng.uniform(-1.5, 1.5)]
        posed, ids = _posed_points(chain_object, q)
        canonical, _ = _posed_points(chain_object, CANONICAL)
        labels = joint_labels(chain_object, q, CANONICAL, frame)
        naocs = canonicalize_points(frame.to_nocs(posed), ids, labels, 4)
        assert np.abs(naocs - frame.to_nocs(canonical)).max() < 1e-9
        back = articulate_points(naocs, ids, labels, 4)
        assert np.abs(back - frame.to_nocs(posed)).max() < 1e-6


def test_labels_follow_method_conventions(chain_object):
    frame = nocs_frame(chain_object, CANONICAL)
    q = [1.0, 0.04, 0.3]
    labels = joint_labels(chain_object, q, CANONICAL, frame)
    for label in labels:
        assert np.isclose(np.linalg.norm(label.axis), 1.0)
        # pivot is the axis point nearest the cube centre: the offset is orthogonal to the axis
        assert abs(np.dot(label.pivot - NOCS_CENTER, label.axis)) < 1e-9
    assert labels[0].value == pytest.approx(1.0 - np.pi / 2)
    assert labels[1].value == pytest.approx(0.04 / frame.diagonal)  # prismatic in NOCS units
    assert labels[0].vote.shape == (6,)


def test_repose_labels_match_labels_of_the_real_pose(chain_object):
    frame = nocs_frame(chain_object, CANONICAL)
    canonical_labels = joint_labels(chain_object, CANONICAL, CANONICAL, frame)
    q = np.array([0.6, 0.05, -0.4])
    truth = joint_labels(chain_object, q, CANONICAL, frame)
    relative = [lab.value for lab in truth]
    predicted = repose_labels(canonical_labels, relative)
    for a, b in zip(predicted, truth, strict=True):
        assert np.allclose(a.pivot, b.pivot, atol=1e-9)
        assert np.allclose(a.axis, b.axis, atol=1e-9)


def test_bad_shapes_are_rejected(chain_object):
    frame = nocs_frame(chain_object, CANONICAL)
    labels = joint_labels(chain_object, CANONICAL, CANONICAL, frame)
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \(4, 4\)"):
        canonicalize_points(np.zeros((4, 4)), np.ones(4), labels, 4)
