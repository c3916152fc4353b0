"""The drawer-cabinet generator: determinism, geometry, joints and clearances."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import pytest

from datagen.categories import get_category
from datagen.kinematics import joint_motion, transform_points
from datagen.procedural import build_instance, write_asset
from datagen.procedural.drawer_cabinet import (
    BASE_STYLES,
    FRONT_STYLES,
    HANDLE_STYLES,
    sample_params,
)
from datagen.procedural.shapes import from_trimesh
from datagen.seeding import rng_for

CATEGORY = "drawer_cabinet"
#: Parts must keep this far apart (the brief asks for 1-3 mm).
MIN_GAP = 1e-3
#: Intersection volume accepted as "not intersecting", m^3.
MAX_OVERLAP = 1e-9


def _indices_covering(field: str, values: Sequence[str], count: int = 60) -> list[int]:
    """The first instance index showing each value of a style field (sampling only, no build)."""
    found: dict[str, int] = {}
    for index in range(count):
        value = getattr(sample_params(rng_for(0, "asset", CATEGORY, index)), field)
        found.setdefault(value, index)
    assert set(found) == set(values), f"{field}: only {sorted(found)} in {count} draws"
    return [found[v] for v in values]


def _posed(spec, values: Sequence[float]):
    """Manifold solids of every part with joint ``k`` at ``values[k]`` (native units)."""
    solids = [from_trimesh(part.mesh) for part in spec.parts]
    index = {part.name: k for k, part in enumerate(spec.parts)}
    for joint, value in zip(spec.joints, values, strict=True):
        motion = joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)
        solids[index[joint.child]] = solids[index[joint.child]].transform(motion[:3])
    return solids


def _assert_apart(spec, values: Sequence[float]) -> None:
    solids = _posed(spec, values)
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
    assert first.keys() == second.keys() and len(first) == 5  # urdf, json, three meshes
    for name in first:
        assert first[name] == second[name], name


def test_indices_and_seeds_give_different_shapes():
    specs = [build_instance(CATEGORY, i, seed=0) for i in range(6)] + [build_instance(CATEGORY, 0, seed=1)]
    extents = {tuple(np.round(s.parts[0].mesh.extents, 4)) for s in specs}
    assert len(extents) == len(specs)


def test_sampling_reaches_every_style_and_many_distinct_instances():
    params = [sample_params(rng_for(0, "asset", CATEGORY, i)) for i in range(300)]
    for field, values in (("base_style", BASE_STYLES), ("front_style", FRONT_STYLES),
                          ("handle_style", HANDLE_STYLES), ("top_style", ("flush", "slab")), ("niche", (0, 1))):
        assert {getattr(p, field) for p in params} == set(values), field
    assert len({(p.width, p.height, p.depth) for p in params}) == len(params)


@pytest.mark.parametrize("index", range(8))
def test_parts_are_single_watertight_meshes_in_the_manifest_order(index):
    spec = build_instance(CATEGORY, index, seed=0)
    category = get_category(CATEGORY)
    assert tuple(p.name for p in spec.parts) == category.parts
    assert tuple(j.name for j in spec.joints) == category.joint_names
    for part in spec.parts:
        assert part.mesh.is_watertight and part.mesh.body_count == 1, part.name
        assert len(part.mesh.faces) < 20_000, part.name
        assert part.mesh.volume > 0, part.name
    assert all(isinstance(v, int | float | str) for v in spec.params.values())


@pytest.mark.parametrize("index", range(8))
def test_sizes_are_those_of_real_cabinets_resting_on_the_floor(index):
    spec = build_instance(CATEGORY, index, seed=0)
    lo, hi = spec.parts[0].mesh.bounds
    width, height, depth = hi - lo
    assert 0.40 <= width <= 0.90 + 2 * 0.03 and 0.50 <= height <= 1.10 + 1e-6 and 0.35 <= depth <= 0.64
    everything = np.concatenate([p.mesh.vertices for p in spec.parts])
    assert everything[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert abs(lo[0] + hi[0]) < 1e-4 and abs(lo[2] + hi[2]) < 0.05


@pytest.mark.parametrize("index", range(6))
def test_joint_limits_hold_the_manifest_range_and_slide_along_front(index):
    spec = build_instance(CATEGORY, index, seed=0)
    ranges = {j.name: j for j in get_category(CATEGORY).joints}
    for joint in spec.joints:
        low, high = ranges[joint.name].native_range(joint.lower, joint.upper)
        assert joint.lower <= low <= high <= joint.upper
        assert joint.type == "prismatic" and joint.parent == "body" and joint.lower == 0.0
        assert np.allclose(joint.axis, (0, 0, 1))
        drawer = next(p for p in spec.parts if p.name == joint.child)
        box_depth = drawer.mesh.extents[2]  # tray + front + handle: the slide stays below it
        assert 0.4 * box_depth < joint.upper < 0.85 * box_depth


def test_top_drawer_sits_above_bottom_drawer():
    for index in range(6):
        spec = build_instance(CATEGORY, index, seed=0)
        top, bottom = spec.parts[1].mesh.bounds, spec.parts[2].mesh.bounds
        assert top[0, 1] > bottom[1, 1]


@pytest.mark.parametrize("field,values", [("front_style", FRONT_STYLES), ("handle_style", HANDLE_STYLES),
                                          ("base_style", BASE_STYLES)])
def test_parts_never_touch_over_the_manifest_range(field, values):
    ranges = get_category(CATEGORY).joints
    for index in _indices_covering(field, values):
        spec = build_instance(CATEGORY, index, seed=0)
        natives = [r.native_range(j.lower, j.upper) for r, j in zip(ranges, spec.joints, strict=True)]
        for fractions in itertools.product((0.0, 0.5, 1.0), repeat=2):
            values_native = [lo + f * (hi - lo) for f, (lo, hi) in zip(fractions, natives, strict=True)]
            _assert_apart(spec, values_native)
        _assert_apart(spec, [spec.joints[0].upper, spec.joints[1].upper])


@pytest.mark.parametrize("index", range(4))
def test_open_drawer_moves_to_the_front_and_is_hollow(index):
    spec = build_instance(CATEGORY, index, seed=0)
    body = spec.parts[0].mesh
    for joint, drawer in zip(spec.joints, spec.parts[1:], strict=True):
        motion = joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), joint.upper)
        opened = drawer.mesh.copy()
        opened.apply_transform(motion)
        shift = opened.vertices - drawer.mesh.vertices
        assert np.allclose(shift, (0.0, 0.0, joint.upper))
        assert opened.bounds[1, 2] > body.bounds[1, 2] + 0.5 * joint.upper
        # A point in the middle of the tray: outside the drawer, walled below and on four
        # sides, open above; and, the compartment being hollow, outside the body too.
        lo, hi = opened.bounds
        point = np.array([[(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2]])
        assert not opened.contains(point)[0]
        assert not body.contains(point)[0]
        closed_point = transform_points(np.linalg.inv(motion), point)
        assert not body.contains(closed_point)[0] and not drawer.mesh.contains(closed_point)[0]
        for direction, walled in (((0, -1, 0), True), ((0, 1, 0), False), ((1, 0, 0), True), ((-1, 0, 0), True),
                                  ((0, 0, 1), True), ((0, 0, -1), True)):
            hit = opened.ray.intersects_any(point, np.array([direction], dtype=float))[0]
            assert hit == walled, direction
