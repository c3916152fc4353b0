"""Laptop generator specifics (the contract shared by all generators is in test_generators.py)."""

import json
import math

import numpy as np
import pytest

from datagen.categories import get_category
from datagen.kinematics import joint_motion, transform_points
from datagen.procedural import build_instance, write_asset
from datagen.procedural.shapes import from_trimesh

INDICES = range(8)
#: Intersection volume under which two parts count as disjoint, m^3 (1 mm^3).
DISJOINT_VOLUME = 1e-9


@pytest.fixture(scope="module")
def specs():
    return [build_instance("laptop", i, seed=0) for i in INDICES]


def _lid_range(spec):
    joint = spec.joints[0]
    return get_category("laptop").joints[0].native_range(joint.lower, joint.upper)


def _lid_vertices(spec, value):
    """(N, 3) lid vertices with the lid opened to ``value`` radians, object frame."""
    joint = spec.joints[0]
    motion = joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)
    return transform_points(motion, spec.parts[1].mesh.vertices)


def _overlap(spec, value):
    """Volume (m^3) shared by the base and the lid opened to ``value`` radians."""
    joint = spec.joints[0]
    motion = joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)
    lid = from_trimesh(spec.parts[1].mesh).transform(motion[:3, :])
    return (from_trimesh(spec.parts[0].mesh) ^ lid).volume()


def test_same_seed_writes_identical_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_asset(build_instance("laptop", 3, seed=0), a)
    write_asset(build_instance("laptop", 3, seed=0), b)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) == 4  # urdf, json, two meshes
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def test_sampled_parameters_are_recorded(tmp_path):
    spec = build_instance("laptop", 3, seed=0)
    write_asset(spec, tmp_path)
    params = json.loads((tmp_path / f"{spec.name}.json").read_text())["params"]
    assert params["width"] == pytest.approx(spec.params["width"], rel=1e-7)
    assert params["key_style"] in ("chiclet", "pockets")
    assert set(params) == set(spec.params)


def test_indices_give_different_laptops(specs):
    sizes = np.array([[*s.parts[0].mesh.extents, s.parts[1].mesh.volume] for s in specs])
    for i in range(len(specs)):
        for j in range(i + 1, len(specs)):
            assert np.abs(sizes[i] - sizes[j]).max() > 1e-4, f"instances {i} and {j} look alike"


def test_parts_are_single_watertight_meshes(specs):
    category = get_category("laptop")
    for spec in specs:
        assert tuple(p.name for p in spec.parts) == category.parts
        assert tuple(j.name for j in spec.joints) == category.joint_names
        for part in spec.parts:
            assert part.mesh.is_watertight, f"{spec.name}: {part.name}"
            assert part.mesh.body_count == 1, f"{spec.name}: {part.name} has loose pieces"
            assert len(part.mesh.faces) < 20000


def test_sizes_are_those_of_real_laptops(specs):
    for spec in specs:
        width, height, depth = spec.parts[0].mesh.extents
        assert 0.28 <= width <= 0.42
        assert 0.17 <= depth <= 0.32
        assert 0.008 <= height <= 0.03
        lid = spec.parts[1].mesh.extents
        assert 0.003 <= lid[1] <= 0.02  # closed lid thickness (with a hinge barrel)


def test_rests_on_the_floor_centred(specs):
    for spec in specs:
        bounds = np.vstack([p.mesh.bounds for p in spec.parts])
        low, high = bounds.min(axis=0), bounds.max(axis=0)
        assert low[1] == pytest.approx(0.0, abs=1e-9)
        assert (low[0] + high[0]) / 2 == pytest.approx(0.0, abs=1e-9)
        assert (low[2] + high[2]) / 2 == pytest.approx(0.0, abs=1e-9)


def test_lid_limits_contain_the_manifest_range(specs):
    for spec in specs:
        joint = spec.joints[0]
        low, high = _lid_range(spec)
        assert joint.lower == 0.0  # closed
        assert joint.lower <= low and high <= joint.upper < math.pi
        assert low == pytest.approx(math.radians(20)) and high == pytest.approx(math.radians(160))


def test_parts_never_intersect(specs):
    for spec in specs:
        low, high = _lid_range(spec)
        for value in (0.0, low, math.pi / 2, high, spec.joints[0].upper):
            assert _overlap(spec, value) < DISJOINT_VOLUME, f"{spec.name} at {math.degrees(value):.0f} deg"


def test_closed_lid_lies_on_the_base(specs):
    for spec in specs:
        base, lid = spec.parts[0].mesh, spec.parts[1].mesh
        assert lid.center_mass[1] > base.bounds[1, 1]  # above the base top
        assert np.allclose(lid.extents[[0, 2]], base.extents[[0, 2]], atol=0.01)  # same footprint


def test_opening_raises_the_front_edge_and_canonical_is_upright(specs):
    canonical = get_category("laptop").joints[0]
    for spec in specs:
        joint = spec.joints[0]
        assert np.allclose(np.abs(joint.axis), (1.0, 0.0, 0.0))  # hinge along x
        base_top = spec.parts[0].mesh.bounds[1, 1]
        closed = spec.parts[1].mesh.vertices
        opened = _lid_vertices(spec, math.radians(20))
        assert opened[:, 1].max() > closed[:, 1].max() + 0.03  # front edge went up
        upright = _lid_vertices(spec, canonical.native_canonical(joint.lower, joint.upper))
        extent = upright.max(axis=0) - upright.min(axis=0)
        assert extent[1] > 0.15 and extent[1] > 5 * extent[2]  # standing up, thin in z
        assert upright[:, 1].min() > base_top - 0.012  # above the base (a barrel may dip into its groove)
        assert upright[:, 2].mean() < spec.parts[0].mesh.bounds[0, 2] + 0.02  # at the back edge
