"""Eyeglasses generator specifics (the contract shared by all generators is in test_generators.py)."""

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
FOLDED = math.pi / 2


@pytest.fixture(scope="module")
def specs():
    return [build_instance("eyeglasses", i, seed=0) for i in INDICES]


def _motion(spec, index, value):
    """(4, 4) motion of temple ``index`` (0 = left, 1 = right) at ``value`` radians."""
    joint = spec.joints[index]
    return joint_motion(joint.type, np.asarray(joint.origin), np.asarray(joint.axis), value)


def _posed_solids(spec, left, right):
    solids = [from_trimesh(p.mesh) for p in spec.parts]
    return [solids[0], solids[1].transform(_motion(spec, 0, left)[:3, :]),
            solids[2].transform(_motion(spec, 1, right)[:3, :])]


def _largest_overlap(spec, left, right):
    frame, lt, rt = _posed_solids(spec, left, right)
    return max((frame ^ lt).volume(), (frame ^ rt).volume(), (lt ^ rt).volume())


def _temple_vertices(spec, index, value):
    return transform_points(_motion(spec, index, value), spec.parts[1 + index].mesh.vertices)


def test_same_seed_writes_identical_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_asset(build_instance("eyeglasses", 3, seed=0), a)
    write_asset(build_instance("eyeglasses", 3, seed=0), b)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) == 5  # urdf, json, three meshes
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def test_indices_give_different_glasses(specs):
    sizes = np.array([[*s.parts[0].mesh.extents, s.parts[0].mesh.volume] for s in specs])
    for i in range(len(specs)):
        for j in range(i + 1, len(specs)):
            assert np.abs(sizes[i] - sizes[j]).max() > 1e-5, f"instances {i} and {j} look alike"


def test_styles_vary():
    params = [build_instance("eyeglasses", i, seed=0).params for i in range(40)]
    assert {p["material"] for p in params} == {"metal", "acetate"}
    assert {p["lens_shape"] for p in params} == {"round", "oval", "rect"}


def test_parts_are_single_watertight_meshes(specs):
    category = get_category("eyeglasses")
    for spec in specs:
        assert tuple(p.name for p in spec.parts) == category.parts
        assert tuple(j.name for j in spec.joints) == category.joint_names
        for part in spec.parts:
            assert part.mesh.is_watertight, f"{spec.name}: {part.name}"
            assert part.mesh.body_count == 1, f"{spec.name}: {part.name} has loose pieces"
            assert len(part.mesh.faces) < 20000


def test_sizes_are_those_of_real_glasses(specs):
    for spec in specs:
        frame, left, right = (p.mesh for p in spec.parts)
        assert 0.12 <= frame.extents[0] <= 0.15
        assert 0.02 <= frame.extents[1] <= 0.07
        for temple in (left, right):
            assert 0.11 <= temple.extents[2] <= 0.155  # run of an open temple along z
        assert 0.12 <= spec.params["temple_length"] <= 0.15
        assert np.allclose(left.extents, right.extents, atol=1e-6)  # mirror images


def test_rests_on_the_floor_centred(specs):
    for spec in specs:
        bounds = np.vstack([p.mesh.bounds for p in spec.parts])
        low, high = bounds.min(axis=0), bounds.max(axis=0)
        assert low[1] == pytest.approx(0.0, abs=1e-9)
        assert (low[0] + high[0]) / 2 == pytest.approx(0.0, abs=1e-9)
        assert (low[2] + high[2]) / 2 == pytest.approx(0.0, abs=1e-9)


def test_temple_limits_contain_the_manifest_range(specs):
    category = get_category("eyeglasses")
    for spec in specs:
        for joint, manifest in zip(spec.joints, category.joints, strict=True):
            low, high = manifest.native_range(joint.lower, joint.upper)
            assert joint.lower == 0.0
            assert joint.lower <= low and high <= joint.upper < 1.7


@pytest.mark.parametrize("left, right", [(0, 0), (FOLDED, 0), (0, FOLDED), (FOLDED, FOLDED)])
def test_parts_do_not_intersect_at_the_range_ends(specs, left, right):
    for spec in specs:
        assert _largest_overlap(spec, left, right) < DISJOINT_VOLUME, spec.name


def test_parts_do_not_intersect_folding_one_temple_or_left_first(specs):
    # Guaranteed poses: one temple open and the other anywhere, or the left one folded
    # flat and the right one anywhere (both part-way folded may collide, as real ones do).
    for spec in specs[:4]:
        for value in np.linspace(0.0, FOLDED, 4):
            for left, right in ((value, 0.0), (0.0, value), (FOLDED, value)):
                assert _largest_overlap(spec, left, right) < DISJOINT_VOLUME, (spec.name, left, right)
        for index in (0, 1):  # alone, up to its limit, a temple clears the frame
            frame, temple = _posed_solids(spec, 0, 0)[0], from_trimesh(spec.parts[1 + index].mesh)
            limit = spec.joints[index].upper
            assert (frame ^ temple.transform(_motion(spec, index, limit)[:3, :])).volume() < DISJOINT_VOLUME


def test_open_temples_run_back_and_fold_inwards_behind_the_lenses(specs):
    for spec in specs:
        frame = spec.parts[0].mesh
        for index, side in ((0, -1), (1, 1)):
            open_ = _temple_vertices(spec, index, 0.0)
            extent = open_.max(axis=0) - open_.min(axis=0)
            assert extent[2] > 5 * extent[0]  # along z
            assert open_[:, 2].max() < frame.bounds[0, 2]  # behind the frame, towards -z
            assert np.sign(open_[:, 0].mean()) == side  # left temple at -x, right at +x
            part_way = _temple_vertices(spec, index, math.radians(30))
            assert side * (part_way[:, 0].mean() - open_[:, 0].mean()) < -0.02  # positive folds inwards
            folded = _temple_vertices(spec, index, FOLDED)
            extent = folded.max(axis=0) - folded.min(axis=0)
            assert extent[0] > 5 * extent[2]  # roughly parallel to x
            assert folded[:, 2].max() < frame.bounds[0, 2]  # behind the lenses
