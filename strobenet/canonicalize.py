"""Joint aggregation and differentiable articulation canonicalisation (torch).

The torch twin of :mod:`datagen.frames` (which stays numpy and torch-free): the same joint
motions (revolute: rotation about the pivot line; prismatic: translation along the axis),
composed parent first (``M_child = J_child @ M_parent``), inverted to canonicalise (leaf to
root), the base never moves. Agreement with ``datagen.frames`` is tested to 1e-5.

Shapes: ``...`` = any leading batch dimensions (items, views); J joints, P parts
(ids 1..P), N points. Joint votes follow the paper: a per-joint pivot (3, NOCS frame) and
a motion vector (3): axis * angle (axis-angle, radians) for revolute joints, axis *
displacement (NOCS units) for prismatic ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

#: Below this angle (radians) the Rodrigues coefficients use their Taylor series (exact to
#: float32 precision and differentiable at 0).
SMALL_ANGLE = 1e-4
#: Denominator floor when normalising weights or vectors (avoids 0/0 on empty masks).
EPS = 1e-8


@dataclass(frozen=True)
class Kinematics:
    """The joint tree of a category: per joint its type, parent part id and child part id
    (joint k moves part k + 2, parents come first), and the number of parts P."""

    types: tuple[str, ...]
    parents: tuple[int, ...]
    num_parts: int

    @classmethod
    def from_category(cls, category) -> Kinematics:
        return cls(tuple(j.type for j in category.joints), tuple(j.parent for j in category.joints),
                   category.num_parts)

    @property
    def num_joints(self) -> int:
        return len(self.types)


def skew(v: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).reshape(*v.shape[:-1], 3, 3)


def axis_angle_matrix(r: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of axis-angle vectors ``r`` (..., 3) (angle = |r|, radians).

    Rodrigues: ``I + sin(t)/t K + (1 - cos(t))/t^2 K^2`` with ``K = skew(r)``; Taylor-safe at 0.
    """
    theta2 = (r * r).sum(-1, keepdim=True)[..., None]  # (..., 1, 1)
    small = theta2 < SMALL_ANGLE ** 2
    theta2_safe = torch.where(small, torch.ones_like(theta2), theta2)
    theta = theta2_safe.sqrt()
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / theta2_safe)
    k = skew(r)
    eye = torch.eye(3, dtype=r.dtype, device=r.device).expand_as(k)
    return eye + a * k + b * (k @ k)


def joint_motions(kinematics: Kinematics, pivot: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
    """(..., J, 4, 4) rigid motion of every joint from canonical to the pose of the votes.

    pivot (..., J, 3): point on the (posed) axis, NOCS frame; motion (..., J, 3): axis * value.
    """
    mats = []
    for k, kind in enumerate(kinematics.types):
        p, r = pivot[..., k, :], motion[..., k, :]
        if kind == "revolute":
            rot = axis_angle_matrix(r)
            trans = p - (rot @ p[..., None])[..., 0]
        elif kind == "prismatic":
            rot = torch.eye(3, dtype=r.dtype, device=r.device).expand(*r.shape[:-1], 3, 3)
            trans = r
        else:
            raise ValueError(f"Unknown joint type {kind!r}. Valid values are: prismatic, revolute")
        top = torch.cat([rot, trans[..., None]], dim=-1)
        bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=r.dtype, device=r.device).expand(*r.shape[:-1], 1, 4)
        mats.append(torch.cat([top, bottom], dim=-2))
    if not mats:
        return pivot.new_zeros(*pivot.shape[:-2], 0, 4, 4)
    return torch.stack(mats, dim=-3)


def part_motions(kinematics: Kinematics, joints: torch.Tensor) -> torch.Tensor:
    """(..., P, 4, 4) motion of every part (ids 1..P at index 0..P-1) from canonical to the
    pose of ``joints`` (..., J, 4, 4): ``M_child = J_child @ M_parent`` (datagen.frames.part_motions)."""
    lead = joints.shape[:-3]
    eye = torch.eye(4, dtype=joints.dtype, device=joints.device).expand(*lead, 4, 4)
    motions = [eye]
    for k, parent in enumerate(kinematics.parents):
        motions.append(joints[..., k, :, :] @ motions[parent - 1])
    return torch.stack(motions, dim=-3)


