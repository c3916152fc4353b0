import numpy as np
import trimesh

from datagen.articulated import ArticulatedObject, Joint, Part
from datagen.categories import Category, JointRange
from datagen.collisions import CollisionProbe
from datagen.config import SceneConfig
from datagen.frames import nocs_frame
from datagen.render.scene import sample_pose


def _slider(overlap_at_rest: float = 0.0) -> ArticulatedObject:
    """A fixed block and a block sliding towards it along +x (they meet at x = 0.3)."""
    base = trimesh.creation.box((0.2, 0.2, 0.2))
    base.apply_translation((0.4, 0, 0))
    mover = trimesh.creation.box((0.2, 0.15, 0.15))  # thinner: its sides are not on the base's planes
    mover.apply_translation((overlap_at_rest, 0, 0))
    joint = Joint("slide", "prismatic", 1, 2, np.zeros(3), np.array([1.0, 0, 0]), 0.0, 0.3)
    return ArticulatedObject("slider", (Part("base", 1, base), Part("mover", 2, mover)), (joint,))


def test_detects_parts_passing_through_each_other():
    probe = CollisionProbe(_slider(), [0.0], np.random.default_rng(0))
    assert not probe.collides([0.0])
    assert not probe.collides([0.19])   # still 1 cm apart
    assert probe.collides([0.28])       # 8 cm deep inside the base


def test_contact_present_at_rest_is_allowed():
    probe = CollisionProbe(_slider(overlap_at_rest=0.21), [0.0], np.random.default_rng(0))
    assert probe.baseline.max() > 0
    assert not probe.collides([0.0])
    assert probe.collides([0.1])


def test_sample_pose_redraws_colliding_joint_values(tmp_path):
    obj = _slider()
    slide = JointRange("slide", "prismatic", "base", "mover", "fraction", (0.0, 1.0), 0.0)
    category = Category("slider", "", "box_lid", ("base", "mover"), (slide,), "+y", "+z", (1.0, 2.0),
                        (0.0, 10.0), (0.0, 10.0), 1, 1, tmp_path)
    frame = nocs_frame(obj, [0.0])
    probe = CollisionProbe(obj, [0.0], np.random.default_rng(1))
    guarded = [sample_pose(np.random.default_rng(s), category, obj, frame, SceneConfig(), probe).values[0]
               for s in range(40)]
    assert max(guarded) < 0.21  # beyond ~0.2 the mover is inside the base
    free = [sample_pose(np.random.default_rng(s), category, obj, frame, SceneConfig()).values[0] for s in range(40)]
    assert max(free) > 0.21
