"""Writing URDF: the XML of joints and their numbers, shared by every package that writes one.

Procedural assets (``datagen.procedural.asset.write_asset``) and re-posable reconstructions
(``strobenet.mesh``) both write URDFs; numbers are written as the shortest repr that round-trips
exactly, so a written limit contains a manifest's range to the last bit and files are
byte-identical for identical inputs.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

__all__ = ["urdf_joint", "urdf_number", "urdf_vector"]


def urdf_number(x: float) -> str:
    """URDF numbers: shortest repr that round-trips exactly (limits must contain the
    manifest's ranges to the last bit: 90 degrees written as 1.5707963 would not)."""
    return repr(float(x))


def urdf_vector(v) -> str:
    return " ".join(urdf_number(x) for x in v)


def urdf_joint(name: str, type_: str, parent: str, child: str, origin, axis, lower: float, upper: float
               ) -> list[str]:
    """The lines of one URDF ``<joint>``: ``origin`` (3,) the child frame in the parent's (identity
    rotation), ``axis`` (3,) normalised here, limits in the joint's unit (radians / metres)."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / max(np.linalg.norm(axis), 1e-12)
    return [
        f'  <joint name={quoteattr(name)} type="{type_}">',
        f"    <parent link={quoteattr(parent)}/>",
        f"    <child link={quoteattr(child)}/>",
        f'    <origin xyz="{urdf_vector(origin)}" rpy="0 0 0"/>',
        f'    <axis xyz="{urdf_vector(axis)}"/>',
        f'    <limit lower="{urdf_number(lower)}" upper="{urdf_number(upper)}" effort="10" velocity="1"/>',
        "  </joint>",
    ]