def rigid_inverse(m: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid 4x4 motions (..., 4, 4) (rotation transposed; exact, differentiable)."""
    rot_t = m[..., :3, :3].transpose(-1, -2)
    trans = -(rot_t @ m[..., :3, 3:4])
    bottom = m[..., 3:4, :]
    return torch.cat([torch.cat([rot_t, trans], dim=-1), bottom], dim=-2)


def apply_part_motions(motions: torch.Tensor, points: torch.Tensor, part_weights: torch.Tensor) -> torch.Tensor:
    """Move ``points`` (..., N, 3) by the motions (..., P, 4, 4) of their parts.

    part_weights (..., N, P): one-hot part membership (ids 1..P at columns 0..P-1) for a hard
    assignment, or probabilities for a soft (differentiable) one: the result is the weighted
    mean of the per-part motions. Rows summing to 0 (background) leave the point unchanged.
    """
    moved = torch.einsum("...pij,...nj->...npi", motions[..., :3, :3], points) + motions[..., None, :, :3, 3]
    total = part_weights.sum(-1, keepdim=True)
    blended = (part_weights[..., None] * moved).sum(-2)
    return torch.where(total > 0, blended / total.clamp_min(EPS), points)


def canonicalize(kinematics: Kinematics, points: torch.Tensor, part_weights: torch.Tensor,
                 pivot: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
    """Posed NOCS ``points`` (..., N, 3) -> canonical articulation (NAOCS), given per-part
    weights (..., N, P) and the (aggregated) joint votes pivot, motion (..., J, 3)."""
    inverse = rigid_inverse(part_motions(kinematics, joint_motions(kinematics, pivot, motion)))
    return apply_part_motions(inverse, points, part_weights)


def articulate(kinematics: Kinematics, points: torch.Tensor, part_weights: torch.Tensor,
               pivot: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
    """Exact inverse of :func:`canonicalize`: canonical points -> the pose of the votes."""
    return apply_part_motions(part_motions(kinematics, joint_motions(kinematics, pivot, motion)), points,
                              part_weights)


def part_weights_from_ids(part_ids: torch.Tensor, num_parts: int, dtype=torch.float32) -> torch.Tensor:
    """(..., N) int part ids (0 = background) -> (..., N, P) one-hot over ids 1..P."""
    onehot = torch.nn.functional.one_hot(part_ids.long().clamp(0, num_parts), num_parts + 1)
    return onehot[..., 1:].to(dtype)


# --------------------------------------------------------------------------- aggregation
def aggregate_votes(pivot: torch.Tensor, motion: torch.Tensor, confidence: torch.Tensor,
                    mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per view and joint, the confidence-weighted mean vote over foreground pixels.

    pivot, motion (..., J, 3, H, W); confidence (..., J, H, W) logits; mask (..., H, W) in [0, 1].
    Weights ``sigmoid(confidence) * mask`` normalised over pixels. Returns pivot, motion (..., J, 3).
    """
    weights = torch.sigmoid(confidence) * mask[..., None, :, :]
    weights = weights / weights.sum((-1, -2), keepdim=True).clamp_min(EPS)
    w = weights[..., None, :, :]
    return (w * pivot).sum((-1, -2)), (w * motion).sum((-1, -2))


def fit_joint_value(kind: str, canonical: torch.Tensor, posed: torch.Tensor, axis: torch.Tensor,
                    pivot: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    """The one joint value that best moves a part's ``canonical`` points (N, 3) onto their
    ``posed`` twins (N, 3) about the posed axis line (``axis`` unit (3,), ``pivot`` (3,)): the
    closed-form weighted least squares of the 1-DOF motion, no iteration.

    Revolute: ``posed = R(axis, t)(canonical - pivot) + pivot``; in the plane normal to the axis
    ``a x b = sin(t)|a|^2 axis`` and ``a . b = cos(t)|a|^2``, so ``t = atan2`` of their weighted sums
    (radians, in (-pi, pi]). Prismatic: ``posed = canonical + t axis``, so ``t`` is the weighted mean
    displacement along the axis (NOCS units). ``weights`` (N,) default 1. Meant for a joint on the
    base (its posed axis line is its canonical one); a chain's child needs its parent undone first.
    """
    w = torch.ones_like(canonical[:, 0]) if weights is None else weights
    if kind == "prismatic":
        return (w * ((posed - canonical) @ axis)).sum() / w.sum().clamp_min(EPS)
    if kind != "revolute":
        raise ValueError(f"Unknown joint type {kind!r}. Valid values are: prismatic, revolute")
    a, b = canonical - pivot, posed - pivot
    a = a - (a @ axis)[:, None] * axis
    b = b - (b @ axis)[:, None] * axis
    return torch.atan2((w * (torch.linalg.cross(a, b) @ axis)).sum(), (w * (a * b).sum(-1)).sum())


@dataclass
class CanonicalJoints:
    """The joints of one object at its canonical articulation, NOCS frame.

    pivot (J, 3): the axis point closest to the cube centre; axis (J, 3) unit;
    values (Q, J): each input view's joint value relative to canonical (radians / NOCS units).
    """

    pivot: torch.Tensor
    axis: torch.Tensor
    values: torch.Tensor


def closest_point_on_line(origin: torch.Tensor, axis: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(..., 3) point of the line ``origin + t axis`` (axis unit) closest to ``target`` (3,)."""
    return origin + ((target - origin) * axis).sum(-1, keepdim=True) * axis


def canonical_joints(kinematics: Kinematics, pivot: torch.Tensor, motion: torch.Tensor,
                     axis_prior: torch.Tensor, view_weights: torch.Tensor | None = None) -> CanonicalJoints:
    """Per-view aggregated votes (Q, J, 3) -> one object's joints at the canonical articulation.

    The motion vote is axis * value, so its direction flips with the sign of the value and is
    undefined near canonical. Each view's vote is therefore sign-aligned with ``axis_prior``
    (J, 3) (the category's mean axis in the training set) before averaging; where every view
    sits at canonical the prior itself is used. A child's pivot and axis are moved back by
    its parent's motion of that view (chains). ``view_weights`` (Q,) weigh views (default 1).
    """
    q = pivot.shape[0]
    weights = torch.ones(q, dtype=pivot.dtype, device=pivot.device) if view_weights is None else view_weights
    parents = part_motions(kinematics, joint_motions(kinematics, pivot, motion))  # (Q, P, 4, 4)
    centre = torch.full((3,), 0.5, dtype=pivot.dtype, device=pivot.device)
    pivots, axes = [], []
    for k, parent in enumerate(kinematics.parents):
        undo = rigid_inverse(parents[:, parent - 1])  # (Q, 4, 4)
        p = (undo[:, :3, :3] @ pivot[:, k, :, None])[..., 0] + undo[:, :3, 3]
        r = (undo[:, :3, :3] @ motion[:, k, :, None])[..., 0]
        prior = axis_prior[k] / axis_prior[k].norm().clamp_min(EPS)
        sign = torch.where((r * prior).sum(-1) < 0, -1.0, 1.0).to(r.dtype)
        summed = (weights[:, None] * sign[:, None] * r).sum(0)
        axis = summed / summed.norm() if summed.norm() > 1e-6 else prior
        pivot_mean = (weights[:, None] * p).sum(0) / weights.sum().clamp_min(EPS)
        pivots.append(closest_point_on_line(pivot_mean, axis, centre) if kinematics.types[k] == "revolute"
                      else pivot_mean)
        axes.append(axis)
    if not axes:
        empty = pivot.new_zeros(0, 3)
        return CanonicalJoints(empty, empty, pivot.new_zeros(q, 0))
    axis = torch.stack(axes)
    values = (motion * axis[None]).sum(-1)  # (Q, J); posed axis = canonical one for root joints
    for k, parent in enumerate(kinematics.parents):
        if parent != 1:  # the posed axis of a child moved with its parent: project on that one
            posed_axis = (parents[:, parent - 1, :3, :3] @ axis[k][:, None])[..., 0]
            values[:, k] = (motion[:, k] * posed_axis).sum(-1)
    return CanonicalJoints(torch.stack(pivots), axis, values)


def repose_votes(kinematics: Kinematics, joints: CanonicalJoints, values: torch.Tensor | Sequence[float]
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """Joint votes (pivot, motion), each (J, 3), of the object posed at ``values`` (J,)
    relative to canonical: the torch twin of ``datagen.frames.repose_labels`` (a child's axis
    line moves with its parent)."""
    values = torch.as_tensor(values, dtype=joints.pivot.dtype, device=joints.pivot.device)
    if values.shape != (kinematics.num_joints,):
        raise ValueError(f"expected {kinematics.num_joints} joint values, got shape {tuple(values.shape)}")
    eye = torch.eye(4, dtype=values.dtype, device=values.device)
    motions = [eye]
    pivots, votes = [], []
    for k, parent in enumerate(kinematics.parents):
        m = motions[parent - 1]
        pivot = m[:3, :3] @ joints.pivot[k] + m[:3, 3]
        axis = m[:3, :3] @ joints.axis[k]
        vote = axis * values[k]
        local = joint_motions(Kinematics((kinematics.types[k],), (1,), 2), joints.pivot[k][None], (joints.axis[k]
                                                                                              * values[k])[None])[0]
        motions.append(m @ local)
        pivots.append(pivot)
        votes.append(vote)
    if not pivots:
        return values.new_zeros(0, 3), values.new_zeros(0, 3)
    return torch.stack(pivots), torch.stack(votes)
