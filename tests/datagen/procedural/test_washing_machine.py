"""The washing-machine generator: determinism, geometry, joints and clearances."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest

from datagen.categories import get_category
from datagen.kinematics import joint_motion
from datagen.procedural import build_instance, write_asset
from datagen.procedural.shapes import from_trimesh
from datagen.procedural.washing_machine import (
    GLASS_STYLES,
    HANDLE_STYLES,
    PANEL_STYLES,
    PLATE_STYLES,
    sample_params,
)
from datagen.seeding import rng_for

CATEGORY = "washing_machine"
#: Parts must keep this far apart (the brief asks for 1-3 mm).
MIN_GAP = 1e-3
#: Intersection volume accepted as "not intersecting", m^3.
MAX_OVERLAP = 1e-9
#: Door angles checked, degrees: dense where the glass bowl leaves the porthole.
DOOR_ANGLES = (0, 2, 5, 8, 12, 16, 20, 25, 30, 40, 50, 65, 80, 95, 110)


def _indices_covering(field: str, values: Sequence, count: int = 60) -> list[int]:
    """The first instance index showing each value of a style field (sampling only, no build)."""
    found: dict = {}
    for index in range(count):
        value = getattr(sample_params(rng_for(0, "asset", CATEGORY, index)), field)
        found.setdefault(value, index)
    assert set(found) == set(values), f"{field}: only {sorted(found)} in {count} draws"
    return [found[v] for v in values]


def _moved(mesh, joint, value):
    moved = mesh.copy()
    moved.apply_transform(joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value))
    return moved


def _assert_apart(spec, values: Sequence[float]) -> None:
    solids = [from_trimesh(part.mesh) for part in spec.parts]
    for k, (joint, value) in enumerate(zip(spec.joints, values, strict=True)):
        motion = joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)
        solids[k + 1] = solids[k + 1].transform(motion[:3])
    for (a, sa), (b, sb) in itertools.combinations(enumerate(solids), 2):
        names = (spec.parts[a].name, spec.parts[b].name, [round(v, 4) for v in values])
        assert (sa ^ sb).volume() < MAX_OVERLAP, names
        assert sa.min_gap(sb, 0.01) >= MIN_GAP, names


def _files(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_writes_identical_bytes(tmp_path):
    write_asset(build_instance(CATEGORY, 3, seed=0), tmp_path / "a")
    write_asset(build_instance(CATEGORY, 3, seed=0), tmp_path / "b")
    first, second = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert first.keys() == second.keys() and len(first) == 5
    for name in first:
        assert first[name] == second[name], name


def test_indices_and_seeds_give_different_shapes():
    specs = [build_instance(CATEGORY, i, seed=0) for i in range(6)] + [build_instance(CATEGORY, 0, seed=1)]
    signatures = {(tuple(np.round(s.parts[0].mesh.extents, 4)), round(s.parts[1].mesh.volume, 7)) for s in specs}
    assert len(signatures) == len(specs)


def test_sampling_reaches_every_style_and_many_distinct_instances():
    params = [sample_params(rng_for(0, "asset", CATEGORY, i)) for i in range(300)]
    for field, values in (("panel_style", PANEL_STYLES), ("glass_style", GLASS_STYLES),
                          ("handle_style", HANDLE_STYLES), ("plate_style", PLATE_STYLES),
                          ("hinge_side", ("left", "right")), ("drawer_side", ("left", "right")),
                          ("drawer_compartments", (1, 2, 3)), ("top_style", ("flush", "slab"))):
        assert {getattr(p, field) for p in params} == set(values), field
    assert len({(p.width, p.depth, p.door_radius) for p in params}) == len(params)


@pytest.mark.parametrize("index", range(8))
def test_parts_are_single_watertight_meshes_in_the_manifest_order(index):
    spec = build_instance(CATEGORY, index, seed=0)
    category = get_category(CATEGORY)
    assert tuple(p.name for p in spec.parts) == category.parts
    assert tuple(j.name for j in spec.joints) == category.joint_names
    for part in spec.parts:
        assert part.mesh.is_watertight and part.mesh.body_count == 1, part.name
        assert len(part.mesh.faces) < 20_000, part.name


@pytest.mark.parametrize("index", range(8))
def test_sizes_are_those_of_real_machines_resting_on_the_floor(index):
    spec = build_instance(CATEGORY, index, seed=0)
    lo, hi = spec.parts[0].mesh.bounds
    width, height, _ = hi - lo
    assert 0.56 <= width <= 0.64 + 2 * 0.015 and 0.82 <= height <= 0.90 + 1e-6
    depth = spec.params["depth"]
    assert 0.48 <= depth <= 0.66 and lo[2] == pytest.approx(-depth / 2, abs=1e-6)
    everything = np.concatenate([p.mesh.vertices for p in spec.parts])
    assert everything[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert abs(lo[0] + hi[0]) < 1e-4
    door = spec.parts[1].mesh
    assert 0.34 <= door.extents[1] <= 0.52  # a 34-50 cm porthole door


@pytest.mark.parametrize("index", range(6))
def test_joints_hold_the_manifest_range_on_the_conventional_axes(index):
    spec = build_instance(CATEGORY, index, seed=0)
    ranges = {j.name: j for j in get_category(CATEGORY).joints}
    for joint in spec.joints:
        low, high = ranges[joint.name].native_range(joint.lower, joint.upper)
        assert joint.lower <= low <= high <= joint.upper and joint.lower == 0.0
    door, drawer = spec.joints
    assert door.type == "revolute" and abs(abs(door.axis[1]) - 1.0) < 1e-12
    assert 1.9 <= door.upper <= 2.1
    assert drawer.type == "prismatic" and np.allclose(drawer.axis, (0, 0, 1))
    # The hinge line lies beside the door's round frame, on the side the params name.
    door_mesh, cx = spec.parts[1].mesh, spec.params["door_center_x"]
    side = -1 if spec.params["hinge_side"] == "left" else 1
    assert side * (door.origin[0] - cx) > spec.params["door_radius"]
    assert door_mesh.bounds[0, 0] - 0.011 <= door.origin[0] <= door_mesh.bounds[1, 0] + 0.011


@pytest.mark.parametrize("field,values", [("glass_style", GLASS_STYLES), ("hinge_side", ("left", "right")),
                                          ("panel_style", PANEL_STYLES), ("plate_style", PLATE_STYLES)])
def test_parts_never_touch_over_the_manifest_range(field, values):
    door_range, drawer_range = get_category(CATEGORY).joints
    for index in _indices_covering(field, values):
        spec = build_instance(CATEGORY, index, seed=0)
        door, drawer = spec.joints
        d_lo, d_hi = drawer_range.native_range(drawer.lower, drawer.upper)
        assert door_range.native_range(door.lower, door.upper) == (0.0, math.radians(110))
        for degrees, slide in itertools.product(DOOR_ANGLES, (d_lo, d_hi)):
            _assert_apart(spec, [math.radians(degrees), slide])
        _assert_apart(spec, [door.upper, 0.5 * (d_lo + d_hi)])


@pytest.mark.parametrize("index", range(4))
def test_door_swings_out_towards_the_front_and_closes_a_hollow_drum(index):
    spec = build_instance(CATEGORY, index, seed=0)
    body, door_part, _ = spec.parts
    door = spec.joints[0]
    p = spec.params
    cx = p["door_center_x"]
    cy = p["foot_height"] + p["door_bottom_space"] + p["door_radius"]
    side = -1 if p["hinge_side"] == "left" else 1
    far = door_part.mesh.vertices[:, 0] * side < (cx * side - 0.5 * p["door_radius"])
    z_before = door_part.mesh.vertices[far, 2].mean()
    for degrees in (20, 60, 110):
        opened = _moved(door_part.mesh, door, math.radians(degrees))
        assert opened.vertices[far, 2].mean() > z_before + 0.1 * p["door_radius"]
        assert np.allclose(opened.vertices[:, 1], door_part.mesh.vertices[:, 1])  # vertical hinge
    # Behind the closed door: an empty drum inside the body, glass in front of it.
    inside = np.array([[cx, cy, p["depth"] / 2 - p["front_wall"] - 0.05]])
    assert not body.mesh.contains(inside)[0]
    for direction in ((0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)):
        assert body.mesh.ray.intersects_any(inside, np.array([direction], dtype=float))[0], direction
    assert door_part.mesh.ray.intersects_any(inside, np.array([[0.0, 0.0, 1.0]]))[0]


@pytest.mark.parametrize("index", range(4))
def test_detergent_drawer_slides_out_of_a_hollow_slot(index):
    spec = build_instance(CATEGORY, index, seed=0)
    body, door_part, drawer_part = spec.parts
    joint = spec.joints[1]
    opened = _moved(drawer_part.mesh, joint, joint.upper)
    assert np.allclose(opened.vertices - drawer_part.mesh.vertices, (0.0, 0.0, joint.upper))
    # Drawer in the panel strip, above the door (so the two can never meet).
    assert drawer_part.mesh.bounds[0, 1] > door_part.mesh.bounds[1, 1]
    lo, hi = drawer_part.mesh.bounds
    slot_back = np.array([[(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2] + 0.02]])
    assert not body.mesh.contains(slot_back)[0] and not opened.contains(slot_back)[0]
    up = np.array([[0.0, 1.0, 0.0]])
    assert body.mesh.ray.intersects_any(slot_back, up)[0]  # the slot is a pocket in the body
