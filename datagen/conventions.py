"""Source assets in their category's conventions: the same frame and joint zero for every asset.

A real asset (a PartNet-Mobility folder, any URDF) comes in its author's conventions: its object
frame may have another axis up (PartNet-Mobility: +z up, -x front below the root link ``base``),
its joint value 0 need not be the category's zero (a laptop lid's closed state sits at a limit
anywhere in [-105, +27] deg), and its axis may point either way. ``shared/METHOD.md`` requires
that data from every asset of a category mean the same thing, so before any map is computed
:func:`conform` turns the loaded object into the category's conventions:

1. **Joints** are re-zeroed and re-signed (:meth:`ArticulatedObject.rezeroed`): value 0 becomes
   the category's zero (``closed``: ``"lower"``, ``"upper"`` or a native value) and values grow
   in the opening direction (``opens``: +1 or -1; default: away from the closed limit).
2. **The frame** is rotated so that the asset's ``up`` and ``front`` axes land on the category's.

Both come from the asset's mapping (:class:`Convention`); a procedural asset is already in its
category's conventions (the identity). Category ranges then convert to native values by the
category's unit alone, clipped to the asset's limits (``datagen.categories.JointRange``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from datagen.articulated import ArticulatedObject
from datagen.frames import AXIS_VECTORS, canonical_rotation

__all__ = ["Convention", "JointConvention", "conform", "parse_convention"]

#: ``closed`` values that name one of the joint's limits.
LIMIT_NAMES = ("lower", "upper")
#: How far (radians or metres) a ``closed`` value may sit outside the joint's limits.
LIMIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class JointConvention:
    """How one asset joint's native values map to the category's.

    closed: ``"lower"``, ``"upper"`` or the native value (radians / metres) that is the
        category's zero (e.g. the closed lid).
    opens: +1 when native values grow as the part opens, -1 when they shrink; ``None``:
        away from the closed limit (+1 for ``"lower"`` and for a value, -1 for ``"upper"``).
    """

    closed: str | float = 0.0
    opens: int | None = None

    @property
    def sign(self) -> int:
        if self.opens is not None:
            return self.opens
        return -1 if self.closed == "upper" else 1

    def zero(self, lower: float, upper: float) -> float:
        """The native value that is the category's zero, for an asset joint with these limits."""
        if self.closed == "lower":
            return lower
        if self.closed == "upper":
            return upper
        return float(self.closed)

    def to_dict(self) -> dict:
        return {"closed": self.closed, "opens": self.sign}


@dataclass(frozen=True)
class Convention:
    """An asset's own conventions (see the module docstring).

    up, front: the asset's object-frame axes (``+x`` ... ``-z``) that point up / to the front of
        the object; ``None`` = the category's own (no rotation).
    joints: category joint name -> :class:`JointConvention` (missing: closed at 0, opens +1).
    """

    up: str | None = None
    front: str | None = None
    joints: Mapping[str, JointConvention] = field(default_factory=dict)

    def joint(self, name: str) -> JointConvention:
        return self.joints.get(name, JointConvention())

    @property
    def is_default(self) -> bool:
        return self.up is None and self.front is None and not self.joints

    def to_dict(self) -> dict:
        return {"up": self.up, "front": self.front,
                "joints": {name: j.to_dict() for name, j in self.joints.items()}}


