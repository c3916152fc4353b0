"""Invariants every registered category's generator must keep (all categories at once)."""

import numpy as np
import pytest
import yourdfpy

from datagen.categories import category_names, get_category
from datagen.procedural import (
    build_instance,
    generator_names,
    get_generator,
    register_generator,
    write_asset,
)
from datagen.urdf import load_articulated

CATEGORIES = category_names()


def test_every_category_has_its_generator():
    assert set(CATEGORIES) >= {"laptop", "oven", "eyeglasses", "drawer_cabinet", "washing_machine", "storage_box"}
    for name in CATEGORIES:
        assert get_category(name).generator in generator_names()


def test_registry_fails_loudly():
    with pytest.raises(ValueError, match="already registered"):
        register_generator("laptop")(lambda rng, name: None)
    with pytest.raises(ValueError, match="Unknown procedural generator 'toaster'. Valid values are: .*laptop"):
        get_generator("toaster")


@pytest.mark.parametrize("name", CATEGORIES)
def test_instances_load_and_match_the_category(name, tmp_path):
    category = get_category(name)
    urdf = write_asset(build_instance(category.generator, 7, seed=3), tmp_path)
    obj = load_articulated(urdf)
    assert obj.part_names == category.parts
    assert obj.joint_names == category.joint_names
    for spec, joint in zip(category.joints, obj.joints, strict=True):
        assert joint.type == spec.type
        assert joint.limited
        low, high = spec.native_range(joint.lower, joint.upper)
        assert joint.lower - 1e-9 <= low <= high <= joint.upper + 1e-9
        assert joint.lower - 1e-9 <= spec.native_canonical(joint.lower, joint.upper) <= joint.upper + 1e-9
    for part in obj.parts:
        assert part.mesh.is_watertight, f"{name}: part {part.name} is not watertight"
        assert len(part.mesh.faces) < 40000
    size = obj.posed_mesh(np.zeros(len(obj.joints))).extents
    assert 0.05 < size.max() < 2.5, f"{name}: implausible size {size} m"
    # yourdfpy (an independent URDF reader) loads the asset and agrees on the joints
    robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=True)
    assert sorted(robot.actuated_joint_names) == sorted(j.source for j in obj.joints)


@pytest.mark.parametrize("name", CATEGORIES)
def test_same_seed_same_bytes_other_index_other_shape(name, tmp_path):
    generator = get_category(name).generator
    a, b = tmp_path / "a", tmp_path / "b"
    write_asset(build_instance(generator, 2, seed=0), a)
    write_asset(build_instance(generator, 2, seed=0), b)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files and files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    extents = [build_instance(generator, i, seed=0).parts[0].mesh.extents for i in range(4)]
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.abs(extents[i] - extents[j]).max() > 1e-3, f"{name}: instances {i} and {j} look alike"
