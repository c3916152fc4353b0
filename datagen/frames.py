"""The NOCS frame, joint labels and re-posing — implemented once, used everywhere.

Definitions are those of ``shared/METHOD.md``:

- **NOCS frame** of an instance: the instance in its category's canonical
  orientation at its canonical articulation, normalised by its tight bounding
  box: ``p_nocs = (R p - center) / diagonal + 0.5``. One frame per instance
  (after scale augmentation), shared by every articulation.
- **Joint label** (per joint, per pose, NOCS frame): ``pivot`` = point of the
  joint axis, *as posed*, closest to the cube centre; unit ``axis``; ``value``
  relative to canonical (radians, or NOCS units for prismatic joints).
- **Canonicalisation** moves points of each moving part by the inverse of its
  joint motions (leaf to root) to the canonical articulation (NOCS -> NAOCS);
  **articulation** is its exact inverse.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from datagen.articulated import BASE_PART_ID, ArticulatedObject
from datagen.kinematics import closest_point_on_line, joint_motion, transform_points

NOCS_CENTER = np.array([0.5, 0.5, 0.5])
AXIS_VECTORS = {
    "+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0),
}


def canonical_rotation(up: str, front: str) -> np.ndarray:
    """(3, 3) rotation taking the object's ``up`` axis to +y and ``front`` to +z."""
    u = np.array(AXIS_VECTORS[up])
    f = np.array(AXIS_VECTORS[front])
    if abs(np.dot(u, f)) > 0.5:
        raise ValueError(f"up ({up}) and front ({front}) must be different axes")
    return np.stack([np.cross(u, f), u, f])


@dataclass(frozen=True)
class NocsFrame:
    """Similarity from the object frame (metres) to the NOCS frame.

    rotation: (3, 3) object -> canonical orientation.
    center: (3,) bounding-box centre of the canonical shape, rotated frame, metres.
    diagonal: bounding-box diagonal of the canonical shape, metres.
    """

    rotation: np.ndarray
    center: np.ndarray
    diagonal: float

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) object frame -> NOCS frame."""
        m = np.eye(4)
        m[:3, :3] = self.rotation / self.diagonal
        m[:3, 3] = -self.center / self.diagonal + 0.5
        return m

    @property
    def inverse(self) -> np.ndarray:
        """(4, 4) NOCS frame -> object frame."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T * self.diagonal
        m[:3, 3] = self.rotation.T @ (self.center - 0.5 * self.diagonal)
        return m

    def to_nocs(self, points: np.ndarray) -> np.ndarray:
        """points (N, 3) object frame, metres -> (N, 3) NOCS."""
        return transform_points(self.matrix, points)

    def from_nocs(self, points: np.ndarray) -> np.ndarray:
        return transform_points(self.inverse, points)

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "center": self.center.tolist(), "diagonal": self.diagonal}

    @classmethod
    def from_dict(cls, data: dict) -> NocsFrame:
        return cls(np.asarray(data["rotation"], float), np.asarray(data["center"], float), float(data["diagonal"]))


def nocs_frame(obj: ArticulatedObject, canonical_values, up: str = "+y", front: str = "+z") -> NocsFrame:
    """The NOCS frame of ``obj`` from its shape at ``canonical_values``."""
    rotation = canonical_rotation(up, front)
    vertices = obj.posed_mesh(canonical_values).vertices @ rotation.T
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    return NocsFrame(rotation, (low + high) / 2, float(np.linalg.norm(high - low)))


@dataclass(frozen=True)
class JointLabel:
    """One joint in one pose, NOCS frame.

    pivot: (3,) point of the posed axis closest to (0.5, 0.5, 0.5).
    axis: (3,) unit direction.
    value: motion away from canonical; radians (revolute) or NOCS units (prismatic).
    parent, child: part ids.
    """

    name: str
    type: str
    pivot: np.ndarray
    axis: np.ndarray
    value: float
    parent: int
    child: int

    def motion(self) -> np.ndarray:
        """(4, 4) motion of the child from canonical to this pose, NOCS frame."""
        return joint_motion(self.type, self.pivot, self.axis, self.value)

    @property
    def vote(self) -> np.ndarray:
        """(6,) the paper's joint vote: pivot and axis * value (axis-angle or displacement)."""
        return np.concatenate([self.pivot, self.axis * self.value])

    def to_dict(self) -> dict:
        return {"name": self.name, "type": self.type, "pivot": self.pivot.tolist(), "axis": self.axis.tolist(),
                "value": self.value, "parent": self.parent, "child": self.child}


