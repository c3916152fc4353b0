"""Tests for datagen/urdf.py: every URDF and mesh is written into tmp_path by the test itself."""

from __future__ import annotations

import io
import json
import math
import time

import collada
import numpy as np
import pytest
import trimesh
import yourdfpy
from scipy.spatial import cKDTree

from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec, write_asset
from datagen.urdf import AssetError, load_articulated

#: Float64 round trips through our transforms and yourdfpy's agree far below this (metres).
ORACLE_TOL = 1e-6
#: A billion-laughs bomb stopped before expansion returns long before this (seconds).
BOMB_SECONDS = 2.0


# --------------------------------------------------------------------------- URDF builders
def origin(xyz=(0, 0, 0), rpy=(0, 0, 0)) -> str:
    return f'<origin xyz="{" ".join(map(str, xyz))}" rpy="{" ".join(map(str, rpy))}"/>'


def visual(geometry: str, xyz=(0, 0, 0), rpy=(0, 0, 0)) -> str:
    return f"<visual>{origin(xyz, rpy)}<geometry>{geometry}</geometry></visual>"


def mesh(filename: str, scale=None) -> str:
    scale_attr = "" if scale is None else f' scale="{" ".join(map(str, scale))}"'
    return f'<mesh filename="{filename}"{scale_attr}/>'


def link(name: str, *visuals: str) -> str:
    return f'<link name="{name}">{"".join(visuals)}</link>'


def joint(
    name,
    kind,
    parent,
    child,
    xyz=(0, 0, 0),
    rpy=(0, 0, 0),
    axis=(0, 0, 1),
    limit=(-1.0, 1.0),
    extra="",
) -> str:
    limit_xml = (
        ""
        if limit is None
        else f'<limit lower="{limit[0]}" upper="{limit[1]}" effort="1" velocity="1"/>'
    )
    axis_xml = "" if axis is None else f'<axis xyz="{" ".join(map(str, axis))}"/>'
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f"{origin(xyz, rpy)}{axis_xml}{limit_xml}{extra}</joint>"
    )


def robot(*elements: str, name: str = "thing") -> str:
    return (
        '<?xml version="1.0"?>\n<robot name="'
        + name
        + '">\n'
        + "\n".join(elements)
        + "\n</robot>\n"
    )


def write_urdf(folder, text: str, name: str = "robot.urdf"):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def box_mesh(extents=(0.1, 0.2, 0.3), center=(0, 0, 0)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents).apply_translation(center)


def write_mesh(path, mesh_: trimesh.Trimesh):
    """Write ``mesh_`` as OBJ or STL by suffix (trimesh exporters)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(
        mesh_.export(file_type=path.suffix[1:])
        if path.suffix != ".obj"
        else trimesh.exchange.obj.export_obj(mesh_, include_normals=False).encode()
    )
    return path


def write_dae(path, mesh_: trimesh.Trimesh, translations):
    """A COLLADA file (pycollada) instancing ``mesh_`` once per translation in ``translations``."""
    document = collada.Collada()
    effect = collada.material.Effect("effect0", [], "phong", diffuse=(0.7, 0.7, 0.7))
    material = collada.material.Material("material0", "grey", effect)
    document.effects.append(effect)
    document.materials.append(material)
    source = collada.source.FloatSource("verts-array", mesh_.vertices.ravel(), ("X", "Y", "Z"))
    geometry = collada.geometry.Geometry(document, "geometry0", "shape", [source])
    inputs = collada.source.InputList()
    inputs.addInput(0, "VERTEX", "#verts-array")
    geometry.primitives.append(
        geometry.createTriangleSet(mesh_.faces.ravel(), inputs, "materialref")
    )
    document.geometries.append(geometry)
    nodes = []
    for i, offset in enumerate(translations):
        child = collada.scene.GeometryNode(
            geometry, [collada.scene.MaterialNode("materialref", material, [])]
        )
        nodes.append(
            collada.scene.Node(f"node{i}", [child], [collada.scene.TranslateTransform(*offset)])
        )
    scene = collada.scene.Scene("scene", nodes)
    document.scenes.append(scene)
    document.scene = scene
    buffer = io.BytesIO()
    document.write(buffer)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(buffer.getvalue())
    return path


def assert_same_points(actual, expected, tol=ORACLE_TOL):
    """Two point sets coincide: every point of each has a partner in the other within ``tol``."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert len(actual) and len(expected)
    assert cKDTree(expected).query(actual)[0].max() < tol
    assert cKDTree(actual).query(expected)[0].max() < tol


def box_bounds(extents, center=(0, 0, 0)):
    half = np.asarray(extents) / 2
    return np.array([np.asarray(center) - half, np.asarray(center) + half])


# --------------------------------------------------------------------------- procedural assets
def laptop_spec() -> AssetSpec:
    base = PartSpec("base", box_mesh((0.3, 0.02, 0.2)))
    lid = PartSpec("lid", box_mesh((0.3, 0.2, 0.01), (0, 0.11, -0.095)))
    hinge = JointSpec("hinge", "revolute", "base", "lid", (0, 0.01, -0.1), (1, 0, 0), 0.0, 2.5)
    return AssetSpec("laptop_0001", "laptop", [base, lid], [hinge], params={"width": 0.3})


