"""An analytic test object: a plain box with a plain lid hinged on its back top edge.

Exact boxes make every ground truth checkable by hand (NOCS, occupancy, hinge
position), so the render tests use it through a test-only category manifest.
"""

from __future__ import annotations

import numpy as np
import trimesh

from datagen.procedural import register_generator
from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec

#: Gap between the box top and the closed lid, metres (keeps the parts disjoint).
LID_GAP = 0.002


def box_lid_geometry(rng: np.random.Generator) -> dict:
    """Sampled sizes (metres): box width/height/depth and lid thickness."""
    return {"width": float(rng.uniform(0.3, 0.5)), "height": float(rng.uniform(0.1, 0.2)),
            "depth": float(rng.uniform(0.2, 0.35)), "lid": float(rng.uniform(0.01, 0.03))}


@register_generator("box_lid")
def build_box_lid(rng: np.random.Generator, name: str) -> AssetSpec:
    g = box_lid_geometry(rng)
    w, h, d, t = g["width"], g["height"], g["depth"], g["lid"]
    body = trimesh.creation.box((w, h, d))
    body.apply_translation((0, h / 2, 0))
    lid = trimesh.creation.box((w, t, d))
    lid.apply_translation((0, h + LID_GAP + t / 2, 0))
    hinge = (0.0, h + LID_GAP, -d / 2)
    joint = JointSpec("lid", "revolute", "box", "lid", hinge, (-1.0, 0.0, 0.0), 0.0, 2.0)
    return AssetSpec(name, "box_lid", [PartSpec("box", body), PartSpec("lid", lid)], [joint], g)
