"""Oven generator specifics (the contract shared by all generators is in test_generators.py)."""

import math

import numpy as np
import pytest

from datagen.categories import get_category
from datagen.kinematics import joint_motion, transform_points
from datagen.procedural import build_instance, write_asset
from datagen.procedural.shapes import box, from_trimesh

INDICES = range(10)
#: Intersection volume under which two parts count as disjoint, m^3 (1 mm^3).
DISJOINT_VOLUME = 1e-9


@pytest.fixture(scope="module")
def specs():
    return [build_instance("oven", i, seed=0) for i in INDICES]


def _door_range(spec):
    joint = spec.joints[0]
    return get_category("oven").joints[0].native_range(joint.lower, joint.upper)


def _motion(spec, value):
    joint = spec.joints[0]
    return joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)


def test_same_seed_writes_identical_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_asset(build_instance("oven", 3, seed=0), a)
    write_asset(build_instance("oven", 3, seed=0), b)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) == 4  # urdf, json, two meshes
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def test_indices_give_different_ovens(specs):
    sizes = np.array([[*s.parts[0].mesh.extents, s.parts[1].mesh.volume] for s in specs])
    for i in range(len(specs)):
        for j in range(i + 1, len(specs)):
            assert np.abs(sizes[i] - sizes[j]).max() > 1e-4, f"instances {i} and {j} look alike"


def test_both_styles_and_all_controls_occur():
    params = [build_instance("oven", i, seed=0).params for i in range(40)]
    assert {p["style"] for p in params} == {"range", "wall"}
    assert {p["handle_style"] for p in params} == {"bar", "flat", "recess"}
    assert {p["window_style"] for p in params} == {"recess", "pane", "framed"}
    assert all(2 <= p["knobs"] <= 6 for p in params)


def test_parts_are_single_watertight_meshes(specs):
    category = get_category("oven")
    for spec in specs:
        assert tuple(p.name for p in spec.parts) == category.parts
        assert tuple(j.name for j in spec.joints) == category.joint_names
        for part in spec.parts:
            assert part.mesh.is_watertight, f"{spec.name}: {part.name}"
            assert part.mesh.body_count == 1, f"{spec.name}: {part.name} has loose pieces"
            assert len(part.mesh.faces) < 20000


def test_sizes_are_those_of_real_ovens(specs):
    for spec in specs:
        width, height, depth = np.ptp(np.vstack([p.mesh.bounds for p in spec.parts]), axis=0)
        assert 0.5 <= width <= 0.9
        assert 0.5 <= height <= 1.15  # a range's back guard stands above its 0.85-0.95 m top
        assert 0.5 <= depth <= 0.8  # with the door and its handle


def test_rests_on_the_floor_centred(specs):
    for spec in specs:
        bounds = np.vstack([p.mesh.bounds for p in spec.parts])
        low, high = bounds.min(axis=0), bounds.max(axis=0)
        assert low[1] == pytest.approx(0.0, abs=1e-9)
        assert (low[0] + high[0]) / 2 == pytest.approx(0.0, abs=1e-9)
        assert (low[2] + high[2]) / 2 == pytest.approx(0.0, abs=1e-9)


def test_door_limits_contain_the_manifest_range(specs):
    for spec in specs:
        joint = spec.joints[0]
        low, high = _door_range(spec)
        assert joint.lower == 0.0 and joint.upper == pytest.approx(math.pi / 2)
        assert joint.lower <= low and high <= joint.upper + 1e-12


def test_parts_never_intersect(specs):
    for spec in specs:
        body = from_trimesh(spec.parts[0].mesh)
        door = from_trimesh(spec.parts[1].mesh)
        for value in np.linspace(*_door_range(spec), 5):
            overlap = (body ^ door.transform(_motion(spec, value)[:3, :])).volume()
            assert overlap < DISJOINT_VOLUME, f"{spec.name} at {math.degrees(value):.0f} deg"


def test_door_hinges_at_its_bottom_front_and_opens_forwards_and_down(specs):
    for spec in specs:
        joint = spec.joints[0]
        door = spec.parts[1].mesh
        body = spec.parts[0].mesh
        assert np.allclose(np.abs(joint.axis), (1.0, 0.0, 0.0))
        assert joint.origin[1] == pytest.approx(door.bounds[0, 1], abs=0.01)  # bottom edge
        assert joint.origin[2] == pytest.approx(door.bounds[0, 2], abs=0.01)  # back face
        assert door.bounds[0, 2] > body.bounds[0, 2] + 0.4  # the door is at the front
        top_edge = door.vertices[door.vertices[:, 1] > door.bounds[1, 1] - 1e-6]
        for value in (math.radians(30), math.pi / 2):
            moved = transform_points(_motion(spec, value), top_edge)
            assert moved[:, 2].min() > top_edge[:, 2].max() + 0.1  # towards +z
            assert moved[:, 1].max() < top_edge[:, 1].min() - 0.02  # and down
        wide_open = transform_points(_motion(spec, math.pi / 2), door.vertices)
        assert wide_open[:, 1].min() >= 0.0  # the open door and its handle clear the floor


def test_body_is_hollow_behind_the_door(specs):
    for spec in specs:
        door = spec.parts[1].mesh
        center = door.bounds.mean(axis=0)
        # A 5 cm cube 15 cm behind the door's centre lies in the cavity, not in the body.
        probe = box((0.05, 0.05, 0.05), (center[0], center[1], door.bounds[0, 2] - 0.15))
        assert (from_trimesh(spec.parts[0].mesh) ^ probe).volume() < 1e-12, spec.name