def test_procedural_asset_loads_with_its_mapping(tmp_path):
    spec = laptop_spec()
    urdf = write_asset(spec, tmp_path / "asset")

    obj = load_articulated(tmp_path / "asset")

    assert obj.name == "laptop_0001"
    assert obj.part_names == ("base", "lid")
    assert obj.joint_names == ("hinge",)
    hinge = obj.joints[0]
    assert (hinge.type, hinge.parent, hinge.child, hinge.source) == ("revolute", 1, 2, "hinge")
    np.testing.assert_allclose(hinge.origin, (0, 0.01, -0.1), atol=1e-12)
    np.testing.assert_allclose(hinge.axis, (1, 0, 0), atol=1e-12)
    assert (hinge.lower, hinge.upper) == (0.0, 2.5)
    for part, part_spec in zip(obj.parts, spec.parts, strict=True):
        assert_same_points(part.mesh.vertices, part_spec.mesh.vertices)
        assert part.mesh.is_watertight
    assert obj.source == urdf
    assert obj.metadata["urdf"] == str(urdf)
    assert obj.metadata["category"] == "laptop"
    assert obj.metadata["params"] == {"width": 0.3}
    assert "meta" not in obj.metadata


# --------------------------------------------------------------------------- PartNet-Mobility layout
def test_partnet_mobility_folder(tmp_path):
    folder = tmp_path / "7128"
    write_mesh(folder / "textured_objs/original-1.obj", box_mesh((0.4, 0.4, 0.1)))
    write_mesh(folder / "textured_objs/original-2.obj", box_mesh((0.1, 0.1, 0.3), (0, 0, 0.2)))
    write_mesh(folder / "textured_objs/original-3.obj", box_mesh((0.4, 0.02, 0.3), (0, 0.2, 0.15)))
    (folder / "meta.json").write_text(json.dumps({"model_cat": "Oven", "anno_id": "7128"}))
    write_urdf(
        folder,
        robot(
            link("base"),
            link(
                "link_0",
                visual(mesh("textured_objs/original-1.obj")),
                visual(mesh("textured_objs/original-2.obj")),
            ),
            link("link_1", visual(mesh("textured_objs/original-3.obj"), xyz=(0, -0.2, 0))),
            joint("joint_0", "fixed", "base", "link_0", limit=None),
            joint(
                "joint_1",
                "revolute",
                "link_0",
                "link_1",
                xyz=(0, 0.2, 0),
                axis=(1, 0, 0),
                limit=(0.0, 1.57),
            ),
            name="mobility",
        ),
        name="mobility.urdf",
    )
    (folder / "other.urdf").write_text("<robot/>")  # ignored: mobility.urdf wins

    obj = load_articulated(folder)

    assert obj.name == "mobility"
    assert obj.part_names == ("base", "link_1")
    assert obj.parts[0].links == ("base", "link_0")
    assert obj.joint_names == ("joint_1",)
    assert obj.metadata["meta"] == {"model_cat": "Oven", "anno_id": "7128"}
    assert obj.metadata["category"] is None
    expected_base = np.vstack(
        [box_mesh((0.4, 0.4, 0.1)).vertices, box_mesh((0.1, 0.1, 0.3), (0, 0, 0.2)).vertices]
    )
    assert_same_points(obj.parts[0].mesh.vertices, expected_base)
    assert_same_points(
        obj.parts[1].mesh.vertices, box_mesh((0.4, 0.02, 0.3), (0, 0.2, 0.15)).vertices
    )
    np.testing.assert_allclose(obj.joints[0].origin, (0, 0.2, 0), atol=1e-12)


def test_folder_with_one_urdf_and_folder_errors(tmp_path):
    write_mesh(tmp_path / "a/m.obj", box_mesh())
    write_urdf(tmp_path / "a", robot(link("only", visual(mesh("m.obj")))), name="whatever.urdf")
    obj = load_articulated(tmp_path / "a")
    assert obj.part_names == ("base",) and obj.joints == ()

    write_urdf(tmp_path / "a", robot(link("only")), name="second.urdf")
    with pytest.raises(AssetError, match=r"found 2: \['second.urdf', 'whatever.urdf'\]"):
        load_articulated(tmp_path / "a")
    (tmp_path / "empty").mkdir()
    with pytest.raises(AssetError, match="found none"):
        load_articulated(tmp_path / "empty")
    with pytest.raises(AssetError, match="no such file or folder"):
        load_articulated(tmp_path / "missing")


