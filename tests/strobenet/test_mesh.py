import numpy as np
import trimesh
import yourdfpy

from datagen.frames import JointLabel
from strobenet.mesh import (
    occupancy_mesh,
    part_levels,
    repose_vertices,
    skin,
    split_parts,
    write_ply_points,
    write_urdf,
)


def sphere(q):
    return (np.linalg.norm(q - 0.5, axis=1) < 0.3).astype(np.float32)


def test_marching_cubes_gives_a_closed_outward_mesh_in_the_box():
    mesh = occupancy_mesh(sphere, ((0, 0, 0), (1, 1, 1)), 40)
    assert mesh.is_watertight
    assert abs(mesh.volume - 4 / 3 * np.pi * 0.3 ** 3) < 0.01  # positive: normals point out
    np.testing.assert_allclose(mesh.bounds, [[0.2] * 3, [0.8] * 3], atol=0.03)
    # touching the box still closes it; nothing inside gives an empty mesh
    assert occupancy_mesh(lambda q: np.ones(len(q)), ((0, 0, 0), (1, 1, 1)), 8).is_watertight
    assert len(occupancy_mesh(lambda q: np.zeros(len(q)), ((0, 0, 0), (1, 1, 1)), 8).faces) == 0


def test_each_part_meshes_at_its_own_level():
    """A sure block (0.6, part 1) and a doubtful plate on it (0.35, part 2): at 0.5 only the block
    has a surface; with the plate's part at 0.3 both do, and the block's surface moves by less than
    a cell (where a node outside it takes the plate's level, the crossing is interpolated anew)."""
    block, plate = ((0.2, 0.2, 0.2), (0.8, 0.5, 0.8)), ((0.2, 0.5, 0.2), (0.8, 0.56, 0.8))

    def inside(q, box):
        return np.all((q >= box[0]) & (q <= box[1]), axis=1)

    def field(q):
        return np.where(inside(q, block), 0.6, np.where(inside(q, plate), 0.35, 0.05)).astype(np.float32)

    cube = ((0, 0, 0), (1, 1, 1))
    points = np.array([[0.5, 0.3, 0.5], [0.5, 0.54, 0.5]])  # one canonical point per part
    one = occupancy_mesh(field, cube, 41, 0.5)
    per_part = occupancy_mesh(field, cube, 41, 0.5, part_levels(points, np.array([1, 2]), [0.5, 0.3]))
    assert one.bounds[1][1] < 0.52 and per_part.bounds[1][1] > 0.55  # the plate's top at y 0.56
    np.testing.assert_allclose(per_part.bounds[0], one.bounds[0], atol=1 / 40)
    # the same level for every part is the one-level surface
    same = occupancy_mesh(field, cube, 41, 0.5, part_levels(points, np.array([1, 2]), [0.5, 0.5]))
    np.testing.assert_allclose(np.sort(same.vertices, axis=0), np.sort(one.vertices, axis=0), atol=1e-5)


LID = JointLabel("lid", "revolute", np.array([0.5, 0.3, 0.2]), np.array([-1.0, 0.0, 0.0]), 0.0, 1, 2)


def two_boxes():
    base = trimesh.creation.box((0.6, 0.05, 0.5))
    base.apply_translation((0.5, 0.27, 0.45))
    lid = trimesh.creation.box((0.6, 0.5, 0.03))
    lid.apply_translation((0.5, 0.55, 0.21))
    return base, lid


def test_skinning_splitting_and_reposing_there_and_back():
    base, lid = two_boxes()
    mesh = trimesh.util.concatenate([base, lid])
    points = np.concatenate([base.sample(300, seed=0), base.vertices, lid.sample(300, seed=1), lid.vertices])
    parts = np.repeat([1, 2], 308)
    vertex_parts = skin(mesh.vertices, points, parts)
    np.testing.assert_array_equal(vertex_parts, np.repeat([1, 2], 8))
    pieces = split_parts(mesh, vertex_parts, 2)
    assert [len(p.faces) for p in pieces] == [12, 12]
    moved = repose_vertices(mesh.vertices, vertex_parts, [LID], [0.7], 2)
    np.testing.assert_array_equal(moved[:8], mesh.vertices[:8])  # the base stays
    assert np.abs(moved[8:] - mesh.vertices[8:]).max() > 0.1
    posed = [JointLabel("lid", "revolute", LID.pivot, LID.axis, 0.7, 1, 2)]
    from datagen.frames import canonicalize_points

    np.testing.assert_allclose(canonicalize_points(moved, vertex_parts, posed, 2), mesh.vertices, atol=1e-12)


def test_ply_and_urdf_export_load_and_the_urdf_moves(tmp_path):
    base, lid = two_boxes()
    write_ply_points(tmp_path / "p.ply", np.random.default_rng(0).random((10, 3)), np.array([1, 2] * 5))
    cloud = trimesh.load(tmp_path / "p.ply")
    assert len(cloud.vertices) == 10 and cloud.colors.shape[0] == 10
    path = write_urdf(tmp_path / "urdf", "thing", ["base", "lid"], [base, lid], [LID], [(-1.0, 1.0)])
    robot = yourdfpy.URDF.load(str(path))
    assert robot.joint_names == ["lid"]
    rest = robot.scene.to_mesh().bounds
    np.testing.assert_allclose(rest, trimesh.util.concatenate([base, lid]).bounds, atol=1e-6)
    robot.update_cfg({"lid": 0.8})
    posed = robot.get_transform("lid", "base")
    expected = repose_vertices(lid.vertices, np.full(8, 2), [LID], [0.8], 2)
    moved = trimesh.transform_points(lid.vertices - LID.pivot, posed)
    np.testing.assert_allclose(moved, expected, atol=1e-6)
    np.testing.assert_allclose(robot.joint_map["lid"].limit.upper, 1.0)
