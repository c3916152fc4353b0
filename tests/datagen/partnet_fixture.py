"""PartNet-Mobility-shaped asset folders made from procedural instances, for tests.

The layout and conventions are PartNet-Mobility's, as a real folder has them:

    FOLDER/mobility.urdf       root link "base" (no geometry) -> fixed joint with
                               rpy="pi/2 0 -pi/2" -> the body link; the y-up raw meshes thus
                               come out +z up, -x front in the URDF's root frame
    FOLDER/meta.json           {"model_cat": "Laptop", ...}
    FOLDER/semantics.txt       "link_0 hinge screen" per link (link, joint kind, label)
    FOLDER/textured_objs/*.obj every link's mesh split over several OBJ files, in the raw frame
                               at native joint value 0; visuals carry origin xyz = -link pivot

Each moving joint's native 0 is *not* the category's zero: the closed state sits at the lower
limit (``closed="lower"``, as measured on real laptops) or, with the axis reversed, at the upper
limit (``closed="upper"``), ``offset`` radians or metres away from 0; link numbering can be
swapped (real laptops have the screen as ``link_0`` or as ``link_1``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from datagen.kinematics import rotation_matrix
from datagen.procedural import build_instance

#: PartNet-Mobility's semantic label of each procedural part, and its meta.json model_cat.
LABELS = {
    "laptop": ({"base": "laptop_base", "lid": "screen"}, "Laptop"),
    "oven": ({"body": "oven_body", "door": "door"}, "Oven"),
    "storage_box": ({"box": "box_body", "lid": "rotation_lid"}, "Box"),
}
#: mobility.urdf's fixed joint from the root link to the body: raw y-up -> +z up, -x front.
ROOT_RPY = (np.pi / 2, 0.0, -np.pi / 2)


def _vec(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _raw_at_native_zero(mesh: trimesh.Trimesh, joint, zero: float, sign: int) -> np.ndarray:
    """Vertices of a moving part, closed in ``mesh``, moved to native value 0 of a joint whose
    closed value is ``zero`` and whose axis is ``sign`` times the procedural one."""
    axis = sign * np.asarray(joint.axis, dtype=np.float64)
    axis /= np.linalg.norm(axis)
    origin = np.asarray(joint.origin, dtype=np.float64)
    if joint.type == "prismatic":
        return mesh.vertices - zero * axis
    rot = rotation_matrix(axis, -zero)
    return (mesh.vertices - origin) @ rot.T + origin


def write_partnet_asset(folder: str | Path, category: str = "laptop", index: int = 0, seed: int = 0, *,
                        pieces: int = 3, closed: str = "lower", offset: float = -0.7, swap: bool = False,
                        double_sided: bool = False, model_cat: str | None = None,
                        labels: dict[str, str] | None = None) -> Path:
    """Write procedural instance ``index`` of ``category`` as a PartNet-Mobility folder; returns it."""
    folder = Path(folder)
    (folder / "textured_objs").mkdir(parents=True, exist_ok=True)
    spec = build_instance(category, index, seed)
    part_labels, default_cat = LABELS[category]
    part_labels = {**part_labels, **(labels or {})}
    names = [p.name for p in spec.parts]
    order = names[1:] + names[:1] if not swap else names[:1] + names[1:]  # PartNet: screen is link_0 (or not)
    link_of = {name: f"link_{k}" for k, name in enumerate(order)}
    joint_of = {j.child: j for j in spec.joints}
    pivot = {names[0]: np.zeros(3)}
    pivot.update({j.child: np.asarray(j.origin, dtype=np.float64) for j in spec.joints})

    lines = ['<?xml version="1.0" ?>', f'<robot name="partnet_{category}_{index}">', '\t<link name="base"/>']
    objs = 0
    for part in spec.parts:
        if part.name in joint_of:
            joint = joint_of[part.name]
            assert joint.parent == names[0], "the fixture supports joints on the base only"
            sign = 1 if closed == "lower" else -1
            vertices = _raw_at_native_zero(part.mesh, joint, offset, sign)
        else:
            vertices = part.mesh.vertices
        faces = np.asarray(part.mesh.faces)
        lines.append(f'\t<link name="{link_of[part.name]}">')
        for chunk in np.array_split(np.arange(len(faces)), pieces):
            piece = faces[chunk]
            if double_sided:
                piece = np.concatenate([piece, piece[:, ::-1]])
            mesh = trimesh.Trimesh(vertices, piece, process=False)
            mesh.remove_unreferenced_vertices()
            name = f"original-{objs}.obj"
            objs += 1
            (folder / "textured_objs" / name).write_text(trimesh.exchange.obj.export_obj(
                mesh, include_normals=False, include_color=False, include_texture=False, header=None))
            lines += [f'\t\t<visual name="{part_labels[part.name]}-{objs}">',
                      f'\t\t\t<origin xyz="{_vec(-pivot[part.name])}"/>',
                      f'\t\t\t<geometry><mesh filename="textured_objs/{name}"/></geometry>', "\t\t</visual>"]
        lines.append("\t</link>")
        if part.name in joint_of:
            joint = joint_of[part.name]
            sign = 1 if closed == "lower" else -1
            span = joint.upper - joint.lower
            lower, upper = (offset, offset + span) if closed == "lower" else (offset - span, offset)
            lines += [f'\t<joint name="joint_{order.index(part.name)}" type="{joint.type}">',
                      f'\t\t<origin xyz="{_vec(pivot[part.name])}"/>',
                      f'\t\t<axis xyz="{_vec(sign * np.asarray(joint.axis))}"/>',
                      f'\t\t<child link="{link_of[part.name]}"/>', f'\t\t<parent link="{link_of[names[0]]}"/>',
                      f'\t\t<limit lower="{lower!r}" upper="{upper!r}"/>', "\t</joint>"]
    lines += [f'\t<joint name="joint_{order.index(names[0])}" type="fixed">',
              f'\t\t<origin rpy="{_vec(ROOT_RPY)}" xyz="0 0 0"/>',
              f'\t\t<child link="{link_of[names[0]]}"/>', '\t\t<parent link="base"/>', "\t</joint>", "</robot>"]
    (folder / "mobility.urdf").write_text("\n".join(lines) + "\n")
    kinds = {name: ("free" if name == names[0] else ("slider" if joint_of[name].type == "prismatic" else "hinge"))
             for name in names}
    (folder / "semantics.txt").write_text(
        "".join(f"{link_of[n]} {kinds[n]} {part_labels[n]}\n" for n in sorted(names, key=lambda n: link_of[n])))
    (folder / "meta.json").write_text(json.dumps({"model_cat": model_cat or default_cat, "anno_id": str(index),
                                                  "version": "0"}))
    return folder