# --------------------------------------------------------------------------- meshes and primitives
def test_obj_stl_dae_ply_meshes_with_scale(tmp_path):
    write_mesh(tmp_path / "meshes/d.ply", box_mesh((1, 1, 1)))
    write_mesh(tmp_path / "meshes/a.obj", box_mesh((1, 1, 1)))
    write_mesh(tmp_path / "meshes/b.stl", box_mesh((1, 1, 1)))
    write_dae(tmp_path / "meshes/c.dae", box_mesh((1, 1, 1)), [(0, 0, 0), (3, 0, 0)])
    urdf = write_urdf(
        tmp_path,
        robot(
            link("base", visual(mesh("meshes/a.obj", scale=(0.1, 0.2, 0.3)))),
            link("stl", visual(mesh("meshes/b.stl", scale=(2, 2, 2)), xyz=(0, 0, 5))),
            link("dae", visual(mesh("meshes/c.dae", scale=(0.5,)))),
            joint("j_stl", "fixed", "base", "stl", limit=None),
            joint("j_dae", "fixed", "base", "dae", xyz=(0, 10, 0), limit=None),
            link("ply", visual(mesh("meshes/d.ply", scale=(1, 1, 0.5)))),
            joint("j_ply", "fixed", "base", "ply", xyz=(0, -10, 0), limit=None),
        ),
    )

    obj = load_articulated(urdf)

    assert obj.part_names == ("base",)
    vertices = obj.parts[0].mesh.vertices
    at = {
        "a": vertices[np.abs(vertices[:, 2]) < 0.2],
        "b": vertices[vertices[:, 2] > 3],
        "c": vertices[vertices[:, 1] > 5],
        "d": vertices[vertices[:, 1] < -5],
    }
    np.testing.assert_allclose(
        [at["a"].min(0), at["a"].max(0)], box_bounds((0.1, 0.2, 0.3)), atol=1e-9
    )
    np.testing.assert_allclose(
        [at["b"].min(0), at["b"].max(0)], box_bounds((2, 2, 2), (0, 0, 5)), atol=1e-9
    )
    # two DAE scene nodes (translated by 3 before the 0.5 scale) merged into one link mesh
    np.testing.assert_allclose(
        [at["c"].min(0), at["c"].max(0)], [[-0.25, 9.75, -0.25], [1.75, 10.25, 0.25]], atol=1e-6
    )
    assert len(at["c"]) == 16
    np.testing.assert_allclose(
        [at["d"].min(0), at["d"].max(0)], box_bounds((1, 1, 0.5), (0, -10, 0)), atol=1e-9
    )


def test_primitives_and_visual_origins(tmp_path):
    urdf = write_urdf(
        tmp_path,
        robot(
            link(
                "base",
                visual('<box size="0.1 0.2 0.3"/>', xyz=(1, 0, 0)),
                # URDF cylinders run along local z; roll by 90 degrees lays it along -y
                visual(
                    '<cylinder radius="0.05" length="0.4"/>', xyz=(0, 1, 0), rpy=(math.pi / 2, 0, 0)
                ),
                visual('<sphere radius="0.25"/>', xyz=(0, 0, 1)),
            ),
        ),
    )

    mesh_ = load_articulated(urdf).parts[0].mesh

    groups = {
        "box": mesh_.vertices[mesh_.vertices[:, 0] > 0.5],
        "cylinder": mesh_.vertices[mesh_.vertices[:, 1] > 0.5],
        "sphere": mesh_.vertices[mesh_.vertices[:, 2] > 0.5],
    }
    np.testing.assert_allclose(
        [groups["box"].min(0), groups["box"].max(0)],
        box_bounds((0.1, 0.2, 0.3), (1, 0, 0)),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        [groups["cylinder"].min(0), groups["cylinder"].max(0)],
        box_bounds((0.1, 0.4, 0.1), (0, 1, 0)),
        atol=1e-9,
    )
    radii = np.linalg.norm(groups["sphere"] - (0, 0, 1), axis=1)
    np.testing.assert_allclose(radii, 0.25, atol=1e-9)
    assert mesh_.is_watertight


@pytest.mark.parametrize("layout", ["beside", "parent"])
def test_package_paths(tmp_path, layout):
    """package://NAME/rest looks in the URDF's folder, then in its parent (ROS pkg/urdf + pkg/meshes)."""
    urdf_folder = tmp_path / "pkg" if layout == "beside" else tmp_path / "pkg" / "urdf"
    mesh_folder = tmp_path / "pkg"
    write_mesh(mesh_folder / "meshes/part.stl", box_mesh((0.1, 0.1, 0.1)))
    urdf = write_urdf(
        urdf_folder, robot(link("base", visual(mesh("package://pkg/meshes/part.stl"))))
    )
    np.testing.assert_allclose(
        load_articulated(urdf).parts[0].mesh.bounds, box_bounds((0.1, 0.1, 0.1))
    )


def test_negative_scale_keeps_normals_outward_and_file_urls(tmp_path):
    write_mesh(tmp_path / "m.obj", box_mesh((1, 2, 3), (1, 0, 0)))
    urdf = write_urdf(
        tmp_path,
        robot(link("base", visual(mesh(f"file://{tmp_path}/m.obj", scale=(-1, 1, 1))))),
    )
    mirrored = load_articulated(urdf).parts[0].mesh
    np.testing.assert_allclose(mirrored.bounds, box_bounds((1, 2, 3), (-1, 0, 0)))
    assert mirrored.volume == pytest.approx(6.0)


def test_link_without_visuals_contributes_nothing(tmp_path):
    urdf = write_urdf(
        tmp_path,
        robot(
            link(
                "base",
                visual('<box size="1 1 1"/>'),
                '<collision><geometry><box size="9 9 9"/></geometry></collision>',
            ),
            link("empty", '<collision><geometry><box size="9 9 9"/></geometry></collision>'),
            joint("j", "prismatic", "base", "empty", limit=(0, 1)),
        ),
    )
    obj = load_articulated(urdf)
    np.testing.assert_allclose(obj.parts[0].mesh.extents, (1, 1, 1))
    assert len(obj.parts[1].mesh.faces) == 0


