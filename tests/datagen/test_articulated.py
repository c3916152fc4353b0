import numpy as np
import pytest
import trimesh

from datagen.articulated import ArticulatedObject, Joint, Part
from datagen.kinematics import rotation_matrix


def test_zero_configuration_is_identity(chain_object):
    assert np.allclose(chain_object.part_transforms([0, 0, 0]), np.eye(4))


def test_child_of_a_chain_follows_its_parent(chain_object):
    angle, slide = 0.7, 0.05
    transforms = chain_object.part_transforms({"lid": angle, "flap": slide})
    lid_joint = chain_object.joints[0]
    # Oracle: rotate the flap's zero-config origin about the lid hinge by hand.
    rot = rotation_matrix(lid_joint.axis, angle)
    flap_origin = np.array([0.1, 0.25, -0.135])
    expected = rot @ (flap_origin + slide * np.array([0, 1, 0]) - lid_joint.origin) + lid_joint.origin
    got = transforms[2][:3, :3] @ flap_origin + transforms[2][:3, 3]
    assert np.allclose(got, expected, atol=1e-12)
    # The door hangs on the base, so the lid does not move it.
    assert np.allclose(transforms[3], np.eye(4))


def test_joint_values_reject_unknown_names(chain_object):
    with pytest.raises(ValueError, match="unknown joint.*'hatch'.*valid joints"):
        chain_object.joint_values({"hatch": 1.0})
    with pytest.raises(ValueError, match="expected 3 joint values, got 2"):
        chain_object.joint_values([0.0, 1.0])


def test_subtree(chain_object):
    assert chain_object.subtree(2) == {2, 3}
    assert chain_object.subtree(1) == {1, 2, 3, 4}


def test_scaled_keeps_articulation_rigid(chain_object):
    scale = np.array([1.3, 0.8, 1.1])
    scaled = chain_object.scaled(scale)
    q = [0.4, 0.03 * np.linalg.norm(scale * [0, 1, 0]), 0.2]
    posed = scaled.posed_part_meshes(q)
    rest = scaled.posed_part_meshes([0, 0, 0])
    for a, b in zip(posed, rest, strict=True):  # rigid: pairwise distances preserved
        da = np.linalg.norm(a.vertices[0] - a.vertices[1:], axis=1)
        db = np.linalg.norm(b.vertices[0] - b.vertices[1:], axis=1)
        assert np.allclose(da, db, atol=1e-9)
    assert np.allclose(scaled.parts[0].mesh.extents, chain_object.parts[0].mesh.extents * scale)
    assert scaled.joints[1].upper == pytest.approx(0.08 * 0.8)
    with pytest.raises(ValueError, match="positive"):
        chain_object.scaled([1, 0, 1])


def test_structure_is_validated():
    box = trimesh.creation.box()
    with pytest.raises(ValueError, match="2 parts need 1 joints"):
        ArticulatedObject("x", (Part("a", 1, box), Part("b", 2, box)), ())
    with pytest.raises(ValueError, match="unknown type 'floating'"):
        Joint("j", "floating", 1, 2, np.zeros(3), np.ones(3), 0, 1)
