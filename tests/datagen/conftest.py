"""Small articulated objects built in memory for tests."""

import numpy as np
import pytest
import trimesh

from datagen.articulated import ArticulatedObject, Joint, Part


def make_chain_object() -> ArticulatedObject:
    """A base slab, a lid hinged on its back edge (x axis), and a flap on the lid
    sliding along the lid (prismatic) -- a chain base -> lid -> flap, plus a door
    on the base rotating about y: parts 1..4, joints 0..2."""
    base = trimesh.creation.box((0.4, 0.02, 0.3))
    base.apply_translation((0, 0.01, 0))
    lid = trimesh.creation.box((0.4, 0.3, 0.01))
    lid.apply_translation((0, 0.17, -0.145))
    flap = trimesh.creation.box((0.1, 0.05, 0.01))
    flap.apply_translation((0.1, 0.25, -0.135))
    door = trimesh.creation.box((0.01, 0.02, 0.1))
    door.apply_translation((0.205, 0.01, 0.0))
    parts = (Part("base", 1, base), Part("lid", 2, lid), Part("flap", 3, flap), Part("door", 4, door))
    joints = (
        Joint("lid", "revolute", 1, 2, np.array([0.0, 0.02, -0.15]), np.array([-1.0, 0.0, 0.0]), 0.0, 3.0),
        Joint("flap", "prismatic", 2, 3, np.array([0.1, 0.25, -0.135]), np.array([0.0, 1.0, 0.0]), 0.0, 0.08),
        Joint("door", "revolute", 1, 4, np.array([0.205, 0.0, 0.05]), np.array([0.0, 1.0, 0.0]), -1.5, 1.5),
    )
    return ArticulatedObject("chain", parts, joints)


@pytest.fixture
def chain_object() -> ArticulatedObject:
    return make_chain_object()