# --------------------------------------------------------------------------- joints and frames
def test_joint_types(tmp_path):
    urdf = write_urdf(
        tmp_path,
        robot(
            link("base", visual('<box size="0.1 0.1 0.1"/>')),
            link("bracket", visual('<box size="0.1 0.1 0.1"/>', xyz=(0.5, 0, 0))),
            link("wheel", visual('<sphere radius="0.05"/>')),
            link("slider", visual('<box size="0.1 0.1 0.1"/>')),
            link("flap", visual('<box size="0.1 0.1 0.1"/>')),
            joint("weld", "fixed", "base", "bracket", limit=None, axis=(0, 0, 0)),
            joint(
                "spin",
                "continuous",
                "bracket",
                "wheel",
                xyz=(0.5, 0, 0.2),
                axis=(0, 2, 0),
                limit=None,
            ),
            joint(
                "slide",
                "prismatic",
                "base",
                "slider",
                xyz=(0, 0.3, 0),
                axis=(0, 0, 1),
                limit=(0, 0.2),
            ),
            joint(
                "swing",
                "revolute",
                "slider",
                "flap",
                xyz=(0, 0, 0.1),
                axis=(1, 0, 0),
                limit=(-1, 1),
            ),
            # top-level elements that are not links or joints are ignored
            '<transmission name="t"><joint name="ghost"/><actuator name="m"/></transmission>',
            '<gazebo reference="base"><material>Gazebo/Grey</material></gazebo>',
            '<material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>',
        ),
    )

    obj = load_articulated(urdf)

    assert obj.part_names == ("base", "wheel", "slider", "flap")
    assert obj.parts[0].links == ("base", "bracket")
    spin, slide, swing = obj.joints
    assert (spin.type, spin.lower, spin.upper) == ("revolute", -math.inf, math.inf)
    np.testing.assert_allclose(spin.axis, (0, 1, 0))
    np.testing.assert_allclose(spin.origin, (0.5, 0, 0.2))
    assert (slide.type, slide.lower, slide.upper) == ("prismatic", 0.0, 0.2)
    assert (swing.parent, swing.child) == (3, 4)
    np.testing.assert_allclose(swing.origin, (0, 0.3, 0.1))
    moved = obj.part_transforms({"slide": 0.2})
    np.testing.assert_allclose(moved[2][:3, 3], (0, 0, 0.2), atol=1e-12)
    np.testing.assert_allclose(moved[3][:3, 3], (0, 0, 0.2), atol=1e-12)
    flap = obj.part_transforms({"swing": math.pi / 2})[3]  # about x through (0, 0.3, 0.1)
    np.testing.assert_allclose(
        trimesh.transform_points([[0, 0.3, 0.2]], flap), [[0, 0.2, 0.1]], atol=1e-12
    )


def test_joints_in_topological_order_with_document_ties(tmp_path):
    """Parents first; among joints whose parent is placed, the earliest in the document goes next."""
    urdf = write_urdf(
        tmp_path,
        robot(
            *(link(n) for n in ("root", "a", "b", "c", "d")),
            joint("to_c", "revolute", "a", "c"),
            joint("to_b", "revolute", "root", "b"),
            joint("to_a", "revolute", "root", "a"),
            joint("to_d", "revolute", "b", "d"),
        ),
    )
    obj = load_articulated(urdf)
    assert obj.joint_names == ("to_b", "to_a", "to_c", "to_d")
    assert [(j.parent, j.child) for j in obj.joints] == [(1, 2), (1, 3), (3, 4), (2, 5)]


def chain_urdf(tmp_path):
    """A chain base -> l1 -> l2 -> l3 (+ a fixed tip) with off-axis origins, rpy everywhere."""
    meshes = {
        name: box_mesh((0.05 + 0.01 * i, 0.1, 0.02), (0.02 * i, 0.03, -0.01))
        for i, name in enumerate(("base", "l1", "l2", "l3", "tip"))
    }
    for name, m in meshes.items():
        write_mesh(tmp_path / f"meshes/{name}.obj", m)
    text = robot(
        link("base", visual(mesh("meshes/base.obj"), xyz=(0.01, 0.02, 0.03), rpy=(0.1, 0.2, 0.3))),
        link(
            "l1",
            visual(
                mesh("meshes/l1.obj", scale=(1.5, 0.5, 2.0)), xyz=(0.1, 0, 0), rpy=(0.5, -0.4, 1.1)
            ),
        ),
        link("l2", visual(mesh("meshes/l2.obj"), rpy=(-1.2, 0.7, 0.2))),
        link("l3", visual(mesh("meshes/l3.obj"), xyz=(0, -0.05, 0.02), rpy=(0.3, 0.3, -2.0))),
        link("tip", visual(mesh("meshes/tip.obj"), xyz=(0.02, 0, 0))),
        joint(
            "j1",
            "revolute",
            "base",
            "l1",
            xyz=(0.1, 0.2, 0.3),
            rpy=(0.4, -0.3, 0.9),
            axis=(0, 0.6, 0.8),
            limit=(-2, 2),
        ),
        joint(
            "j2",
            "prismatic",
            "l1",
            "l2",
            xyz=(-0.2, 0.05, 0.1),
            rpy=(1.0, 0.2, -0.5),
            axis=(0.8, 0, 0.6),
            limit=(-0.3, 0.3),
        ),
        joint(
            "j3",
            "continuous",
            "l2",
            "l3",
            xyz=(0.0, 0.3, -0.1),
            rpy=(-0.7, 1.3, 0.25),
            axis=(1, 1, 1),
            limit=None,
        ),
        joint(
            "j_tip", "fixed", "l3", "tip", xyz=(0.05, 0.05, 0.0), rpy=(0.0, 0.5, 0.5), limit=None
        ),
    )
    return write_urdf(tmp_path, text), meshes