def parse_convention(mapping: Mapping, label: str) -> Convention:
    """The :class:`Convention` of a mapping dict (``"up"``, ``"front"`` and the table form of
    ``"joints"`` entries: ``{"joint": URDF name, "closed": ..., "opens": ...}``).

    Raises ``ValueError`` naming ``label`` and the field for a malformed entry.
    """
    axes = {}
    for key in ("up", "front"):
        value = mapping.get(key)
        if value is not None and value not in AXIS_VECTORS:
            raise ValueError(f'{label}: "{key}": expected one of {", ".join(AXIS_VECTORS)}, got {value!r}')
        axes[key] = value
    if (axes["up"] is None) != (axes["front"] is None):
        raise ValueError(f'{label}: "up" and "front" go together; got up={axes["up"]!r}, front={axes["front"]!r}')
    if axes["up"] is not None and axes["up"][1] == axes["front"][1]:
        raise ValueError(f'{label}: "front": expected an axis other than up ({axes["up"]}), got {axes["front"]!r}')
    joints = {}
    for name, entry in (mapping.get("joints") or {}).items():
        if not isinstance(entry, Mapping):
            continue  # the plain form: just the URDF joint's name
        where = f'{label}: joints["{name}"]'
        closed = entry.get("closed", 0.0)
        if isinstance(closed, bool) or not (closed in LIMIT_NAMES or isinstance(closed, int | float)):
            raise ValueError(f'{where}: "closed": expected "lower", "upper" or a number, got {closed!r}')
        if isinstance(closed, int | float) and not math.isfinite(closed):
            raise ValueError(f'{where}: "closed": expected a finite number, got {closed!r}')
        opens = entry.get("opens")
        if opens is not None and (isinstance(opens, bool) or opens not in (1, -1, "+", "-")):
            raise ValueError(f'{where}: "opens": expected +1 or -1 (or "+" / "-"), got {opens!r}')
        opens = {"+": 1, "-": -1}.get(opens, opens)
        joints[name] = JointConvention(closed if isinstance(closed, str) else float(closed), opens)
    return Convention(axes["up"], axes["front"], joints)


def frame_rotation(convention: Convention, up: str, front: str) -> np.ndarray:
    """(3, 3) rotation from the asset's object frame to one whose ``up``/``front`` are the
    category's (identity when the convention names no axes)."""
    if convention.up is None:
        return np.eye(3)
    return canonical_rotation(up, front).T @ canonical_rotation(convention.up, convention.front)


def conform(obj: ArticulatedObject, up: str, front: str, convention: Convention | None = None,
            where: str | None = None) -> ArticulatedObject:
    """``obj`` in its category's conventions: joint 0 = the category's zero, values growing as
    the part opens, the category's ``up``/``front`` axes (see the module docstring).

    convention: the asset's (default: ``obj.metadata["convention"]``, else the identity).
    The result's ``metadata["convention"]`` records what was applied: the asset's axes, the
    rotation, and per joint the native zero and sign. Raises ``ValueError`` naming ``where``
    (default: the asset's source) when a zero lies outside the joint's limits.
    """
    if convention is None:
        convention = obj.metadata.get("convention") or Convention()
    if not isinstance(convention, Convention):
        raise TypeError(f"expected a Convention, got {type(convention).__name__}")
    where = where or str(obj.source or obj.name)
    zeros, signs, applied = [], [], {}
    for joint in obj.joints:
        rule = convention.joint(joint.name)
        zero = rule.zero(joint.lower, joint.upper)
        if not math.isfinite(zero):
            raise ValueError(f'{where}: joint "{joint.source or joint.name}": closed = {rule.closed!r} is not a '
                             "finite limit (the joint is unlimited); give the closed value as a number")
        if joint.limited and not joint.lower - LIMIT_TOLERANCE <= zero <= joint.upper + LIMIT_TOLERANCE:
            raise ValueError(f'{where}: joint "{joint.source or joint.name}": closed value {zero:.6g} is outside the '
                             f"joint's limits [{joint.lower:.6g}, {joint.upper:.6g}]")
        zeros.append(zero)
        signs.append(rule.sign)
        applied[joint.name] = {"urdf_joint": joint.source, "native_zero": zero, "sign": rule.sign,
                               "native_limits": [joint.lower, joint.upper]}
    rotation = frame_rotation(convention, up, front)
    result = obj
    if any(z != 0.0 for z in zeros) or any(s != 1 for s in signs):
        result = result.rezeroed(zeros, signs)
    if not np.allclose(rotation, np.eye(3)):
        result = result.rotated(rotation)
    metadata = dict(result.metadata)
    metadata["convention"] = convention
    metadata["conversion"] = {"asset_up": convention.up or up, "asset_front": convention.front or front,
                              "rotation": rotation.round(12).tolist(), "joints": applied}
    return ArticulatedObject(result.name, result.parts, result.joints, result.source, metadata)