def joint_labels(obj: ArticulatedObject, values, canonical_values, frame: NocsFrame) -> list[JointLabel]:
    """Labels of every joint of ``obj`` posed at ``values`` (native units)."""
    q = obj.joint_values(values)
    q0 = obj.joint_values(canonical_values)
    transforms = obj.part_transforms(q)
    labels = []
    for k, joint in enumerate(obj.joints):
        parent = transforms[joint.parent - 1]
        origin = frame.to_nocs(transform_points(parent, joint.origin[None]))[0]
        axis = frame.rotation @ (parent[:3, :3] @ joint.axis)
        axis /= np.linalg.norm(axis)
        value = q[k] - q0[k]
        if joint.type == "prismatic":
            value /= frame.diagonal
        pivot = closest_point_on_line(origin, axis, NOCS_CENTER)
        labels.append(JointLabel(joint.name, joint.type, pivot, axis, float(value), joint.parent, joint.child))
    return labels


def part_motions(labels: Sequence[JointLabel], num_parts: int) -> np.ndarray:
    """(P, 4, 4) motion of every part from canonical to the labelled pose (NOCS frame).

    Labels must be in joint order (parents first), as :func:`joint_labels` returns them.
    """
    motions = np.tile(np.eye(4), (num_parts, 1, 1))
    for label in labels:
        motions[label.child - 1] = label.motion() @ motions[label.parent - 1]
    return motions


def canonicalize_points(points: np.ndarray, part_ids: np.ndarray, labels: Sequence[JointLabel],
                        num_parts: int) -> np.ndarray:
    """Move posed NOCS ``points`` (N, 3) of parts ``part_ids`` (N,) to the canonical articulation (NAOCS).

    Points with id 0 (background) or the base id are returned unchanged.
    """
    return _apply_per_part(np.linalg.inv(part_motions(labels, num_parts)), points, part_ids)


def articulate_points(points: np.ndarray, part_ids: np.ndarray, labels: Sequence[JointLabel],
                      num_parts: int) -> np.ndarray:
    """Exact inverse of :func:`canonicalize_points`: canonical NOCS points -> the labelled pose."""
    return _apply_per_part(part_motions(labels, num_parts), points, part_ids)


def repose_labels(canonical_labels: Sequence[JointLabel], values: Sequence[float]) -> list[JointLabel]:
    """Labels for new joint ``values`` (relative to canonical) from axes given at the canonical pose.

    ``canonical_labels`` hold each joint's pivot and axis in the canonical
    articulation (their ``value`` is ignored); a child's axis moves with its parent.
    """
    if len(values) != len(canonical_labels):
        raise ValueError(f"expected {len(canonical_labels)} joint values, got {len(values)}")
    num_parts = max((lab.child for lab in canonical_labels), default=BASE_PART_ID)
    motions = np.tile(np.eye(4), (num_parts, 1, 1))
    posed = []
    for label, value in zip(canonical_labels, values, strict=True):
        parent = motions[label.parent - 1]
        origin = transform_points(parent, label.pivot[None])[0]
        axis = parent[:3, :3] @ label.axis
        local = joint_motion(label.type, label.pivot, label.axis, float(value))
        motions[label.child - 1] = parent @ local
        posed.append(JointLabel(label.name, label.type, closest_point_on_line(origin, axis, NOCS_CENTER),
                                axis / np.linalg.norm(axis), float(value), label.parent, label.child))
    return posed


def _apply_per_part(motions: np.ndarray, points: np.ndarray, part_ids: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    part_ids = np.asarray(part_ids)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"expected points of shape (N, 3), got {points.shape}")
    if part_ids.shape != points.shape[:1]:
        raise ValueError(f"expected part_ids of shape ({points.shape[0]},), got {part_ids.shape}")
    out = points.copy()
    for part_id in range(BASE_PART_ID + 1, len(motions) + 1):
        mask = part_ids == part_id
        if mask.any():
            out[mask] = transform_points(motions[part_id - 1], points[mask])
    return out