def oracle_posed_vertices(urdf_path, meshes, q: dict) -> dict[str, np.ndarray]:
    """Every link's visual vertices posed at ``q`` by yourdfpy, in its base link frame."""
    model = yourdfpy.URDF.load(str(urdf_path), build_scene_graph=True, load_meshes=False)
    model.update_cfg(q)
    posed = {}
    for name, link_ in model.link_map.items():
        geometry = link_.visuals[0].geometry.mesh
        scale = np.ones(3) if geometry.scale is None else np.broadcast_to(geometry.scale, 3)
        local = trimesh.transform_points(meshes[name].vertices * scale, link_.visuals[0].origin)
        posed[name] = trimesh.transform_points(local, model.get_transform(name, model.base_link))
    return posed


def test_chain_matches_yourdfpy(tmp_path):
    urdf, meshes = chain_urdf(tmp_path)
    obj = load_articulated(urdf)
    assert obj.joint_names == ("j1", "j2", "j3")
    assert [p.links for p in obj.parts] == [("base",), ("l1",), ("l2",), ("l3", "tip")]

    rng = np.random.default_rng(7)
    for _ in range(5):
        q = {"j1": rng.uniform(-2, 2), "j2": rng.uniform(-0.3, 0.3), "j3": rng.uniform(-6, 6)}
        oracle = oracle_posed_vertices(urdf, meshes, q)
        for part, transform in zip(obj.parts, obj.part_transforms(q), strict=True):
            ours = trimesh.transform_points(part.mesh.vertices, transform)
            assert_same_points(ours, np.vstack([oracle[name] for name in part.links]))


def test_mapping_from_dict_and_file_with_frozen_joint(tmp_path):
    """Unmapped movable joints freeze at 0 clipped into their limits; their links join the parent part."""
    urdf, meshes = chain_urdf(tmp_path)
    text = urdf.read_text().replace('lower="-0.3" upper="0.3"', 'lower="0.1" upper="0.3"')
    urdf.write_text(text)  # j2's zero value clips to 0.1
    mapping = {
        "category": "arm",
        "parts": {"body": ["base"], "upper": ["l1"], "hand": ["l3"]},
        "joints": {"shoulder": "j1", "wrist": "j3"},
    }
    (tmp_path / "arm_mapping.json").write_text(json.dumps(mapping))

    for source in (mapping, tmp_path / "arm_mapping.json", str(tmp_path / "arm_mapping.json")):
        obj = load_articulated(urdf, mapping=source)
        assert obj.part_names == ("body", "upper", "hand")
        assert [p.links for p in obj.parts] == [("base",), ("l1", "l2"), ("l3", "tip")]
        assert obj.joint_names == ("shoulder", "wrist")
        assert [j.source for j in obj.joints] == ["j1", "j3"]
        assert obj.metadata["category"] == "arm"

    rng = np.random.default_rng(3)
    for _ in range(3):
        q1, q3 = rng.uniform(-2, 2), rng.uniform(-6, 6)
        oracle = oracle_posed_vertices(urdf, meshes, {"j1": q1, "j2": 0.1, "j3": q3})
        for part, transform in zip(obj.parts, obj.part_transforms([q1, q3]), strict=True):
            ours = trimesh.transform_points(part.mesh.vertices, transform)
            assert_same_points(ours, np.vstack([oracle[name] for name in part.links]))


def test_explicit_mapping_overrides_json_beside_urdf(tmp_path):
    write_asset(laptop_spec(), tmp_path)
    obj = load_articulated(
        tmp_path / "laptop_0001.urdf",
        mapping={"parts": {"all": ["base"], "screen": ["lid"]}, "joints": {"open": "hinge"}},
    )
    assert obj.part_names == ("all", "screen") and obj.joint_names == ("open",)
    assert obj.metadata["category"] is None and obj.metadata["mapping"].startswith("mapping dict for ")


def test_json_beside_urdf_without_mapping_keys_is_ignored(tmp_path):
    write_urdf(tmp_path, robot(link("a"), link("b"), joint("j", "revolute", "a", "b")))
    (tmp_path / "robot.json").write_text(json.dumps({"notes": "not a mapping"}))
    assert load_articulated(tmp_path).part_names == ("base", "b")


