"""Joint errors (``shared/METHOD.md``, Metrics), NOCS frame.

- **axis error**: arccos(|a_pred . a_true|) in degrees, sign-agnostic (a flipped opening
  direction shows in the joint state instead);
- **pivot error** (revolute joints): the distance between the predicted and the true axis
  *lines*, |(p2 - p1) . (a1 x a2)| / |a1 x a2|, and for (nearly) parallel axes the distance
  from p2 to line 1 — never the distance between the two stored pivot points, which may
  slide along the axis;
- **joint-state error**: |q_pred - q_true|, degrees for revolute joints, NOCS units (and
  metres) for prismatic ones. Both values are measured from the category's zero (0 = closed
  lid); values stored relative to the canonical articulation differ from those by the same
  canonical value, so the difference is taken directly.

:func:`score_joints` applies them to one sample's predicted and true joints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from datagen.frames import JointLabel

#: Below this |a1 x a2| (unit axes: the sine of the angle between them, ~0.0006 degrees) two
#: axes count as parallel, and the pivot error is the distance from p2 to line 1: the
#: skew-line formula divides by the sine and loses all precision there.
PARALLEL_SINE = 1e-8


@dataclass(frozen=True)
class JointError:
    """One joint's errors: axis_deg (degrees); pivot (NOCS units, None for prismatic joints);
    state (degrees for revolute, NOCS units for prismatic; None where no value was predicted);
    state_m (metres, prismatic joints only)."""

    type: str
    axis_deg: float
    pivot: float | None
    state: float | None
    state_m: float | None = None

    def to_dict(self) -> dict:
        return {"type": self.type, "axis_deg": self.axis_deg, "pivot": self.pivot, "state": self.state,
                "state_m": self.state_m}


def _unit(vector, name: str) -> np.ndarray:
    vector = np.asarray(vector, dtype=np.float64)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"expected {name} of shape (3,) with finite values, got {vector!r}")
    norm = np.linalg.norm(vector)
    if norm == 0:
        raise ValueError(f"{name} has zero length")
    return vector / norm


def axis_error_deg(axis_pred, axis_true) -> float:
    """Angle in degrees (0..90) between the two axes' lines: arccos(|a_pred . a_true|)."""
    cosine = abs(float(np.dot(_unit(axis_pred, "axis_pred"), _unit(axis_true, "axis_true"))))
    return math.degrees(math.acos(min(1.0, cosine)))


def line_distance(pivot1, axis1, pivot2, axis2) -> float:
    """Distance (same units as the pivots) between the lines ``pivot1 + t axis1`` and ``pivot2 + s axis2``."""
    p1 = np.asarray(pivot1, dtype=np.float64)
    p2 = np.asarray(pivot2, dtype=np.float64)
    a1, a2 = _unit(axis1, "axis1"), _unit(axis2, "axis2")
    cross = np.cross(a1, a2)
    sine = np.linalg.norm(cross)
    if sine < PARALLEL_SINE:
        return float(np.linalg.norm(np.cross(p2 - p1, a1)))
    return float(abs(np.dot(p2 - p1, cross)) / sine)


def state_error(value_pred: float, value_true: float, joint_type: str) -> float:
    """|q_pred - q_true| of values in radians (revolute: returned in degrees) or NOCS units (prismatic)."""
    difference = abs(float(value_pred) - float(value_true))
    if joint_type == "revolute":
        return math.degrees(difference)
    if joint_type == "prismatic":
        return difference
    raise ValueError(f"Unknown joint type {joint_type!r}. Valid values are: prismatic, revolute")


def score_joints(predicted: Sequence[JointLabel], values: Sequence[float] | None, truth: Sequence[JointLabel],
                 true_values: Sequence[float], diagonal: float) -> dict[str, JointError]:
    """Errors of each true joint (name -> :class:`JointError`, in the category's joint order).

    predicted / truth: joints at the canonical articulation, NOCS frame, matched by order;
    values / true_values: (J,) the first view's joint values relative to canonical (radians /
    NOCS units; ``values`` None: the method estimated none); diagonal: the instance's bounding-box
    diagonal in metres (NOCS unit -> metres for prismatic states).
    """
    if len(predicted) != len(truth):
        raise ValueError(f"expected {len(truth)} predicted joint(s) ({', '.join(j.name for j in truth)}), "
                         f"got {len(predicted)}")
    if values is not None and len(values) != len(truth):
        raise ValueError(f"expected {len(truth)} predicted joint value(s), got {len(values)}")
    out = {}
    for k, (pred, true) in enumerate(zip(predicted, truth, strict=True)):
        revolute = true.type == "revolute"
        state = None if values is None else state_error(values[k], true_values[k], true.type)
        out[true.name] = JointError(
            true.type, axis_error_deg(pred.axis, true.axis),
            line_distance(true.pivot, true.axis, pred.pivot, pred.axis) if revolute else None,
            state, None if revolute or state is None else state * float(diagonal))
    return out
