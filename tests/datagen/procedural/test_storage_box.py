"""The storage-box generator: determinism, geometry, joint and clearances."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from datagen.categories import get_category
from datagen.kinematics import joint_motion, transform_points
from datagen.procedural import build_instance, write_asset
from datagen.procedural.shapes import from_trimesh
from datagen.procedural.storage_box import (
    FEET,
    LID_STYLES,
    SIDE_HANDLES,
    TOP_HANDLES,
    sample_params,
)
from datagen.seeding import rng_for

CATEGORY = "storage_box"
#: Parts must keep this far apart (the brief asks for 1-3 mm).
MIN_GAP = 1e-3
#: Intersection volume accepted as "not intersecting", m^3.
MAX_OVERLAP = 1e-9
#: Lid angles checked, degrees (the manifest samples 0..120).
LID_ANGLES = (0, 3, 8, 15, 25, 40, 60, 75, 90, 105, 120)


def _indices_covering(field: str, values: Sequence[str], count: int = 80) -> list[int]:
    """The first instance index showing each value of a style field (sampling only, no build)."""
    found: dict[str, int] = {}
    for index in range(count):
        value = getattr(sample_params(rng_for(0, "asset", CATEGORY, index)), field)
        found.setdefault(value, index)
    assert set(found) == set(values), f"{field}: only {sorted(found)} in {count} draws"
    return [found[v] for v in values]


def _lid_motion(joint, value: float) -> np.ndarray:
    return joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)


def _assert_apart(spec, value: float) -> None:
    box, lid = (from_trimesh(part.mesh) for part in spec.parts)
    lid = lid.transform(_lid_motion(spec.joints[0], value)[:3])
    assert (box ^ lid).volume() < MAX_OVERLAP, value
    assert box.min_gap(lid, 0.01) >= MIN_GAP, value


def _files(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_writes_identical_bytes(tmp_path):
    write_asset(build_instance(CATEGORY, 3, seed=0), tmp_path / "a")
    write_asset(build_instance(CATEGORY, 3, seed=0), tmp_path / "b")
    first, second = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert first.keys() == second.keys() and len(first) == 4  # urdf, json, two meshes
    for name in first:
        assert first[name] == second[name], name


def test_indices_and_seeds_give_different_shapes():
    specs = [build_instance(CATEGORY, i, seed=0) for i in range(6)] + [build_instance(CATEGORY, 0, seed=1)]
    extents = {tuple(np.round(s.parts[0].mesh.extents, 4)) for s in specs}
    assert len(extents) == len(specs)


def test_sampling_reaches_every_style_and_many_distinct_instances():
    params = [sample_params(rng_for(0, "asset", CATEGORY, i)) for i in range(300)]
    for field, values in (("lid_style", LID_STYLES), ("top_handle", TOP_HANDLES),
                          ("side_handles", SIDE_HANDLES), ("foot_style", FEET), ("knuckles", (0, 1))):
        assert {getattr(p, field) for p in params} == set(values), field
    assert {p.corner_radius == 0 for p in params} == {True, False}
    assert {p.taper == 0 for p in params} == {True, False}
    assert len({(p.width, p.depth, p.height) for p in params}) == len(params)


@pytest.mark.parametrize("index", range(10))
def test_parts_are_single_watertight_meshes_in_the_manifest_order(index):
    spec = build_instance(CATEGORY, index, seed=0)
    category = get_category(CATEGORY)
    assert tuple(p.name for p in spec.parts) == category.parts
    assert tuple(j.name for j in spec.joints) == category.joint_names
    for part in spec.parts:
        assert part.mesh.is_watertight and part.mesh.body_count == 1, part.name
        assert len(part.mesh.faces) < 20_000, part.name


@pytest.mark.parametrize("index", range(10))
def test_sizes_are_those_of_real_boxes_resting_on_the_floor(index):
    spec = build_instance(CATEGORY, index, seed=0)
    p = spec.params
    lo, hi = spec.parts[0].mesh.bounds
    width, _, depth = hi - lo
    assert 0.20 <= p["width"] <= 0.70 and 0.15 <= p["depth"] <= p["width"] + 1e-9
    # Side handles may stick out up to 4 cm a side.
    assert p["width"] - 1e-6 <= width <= p["width"] + 0.08 and depth == pytest.approx(p["depth"], abs=1e-5)
    everything = np.concatenate([part.mesh.vertices for part in spec.parts])
    assert everything[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert abs(lo[0] + hi[0]) < 1e-4 and abs(lo[2] + hi[2]) < 1e-4


@pytest.mark.parametrize("index", range(6))
def test_lid_hinge_sits_on_the_back_top_edge_and_holds_the_manifest_range(index):
    spec = build_instance(CATEGORY, index, seed=0)
    (joint,) = spec.joints
    (manifest,) = get_category(CATEGORY).joints
    low, high = manifest.native_range(joint.lower, joint.upper)
    assert (low, high) == pytest.approx((0.0, math.radians(120)))
    assert joint.lower == 0.0 and high <= joint.upper <= 2.2
    assert joint.type == "revolute" and abs(abs(joint.axis[0]) - 1.0) < 1e-12
    box = spec.parts[0].mesh
    assert joint.origin[1] == pytest.approx(box.bounds[1, 1], abs=0.003)  # at the box top
    assert box.bounds[0, 2] - 0.012 <= joint.origin[2] < box.bounds[0, 2]  # just behind the back


@pytest.mark.parametrize("field,values", [("lid_style", LID_STYLES), ("side_handles", SIDE_HANDLES),
                                          ("top_handle", TOP_HANDLES)])
def test_lid_never_touches_the_box_over_the_manifest_range(field, values):
    for index in _indices_covering(field, values):
        spec = build_instance(CATEGORY, index, seed=0)
        for degrees in LID_ANGLES:
            _assert_apart(spec, math.radians(degrees))
        _assert_apart(spec, spec.joints[0].upper)


@pytest.mark.parametrize("index", range(6))
def test_opening_lifts_the_lid_front_edge(index):
    spec = build_instance(CATEGORY, index, seed=0)
    lid = spec.parts[1].mesh
    front = lid.vertices[:, 2] > lid.bounds[1, 2] - 0.01
    for degrees, rise in ((30, 0.4), (90, 0.9)):
        opened = transform_points(_lid_motion(spec.joints[0], math.radians(degrees)), lid.vertices)
        lifted = opened[front, 1].mean() - lid.vertices[front, 1].mean()
        assert lifted > rise * math.sin(math.radians(degrees)) * spec.params["depth"]
        assert np.allclose(opened[:, 0], lid.vertices[:, 0])  # the hinge runs along x


@pytest.mark.parametrize("index", range(4))
def test_box_is_open_topped_with_a_real_cavity(index):
    spec = build_instance(CATEGORY, index, seed=0)
    box, lid = spec.parts[0].mesh, spec.parts[1].mesh
    p = spec.params
    inside = np.array([[0.0, p["foot_height"] + p["bottom"] + 0.5 * (p["height"] - p["bottom"]), 0.0]])
    assert not box.contains(inside)[0]
    assert box.volume < 0.5 * np.prod(box.extents)
    for direction, walled in (((0, -1, 0), True), ((0, 1, 0), False), ((1, 0, 0), True), ((-1, 0, 0), True),
                              ((0, 0, 1), True), ((0, 0, -1), True)):
        assert box.ray.intersects_any(inside, np.array([direction], dtype=float))[0] == walled, direction
    assert lid.ray.intersects_any(inside, np.array([[0.0, 1.0, 0.0]]))[0]  # the closed lid covers it