# --------------------------------------------------------------------------- bad input
GOOD_LINKS = (link("a", visual('<box size="1 1 1"/>')), link("b", visual('<box size="1 1 1"/>')))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "<robot name='x'><link name='a'></robot>",
            r"robot\.urdf:1: malformed XML: Opening and ending tag",
        ),
        ("<robot name='x'/>", "expected at least one <link>"),
        ("<robt name='x'><link name='a'/></robt>", "expected a <robot> root element, got <robt>"),
        ("<robot><link name='a'/></robot>", r"robot\.urdf:1: <robot>: needs name=, got none"),
        (robot(link("")), r"<link name=\"\">: needs name=, got none"),
        (robot(link("a"), link("a")), r'<link name="a">: duplicate link name'),
        (
            robot(*GOOD_LINKS, joint("j", "floating", "a", "b")),
            r'unsupported joint type "floating"',
        ),
        (robot(*GOOD_LINKS, joint("j", "planar", "a", "b")), r'unsupported joint type "planar"'),
        (robot(*GOOD_LINKS, joint("j", "hinge", "a", "b")), r'unsupported joint type "hinge"'),
        (
            robot(*GOOD_LINKS, joint("lid", "revolute", "a", "b", limit=None)),
            r'robot\.urdf:5: <joint name="lid">: revolute joint needs <limit lower= upper=>, got none$',
        ),
        (
            robot(
                *GOOD_LINKS,
                joint(
                    "j",
                    "prismatic",
                    "a",
                    "b",
                    limit=None,
                    extra='<limit upper="1" effort="1" velocity="1"/>',
                ),
            ),
            r'prismatic joint needs <limit lower= upper=>, got <limit upper="1"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", xyz=("nan", 0, 0))),
            r'<joint name="j"> <origin>: expected finite numbers in xyz=, got "nan 0 0"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", rpy=(0, "inf", 0))),
            r'<origin>: expected finite numbers in rpy=, got "0 inf 0"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", axis=(0, "nan", 1))),
            r'<axis>: expected finite numbers in xyz=, got "0 nan 1"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", limit=(0, "inf"))),
            r'<limit>: expected finite numbers in upper=, got "inf"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "prismatic", "a", "b", limit=("-nan", 1))),
            r'<limit>: expected finite numbers in lower=, got "-nan"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", limit=(1, -1))),
            "expected lower <= upper",
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", axis=(0, 0, 0))),
            r'<axis>: expected a nonzero axis, got xyz="0 0 0"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", axis=(1, 0))),
            r'expected 3 numbers in xyz=, got "1 0"',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "b", extra='<mimic joint="k"/>')),
            "mimic joints are not supported",
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "nope")),
            r'child link "nope" is not defined',
        ),
        (
            robot(*GOOD_LINKS, joint("j", "revolute", "a", "a")),
            "parent and child are the same link",
        ),
        (
            robot(*GOOD_LINKS, link("c")),
            r"expected exactly one root link .*got 3: \['a', 'b', 'c'\]",
        ),
        (
            robot(
                *GOOD_LINKS,
                link("c"),
                joint("j1", "revolute", "a", "c"),
                joint("j2", "revolute", "b", "c"),
            ),
            r'link "c" already has parent joint "j1" \(line 6\); kinematic loops are not supported',
        ),
        (
            robot(
                *GOOD_LINKS, joint("j1", "revolute", "a", "b"), joint("j2", "revolute", "b", "a")
            ),
            r"expected exactly one root link .*got none \(every link has a parent: kinematic loop\)",
        ),
        (
            robot(
                *GOOD_LINKS,
                link("c"),
                joint("j1", "revolute", "b", "c"),
                joint("j2", "fixed", "c", "b"),
            ),
            r"links \['b', 'c'\] are not connected to root link \"a\" \(kinematic loop\)",
        ),
        (
            robot(link("a", "<visual/>")),
            r'<link name="a"> <visual>: expected a <geometry>.*got no <geometry>',
        ),
        (
            robot(link("a", visual('<capsule radius="1" length="1"/>'))),
            "unsupported geometry <capsule>",
        ),
        (
            robot(link("a", visual('<box size="1 -1 1"/>'))),
            r'<box>: expected positive size=, got "1 -1 1"',
        ),
        (
            robot(link("a", visual('<box size="1 nan 1"/>'))),
            r"<box>: expected finite numbers in size=",
        ),
        (robot(link("a", visual("<sphere/>"))), r"<sphere>: needs radius=, got none"),
        (
            robot(link("a", visual(mesh("m.obj", scale=(1, "inf", 1))))),
            r"expected finite numbers in scale=",
        ),
        (
            robot(link("a", visual(mesh("m.obj", scale=(1, 0, 1))))),
            r'expected scale= factors of magnitude within \[1e-06, 1e\+06\], got "1 0 1"',
        ),
        (robot(link("a", visual("<mesh/>"))), "<mesh>: needs filename=, got none"),
        (
            robot(link("a", visual(mesh("http://example.com/m.obj")))),
            "expected a relative, file:// or package://",
        ),
        (
            robot(link("a", visual(mesh("package://pkg")))),
            r'expected filename="package://NAME/path"',
        ),
        (robot(link("a", visual(mesh("m.glb")))), r'unsupported mesh format "\.glb"'),
    ],
)
def test_bad_urdf(tmp_path, text, match):
    write_mesh(tmp_path / "m.obj", box_mesh())
    (tmp_path / "m.glb").write_bytes(b"glTF")
    urdf = write_urdf(tmp_path, text)
    with pytest.raises(AssetError, match=match) as info:
        load_articulated(urdf)
    assert "\n" not in str(info.value)
    assert str(urdf) in str(info.value)


def test_missing_mesh_names_file_and_link(tmp_path):
    urdf = write_urdf(tmp_path, robot(link("lid", visual(mesh("meshes/gone.obj")))))
    with pytest.raises(
        AssetError,
        match=r'robot\.urdf:3: <link name="lid"> <visual> <mesh>: mesh file '
        r'"meshes/gone.obj" not found \(looked for .*meshes/gone\.obj\)',
    ):
        load_articulated(urdf)


