"""The in-memory articulated object every package works with.

An :class:`ArticulatedObject` is a tree of rigid parts joined by one-degree-of-
freedom joints. It is what :func:`datagen.urdf.load_articulated` makes from any
URDF (procedural assets included: there is one path, not two).

Conventions (``shared/METHOD.md``):

- Part ids: 1 = base (root link plus everything fixed to it), 2..P = moving
  parts in declared order; 0 is reserved for background in image maps.
- Geometry and joint axes are stored in the **object frame** (the root link's
  frame) at the **zero configuration** (every URDF joint value 0), in metres.
- Joint ``k`` (0-based) moves part ``k + 2``; parents come before children, so
  forward kinematics is one pass in joint order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from datagen.kinematics import JOINT_TYPES, joint_motion

BASE_PART_ID = 1


@dataclass(frozen=True)
class Part:
    """A rigid part.

    mesh: triangle mesh, object frame at zero configuration, metres.
    links: the URDF links merged into this part.
    """

    name: str
    id: int
    mesh: trimesh.Trimesh
    links: tuple[str, ...] = ()


@dataclass(frozen=True)
class Joint:
    """A joint moving part ``child`` relative to part ``parent``.

    origin: (3,) float64, a point on the axis line, object frame, zero configuration, metres.
    axis: (3,) float64 unit vector, object frame.
    lower, upper: limits in radians (revolute) or metres (prismatic); +-inf for continuous.
    source: the URDF joint name.
    """

    name: str
    type: str
    parent: int
    child: int
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    source: str = ""

    def __post_init__(self) -> None:
        if self.type not in JOINT_TYPES:
            raise ValueError(
                f"joint {self.name!r}: unknown type {self.type!r}; valid types are {', '.join(JOINT_TYPES)}"
            )
        if not self.lower <= self.upper:
            raise ValueError(f"joint {self.name!r}: lower limit {self.lower} > upper limit {self.upper}")

    @property
    def limited(self) -> bool:
        return bool(np.isfinite(self.lower) and np.isfinite(self.upper))


@dataclass(frozen=True)
class ArticulatedObject:
    """Rigid parts + joint tree; see the module docstring for frames and ids."""

    name: str
    parts: tuple[Part, ...]
    joints: tuple[Joint, ...]
    source: Path | None = None
    metadata: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for index, part in enumerate(self.parts):
            if part.id != index + 1:
                raise ValueError(f"part {part.name!r} has id {part.id}, expected {index + 1}")
        if len(self.joints) != len(self.parts) - 1:
            raise ValueError(
                f"{self.name}: {len(self.parts)} parts need {len(self.parts) - 1} joints, got {len(self.joints)}"
            )
        for index, joint in enumerate(self.joints):
            if joint.child != index + 2:
                raise ValueError(f"joint {joint.name!r} moves part {joint.child}, expected {index + 2}")
            if not 1 <= joint.parent < joint.child:
                raise ValueError(
                    f"joint {joint.name!r}: parent part {joint.parent} must come before child {joint.child}"
                )

    # ------------------------------------------------------------------ lookup
    @property
    def part_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parts)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def parent_parts(self) -> np.ndarray:
        """(J,) int: the parent part id of each joint."""
        return np.array([j.parent for j in self.joints], dtype=np.int64)

    def joint_values(self, values: Mapping[str, float] | Sequence[float] | np.ndarray) -> np.ndarray:
        """Joint values as a (J,) float64 array from a name->value mapping or a sequence."""
        if isinstance(values, Mapping):
            unknown = set(values) - set(self.joint_names)
            if unknown:
                raise ValueError(
                    f"unknown joint(s) {sorted(unknown)} for {self.name}; valid joints are {list(self.joint_names)}"
                )
            return np.array([float(values.get(n, 0.0)) for n in self.joint_names], dtype=np.float64)
        array = np.asarray(values, dtype=np.float64).reshape(-1)
        if array.shape != (len(self.joints),):
            raise ValueError(f"expected {len(self.joints)} joint values, got {array.shape[0]}")
        return array

    # -------------------------------------------------------------- kinematics
    def part_transforms(self, values: Mapping[str, float] | Sequence[float] | np.ndarray) -> np.ndarray:
        """(P, 4, 4) float64: each part's motion from the zero configuration, object frame."""
        q = self.joint_values(values)
        transforms = np.tile(np.eye(4), (len(self.parts), 1, 1))
        for k, joint in enumerate(self.joints):
            local = joint_motion(joint.type, joint.origin, joint.axis, q[k])
            transforms[joint.child - 1] = transforms[joint.parent - 1] @ local
        return transforms

    def posed_part_meshes(self, values) -> list[trimesh.Trimesh]:
        """Each part's mesh moved to joint ``values`` (object frame)."""
        return [
            part.mesh.copy().apply_transform(t)
            for part, t in zip(self.parts, self.part_transforms(values), strict=True)
        ]

    def posed_mesh(self, values) -> trimesh.Trimesh:
        """All parts at joint ``values`` merged into one mesh (object frame)."""
        return trimesh.util.concatenate(self.posed_part_meshes(values))

    def subtree(self, part_id: int) -> set[int]:
        """Ids of ``part_id`` and every part below it in the joint tree."""
        ids = {part_id}
        for joint in self.joints:  # parents precede children
            if joint.parent in ids:
                ids.add(joint.child)
        return ids

    def scaled(self, scale: Sequence[float] | np.ndarray) -> ArticulatedObject:
        """A copy scaled per object-frame axis by ``scale`` (3,), joints moved with the geometry.

        Revolute axes are carried as directions (``S a`` renormalised) and prismatic
        limits by the stretch of their axis, so the scaled object is again a valid
        rigid articulated object.
        """
        s = np.asarray(scale, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"scale must be three positive finite numbers, got {s.tolist()}")
        matrix = np.diag([*s, 1.0])
        parts = tuple(
            Part(p.name, p.id, p.mesh.copy().apply_transform(matrix), p.links) for p in self.parts
        )
        joints = []
        for j in self.joints:
            stretched = s * j.axis
            stretch = float(np.linalg.norm(stretched))
            factor = stretch if j.type == "prismatic" else 1.0
            joints.append(
                Joint(
                    j.name, j.type, j.parent, j.child, s * j.origin, stretched / stretch,
                    j.lower * factor, j.upper * factor, j.source,
                )
            )
        return ArticulatedObject(self.name, parts, tuple(joints), self.source, dict(self.metadata))

    def rotated(self, rotation: np.ndarray) -> ArticulatedObject:
        """A copy expressed in another object frame: every point p becomes ``rotation @ p``
        ((3, 3) proper rotation); joint origins and axes turn with the geometry."""
        r = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise ValueError(f"expected a proper rotation matrix, got {r.tolist()}")
        matrix = np.eye(4)
        matrix[:3, :3] = r
        parts = tuple(Part(p.name, p.id, p.mesh.copy().apply_transform(matrix), p.links) for p in self.parts)
        joints = tuple(
            Joint(j.name, j.type, j.parent, j.child, r @ j.origin, r @ j.axis, j.lower, j.upper, j.source)
            for j in self.joints
        )
        return ArticulatedObject(self.name, parts, joints, self.source, dict(self.metadata))

    def rezeroed(self, zeros: Sequence[float] | np.ndarray, signs: Sequence[int] | np.ndarray) -> ArticulatedObject:
        """A copy whose joint values are measured from ``zeros`` (J,) of this object, in the
        direction ``signs`` (J,) of +-1: its value q' poses it as this object at
        ``zeros + signs * q'``.

        The copy's zero configuration is this object posed at ``zeros`` (its meshes and joint
        lines moved there), each axis is multiplied by its sign, and the limits become
        ``signs * (limits - zeros)``, re-sorted. Exact because a joint's motions about one
        line (or along one axis) commute: M(q0 + s q') = M(q0) M_s(q').
        """
        zeros = self.joint_values(zeros)
        signs = np.asarray(signs, dtype=np.float64).reshape(-1)
        if signs.shape != (len(self.joints),) or not np.all(np.abs(signs) == 1):
            raise ValueError(f"expected {len(self.joints)} signs of +1 or -1, got {signs.tolist()}")
        transforms = self.part_transforms(zeros)
        parts = tuple(Part(p.name, p.id, p.mesh.copy().apply_transform(t), p.links)
                      for p, t in zip(self.parts, transforms, strict=True))
        joints = []
        for k, j in enumerate(self.joints):
            frame = transforms[j.parent - 1]
            limits = sorted((signs[k] * (j.lower - zeros[k]), signs[k] * (j.upper - zeros[k])))
            joints.append(Joint(j.name, j.type, j.parent, j.child, frame[:3, :3] @ j.origin + frame[:3, 3],
                                signs[k] * (frame[:3, :3] @ j.axis), float(limits[0]) + 0.0,
                                float(limits[1]) + 0.0, j.source))
        return ArticulatedObject(self.name, parts, tuple(joints), self.source, dict(self.metadata))
