"""What a procedural generator returns, and how it becomes a real asset folder.

A generator builds an :class:`AssetSpec` (watertight part meshes in the object
frame at the zero configuration, plus joints). :func:`write_asset` turns it into
``<name>.urdf`` + ``meshes/<part>.obj`` + ``<name>.json`` (the part/joint
mapping and the sampled parameters), which yourdfpy and SAPIEN load unchanged
and which goes back in through :func:`datagen.urdf.load_articulated` like any
other URDF.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh
from trimesh.exchange.obj import export_obj

from datagen.kinematics import JOINT_TYPES
from datagen.urdf_writer import urdf_joint
from datagen.urdf_writer import urdf_vector as _vec

#: Decimal digits written for OBJ vertices and URDF numbers: 1e-8 m is far below
#: any render resolution and keeps files deterministic and compact.
FLOAT_DIGITS = 8


@dataclass
class PartSpec:
    """One rigid part: ``mesh`` is watertight, object frame, zero configuration, metres."""

    name: str
    mesh: trimesh.Trimesh
    color: tuple[float, float, float] = (0.7, 0.7, 0.7)


@dataclass
class JointSpec:
    """A joint moving ``child`` relative to ``parent`` (part names).

    origin: (3,) point on the axis, object frame, zero configuration, metres.
    axis: (3,) direction (normalised on write).
    lower, upper: limits, radians (revolute) or metres (prismatic).
    """

    name: str
    type: str
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float


@dataclass
class AssetSpec:
    """A procedural instance before it is written. Parts in order, base first."""

    name: str
    category: str
    parts: list[PartSpec]
    joints: list[JointSpec]
    params: dict = field(default_factory=dict)

    def validate(self) -> None:
        names = [p.name for p in self.parts]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate part names {names}")
        if len(self.joints) != len(self.parts) - 1:
            raise ValueError(f"{self.name}: {len(self.parts)} parts need {len(self.parts) - 1} joints")
        seen = {names[0]}
        for joint, part in zip(self.joints, self.parts[1:], strict=True):
            if joint.type not in JOINT_TYPES:
                raise ValueError(f"{self.name}: joint {joint.name!r} has unknown type {joint.type!r}")
            if joint.child != part.name:
                raise ValueError(f"{self.name}: joint {joint.name!r} must move part {part.name!r}")
            if joint.parent not in seen:
                raise ValueError(f"{self.name}: joint {joint.name!r} parent {joint.parent!r} not declared before it")
            if not joint.lower < joint.upper:
                raise ValueError(f"{self.name}: joint {joint.name!r} needs lower < upper")
            seen.add(part.name)
        for part in self.parts:
            if len(part.mesh.faces) == 0 or not part.mesh.is_watertight:
                raise ValueError(f"{self.name}: part {part.name!r} mesh is empty or not watertight")


def write_asset(spec: AssetSpec, folder: str | Path) -> Path:
    """Write ``spec`` as a URDF asset folder; returns the URDF path.

    Each link's frame sits on its joint's pivot (the base's at the object origin);
    visuals carry the opposite offset so the OBJ files stay in the object frame.
    Output is byte-identical for identical specs.
    """
    spec.validate()
    folder = Path(folder)
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    pivot = {spec.parts[0].name: np.zeros(3)}
    for joint in spec.joints:
        pivot[joint.child] = np.asarray(joint.origin, dtype=np.float64)

    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(spec.name)}>"]
    for part in spec.parts:
        mesh_file = f"meshes/{part.name}.obj"
        (folder / mesh_file).write_text(
            export_obj(part.mesh, include_normals=False, include_color=False, include_texture=False,
                       digits=FLOAT_DIGITS, header=None)
        )
        offset = _vec(-pivot[part.name])
        rgba = _vec([*part.color, 1.0])
        geometry = f'<geometry><mesh filename="{mesh_file}"/></geometry>'
        lines += [
            f"  <link name={quoteattr(part.name)}>",
            f'    <visual><origin xyz="{offset}" rpy="0 0 0"/>{geometry}'
            f'<material name="{part.name}_material"><color rgba="{rgba}"/></material></visual>',
            f'    <collision><origin xyz="{offset}" rpy="0 0 0"/>{geometry}</collision>',
            "  </link>",
        ]
    for joint in spec.joints:
        lines += urdf_joint(joint.name, joint.type, joint.parent, joint.child,
                            pivot[joint.child] - pivot[joint.parent], joint.axis, joint.lower, joint.upper)
    lines.append("</robot>")
    urdf = folder / f"{spec.name}.urdf"
    urdf.write_text("\n".join(lines) + "\n")

    mapping = {
        "category": spec.category,
        "urdf": urdf.name,
        "parts": {p.name: [p.name] for p in spec.parts},
        "joints": {j.name: j.name for j in spec.joints},
        "params": _jsonable(spec.params),
    }
    # insertion order, not sorted: the order of "parts" is the order of part ids
    (folder / f"{spec.name}.json").write_text(json.dumps(mapping, indent=2) + "\n")
    return urdf


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return float(f"{value:.{FLOAT_DIGITS}g}")
    return value