@pytest.mark.parametrize(
    ("filename", "make"),
    [
        ("../../etc/passwd", None),
        ("/etc/passwd", None),
        ("package://pkg/../../etc/passwd", None),
        ("file:///etc/passwd", None),
        ("meshes/out.obj", "symlink"),
    ],
)
def test_mesh_path_escaping_the_asset_folder(tmp_path, filename, make):
    folder = tmp_path / "asset"
    if make == "symlink":
        write_mesh(tmp_path / "outside.obj", box_mesh())
        (folder / "meshes").mkdir(parents=True)
        (folder / "meshes/out.obj").symlink_to(tmp_path / "outside.obj")
    urdf = write_urdf(folder, robot(link("a", visual(mesh(filename)))))
    with pytest.raises(
        AssetError, match=r'<link name="a"> <visual> <mesh>: mesh path .* outside the asset folder'
    ):
        load_articulated(urdf)


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        (
            "empty.obj",
            b"# no faces here\n",
            r"mesh file .*empty\.obj is empty: expected triangles, got none",
        ),
        ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", r"points\.obj is empty"),
        ("garbage.stl", b"\x00\x01 not an stl", r"garbage\.stl is empty"),
        (
            "garbage.dae",
            b"<COLLADA><nonsense/></COLLADA>",
            r"cannot parse mesh file .*garbage\.dae",
        ),
        ("folder.obj", None, r"mesh file .*folder\.obj: expected a regular file, got a folder"),
    ],
)
def test_unreadable_or_empty_mesh(tmp_path, name, content, match):
    if content is None:
        (tmp_path / name).mkdir()
    else:
        (tmp_path / name).write_bytes(content)
    urdf = write_urdf(tmp_path, robot(link("lid", visual(mesh(name)))))
    with pytest.raises(AssetError, match=r'<link name="lid"> <visual> <mesh>: .*' + match):
        load_articulated(urdf)


BILLION_LAUGHS = (
    """<?xml version="1.0"?>
<!DOCTYPE robot [
  <!ENTITY lol "lol">
"""
    + "".join(
        f'  <!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">\n'
        for i in range(1, 10)
    )
    + """]>
<robot name="&lol9;"><link name="&lol9;"/></robot>
"""
)

