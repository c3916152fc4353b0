"""Ground-truth shapes recomputed from a dataset's stored part meshes, in the NOCS frame.

A shard stores each part's mesh in the object frame at the zero configuration
(every joint value 0), the instance's NOCS frame, its native canonical joint values
(attribute ``joint_canonical``) and, per pose, the joint labels in the NOCS frame
(pivot and axis as posed, value relative to canonical). It does not store joint
origins and axes in the object frame, so kinematics run in the NOCS frame:

1. part vertices -> NOCS frame with ``nocs_frame`` (still at the zero configuration);
2. canonical joint lines from any pose's labels, each moved back by its parent's motion;
3. zero configuration -> canonical: the inverse of the motion from canonical to the
   joint values "0 - canonical" (``datagen.frames.repose_labels``);
4. canonical -> pose t: ``datagen.frames.articulate_points`` with pose t's labels.

Tests check the results against the stored occupancy labels and surface samples.
"""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.frames import JointLabel, articulate_points, part_motions, repose_labels
from datagen.kinematics import closest_point_on_line, transform_points
from datagen.reader import InstanceRecord

#: Evaluation settings: score against the canonical articulation (paper Table 1) or the
#: articulation of the first input view (Table 2).
SETTINGS = ("canonical", "input")


def canonical_joint_labels(record: InstanceRecord, t: int = 0) -> list[JointLabel]:
    """Each joint's pivot and axis at the canonical articulation (value 0), NOCS frame,
    from the labels of pose ``t`` moved back by their parent part's motion."""
    labels = record.joint_labels(t)
    motions = part_motions(labels, record.num_parts)
    canonical = []
    for label in labels:
        back = np.linalg.inv(motions[label.parent - 1])
        origin = transform_points(back, label.pivot[None])[0]
        axis = back[:3, :3] @ label.axis
        axis /= np.linalg.norm(axis)
        canonical.append(JointLabel(label.name, label.type, closest_point_on_line(origin, axis, np.full(3, 0.5)),
                                    axis, 0.0, label.parent, label.child))
    return canonical


def zero_to_canonical(record: InstanceRecord) -> np.ndarray:
    """(P, 4, 4) NOCS-frame motion of each part from the stored zero configuration to canonical."""
    _, _, canonical = record.joint_limits()
    diagonal = record.nocs_frame.diagonal
    relative = [-(q0 / diagonal if kind == "prismatic" else q0)
                for q0, kind in zip(canonical, record.joint_types, strict=True)]
    zero_labels = repose_labels(canonical_joint_labels(record), relative)
    return np.linalg.inv(part_motions(zero_labels, record.num_parts))


def canonical_part_meshes(record: InstanceRecord) -> list[trimesh.Trimesh]:
    """Part meshes (part ids 1..P in order) at the canonical articulation, NOCS frame."""
    frame = record.nocs_frame
    motions = zero_to_canonical(record)
    meshes = []
    for k, mesh in enumerate(record.part_meshes().values()):
        vertices = transform_points(motions[k], frame.to_nocs(mesh.vertices))
        meshes.append(trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False))
    return meshes


def posed_part_meshes(record: InstanceRecord, t: int) -> list[trimesh.Trimesh]:
    """Part meshes posed as in pose ``t`` (the stored joint labels), NOCS frame."""
    labels = record.joint_labels(t)
    meshes = []
    for part_id, mesh in enumerate(canonical_part_meshes(record), start=1):
        ids = np.full(len(mesh.vertices), part_id)
        vertices = articulate_points(mesh.vertices, ids, labels, record.num_parts)
        meshes.append(trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False))
    return meshes


def merge(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """One mesh of all parts (overlapping closed parts still give winding number >= 1 inside)."""
    vertices, faces, offset = [], [], 0
    for mesh in meshes:
        vertices.append(np.asarray(mesh.vertices, dtype=np.float64))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        offset += len(mesh.vertices)
    return trimesh.Trimesh(np.concatenate(vertices), np.concatenate(faces), process=False)


def face_parts(meshes: list[trimesh.Trimesh]) -> np.ndarray:
    """(F,) int64 part id (1 = base ...) of each face of :func:`merge` of ``meshes`` (part ids 1..P in order)."""
    return np.repeat(np.arange(1, len(meshes) + 1, dtype=np.int64), [len(m.faces) for m in meshes])


def target_parts(record: InstanceRecord, setting: str, t: int) -> tuple[trimesh.Trimesh, np.ndarray]:
    """:func:`target_mesh` and the part id of each of its faces."""
    if setting not in SETTINGS:
        raise ValueError(f"Unknown setting {setting!r}. Valid values are: {', '.join(SETTINGS)}")
    meshes = canonical_part_meshes(record) if setting == "canonical" else posed_part_meshes(record, t)
    return merge(meshes), face_parts(meshes)


def canonical_mesh(record: InstanceRecord) -> trimesh.Trimesh:
    """The whole instance at the canonical articulation, NOCS frame."""
    return merge(canonical_part_meshes(record))


def posed_mesh(record: InstanceRecord, t: int) -> trimesh.Trimesh:
    """The whole instance posed as in pose ``t``, NOCS frame."""
    return merge(posed_part_meshes(record, t))


def target_mesh(record: InstanceRecord, setting: str, t: int) -> trimesh.Trimesh:
    """The mesh a prediction is scored against: canonical, or posed as pose ``t`` (the first view's)."""
    if setting not in SETTINGS:
        raise ValueError(f"Unknown setting {setting!r}. Valid values are: {', '.join(SETTINGS)}")
    return canonical_mesh(record) if setting == "canonical" else posed_mesh(record, t)