EXTERNAL_ENTITY = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="leak"><link name="a">&secret;</link></robot>
"""


@pytest.mark.parametrize(
    "text", [BILLION_LAUGHS, EXTERNAL_ENTITY], ids=["billion-laughs", "external-entity"]
)
@pytest.mark.parametrize("encoding", ["utf-8", "utf-16"])
def test_entity_declarations_rejected(tmp_path, text, encoding):
    if encoding != "utf-8":
        text = text.replace('<?xml version="1.0"?>', f'<?xml version="1.0" encoding="{encoding}"?>')
    urdf = tmp_path / "robot.urdf"
    urdf.write_bytes(text.encode(encoding))
    start = time.perf_counter()
    with pytest.raises(AssetError, match=r"robot\.urdf: entity declarations are not allowed"):
        load_articulated(urdf)
    assert time.perf_counter() - start < BOMB_SECONDS


def test_entity_declarations_rejected_in_dae_meshes(tmp_path):
    (tmp_path / "evil.dae").write_text(EXTERNAL_ENTITY.replace("robot", "COLLADA"))
    urdf = write_urdf(tmp_path, robot(link("a", visual(mesh("evil.dae")))))
    with pytest.raises(AssetError, match=r"evil\.dae: entity declarations are not allowed"):
        load_articulated(urdf)


def mapping_urdf(tmp_path):
    return write_urdf(
        tmp_path,
        robot(
            *(link(n, visual('<box size="1 1 1"/>')) for n in ("body", "arm", "hand", "cap")),
            joint("shoulder", "revolute", "body", "arm"),
            joint("wrist", "revolute", "arm", "hand"),
            joint("weld", "fixed", "body", "cap", limit=None),
        ),
    )


@pytest.mark.parametrize(
    ("mapping", "match"),
    [
        (
            {"parts": {"base": ["body"], "arm": ["nope"]}, "joints": {"j": "shoulder"}},
            r'arm_map\.json: parts\["arm"\]: link "nope" is not in the URDF; links are \[.body., .arm.',
        ),
        (
            {"parts": {"base": ["body"], "arm": ["arm"]}, "joints": {"elbow": "nope"}},
            r'arm_map\.json: joints\["elbow"\]: joint "nope" is not in the URDF; movable joints are '
            r"\['shoulder', 'wrist'\]",
        ),
        (
            {"parts": {"base": ["arm"], "body": ["body"]}, "joints": {"j": "shoulder"}},
            r'parts\["body"\]: lists the root link "body", which always belongs to the first \(base\) part "base"',
        ),
        (
            {"parts": {"base": ["body"], "arm": ["arm", "body"]}, "joints": {"j": "shoulder"}},
            r'parts\["arm"\]: link "body" is already listed in part "base"',
        ),
        (
            {"parts": {"base": ["body"], "cap": ["cap"]}, "joints": {"j": "weld"}},
            r'joints\["j"\]: joint "weld" is fixed',
        ),
        (
            {"parts": {"base": ["body"], "arm": ["arm"]}, "joints": {}},
            r'parts\["arm"\]: expected exactly one mapped joint whose child link is in this part, got none',
        ),
        (
            {
                "parts": {"base": ["body"], "arm": ["arm", "hand"]},
                "joints": {"a": "shoulder", "b": "wrist"},
            },
            r'joints\["b"\]: part "arm" already moves with joint "shoulder"',
        ),
        (
            {
                "parts": {"base": ["body"], "hand": ["hand"], "arm": ["arm"]},
                "joints": {"a": "shoulder", "b": "wrist"},
            },
            r'parts\["hand"\]: must come after its parent part "arm"',
        ),
        (
            {"parts": {"base": ["body"], "arm": ["arm", "cap"]}, "joints": {"a": "shoulder"}},
            r'parts\["arm"\]: link "cap" is attached by fixed joint "weld" to part "base"',
        ),
        (
            {"parts": {"base": ["body"], "arm": ["arm"]}, "joints": {"a": "wrist"}},
            r'joints\["a"\]: child link "hand" of joint "wrist" is in no part',
        ),
        ({"parts": {}, "joints": {}}, r'arm_map\.json: "parts": expected a non-empty'),
        ({"parts": {"base": "body"}}, r'parts\["base"\]: expected a non-empty list of link names'),
        ([1, 2], "arm_map.json: expected a JSON object, got list"),
    ],
)
def test_bad_mapping_file(tmp_path, mapping, match):
    urdf = mapping_urdf(tmp_path)
    (tmp_path / "arm_map.json").write_text(json.dumps(mapping))
    with pytest.raises(AssetError, match=match) as info:
        load_articulated(urdf, mapping=tmp_path / "arm_map.json")
    assert "\n" not in str(info.value)


def test_bad_mapping_dict_and_json(tmp_path):
    urdf = mapping_urdf(tmp_path)
    with pytest.raises(
        AssetError, match=r'mapping dict for .*robot\.urdf: parts\["base"\]: link "ghost" is not in the URDF'
    ):
        load_articulated(urdf, mapping={"parts": {"base": ["ghost"]}, "joints": {}})
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(AssetError, match=r"broken\.json: expected valid JSON"):
        load_articulated(urdf, mapping=tmp_path / "broken.json")
    with pytest.raises(AssetError, match=r"missing\.json: cannot read JSON file: No such file"):
        load_articulated(urdf, mapping=tmp_path / "missing.json")
    with pytest.raises(AssetError, match="mapping: expected a dict or a JSON file path, got int"):
        load_articulated(urdf, mapping=3)
    (tmp_path / "robot.json").write_text(
        json.dumps({"parts": {"base": ["body"], "x": ["zzz"]}, "joints": {}})
    )
    with pytest.raises(
        AssetError, match=r'robot\.json: parts\["x"\]: link "zzz" is not in the URDF'
    ):
        load_articulated(urdf)


def test_mapping_needs_neither_the_root_nor_fixed_links(tmp_path):
    """The root link and links fixed to a part fold into it without being listed (PartNet-Mobility's
    empty root link "base" and the README's example mapping)."""
    urdf = mapping_urdf(tmp_path)
    obj = load_articulated(urdf, mapping={"parts": {"base": ["arm"], "hand": ["hand"]},
                                          "joints": {"wrist": "wrist"}})
    assert obj.parts[0].links == ("body", "arm", "cap") and obj.parts[1].links == ("hand",)
    bare = load_articulated(urdf, mapping={"parts": {"base": ["cap"], "arm": ["arm"]}, "joints": {"a": "shoulder"}})
    assert set(bare.parts[0].links) == {"body", "cap"}


# --------------------------------------------------------------------------- mesh file cache
def test_a_mesh_file_is_parsed_once_per_version(tmp_path, monkeypatch):
    import os

    parses = []
    real_load_scene = trimesh.load_scene
    monkeypatch.setattr(trimesh, "load_scene", lambda *a, **k: parses.append(1) or real_load_scene(*a, **k))
    write_mesh(tmp_path / "a.obj", box_mesh((0.1, 0.2, 0.3)))
    write_urdf(tmp_path, robot(link("base", visual(mesh("a.obj")), visual(mesh("a.obj"), xyz=(1, 0, 0)))))
    first = load_articulated(tmp_path)
    assert len(parses) == 1  # two references, one parse
    first.parts[0].mesh.vertices[:] = 0.0  # the loaded part owns its arrays
    again = load_articulated(tmp_path)
    assert len(parses) == 1
    assert_same_points(again.parts[0].mesh.vertices,
                       np.vstack([box_mesh((0.1, 0.2, 0.3)).vertices, box_mesh((0.1, 0.2, 0.3), (1, 0, 0)).vertices]))

    from datagen.urdf import _MESH_CACHE

    cached = [arrays for key, arrays in _MESH_CACHE.items() if key[0] == str((tmp_path / "a.obj").resolve())]
    assert len(cached) == 1 and not any(a.flags.writeable for a in cached[0])
    write_mesh(tmp_path / "a.obj", box_mesh((0.4, 0.2, 0.3)))  # rewritten: new content, new mtime
    assert np.ptp(load_articulated(tmp_path).parts[0].mesh.vertices[:, 0]) == pytest.approx(1.4)
    assert len(parses) == 2
    stat = (tmp_path / "a.obj").stat()
    os.utime(tmp_path / "a.obj", ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))  # same size, touched
    load_articulated(tmp_path)
    assert len(parses) == 3
