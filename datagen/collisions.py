"""Cheap interpenetration tests between the parts of an articulated object.

Used to reject joint samples where parts pass through each other (two folded
eyeglasses temples crossing, a drawer inside a door). Each part carries a fixed
set of surface probe points; for a configuration, the probes of every part are
moved into every other part's zero-configuration frame and tested for being
inside it (:func:`datagen.occupancy.prepare_inside`, prepared once per part),
so no mesh is copied or re-posed. Contact that already exists in the reference
configuration (real assets often touch or overlap slightly at rest) is allowed.
"""

from __future__ import annotations

import numpy as np

from datagen.articulated import ArticulatedObject
from datagen.occupancy import prepare_inside, sample_surface

#: Surface probes per part: resolves overlaps of ~1% of a part's area.
PROBES_PER_PART = 300
#: Extra fraction of a part's probes that may lie inside another part beyond the reference pose.
PENETRATION_TOLERANCE = 0.01


class CollisionProbe:
    """Interpenetration of ``obj``'s parts relative to a ``reference`` configuration."""

    def __init__(self, obj: ArticulatedObject, reference, rng: np.random.Generator,
                 probes_per_part: int = PROBES_PER_PART):
        self.obj = obj
        self.probes = [sample_surface(p.mesh, probes_per_part, rng)[0] if len(p.mesh.faces) else np.zeros((0, 3))
                       for p in obj.parts]
        self.inside = [prepare_inside(p.mesh) for p in obj.parts]  # once per part, zero-configuration frame
        self.baseline = self.penetration(reference)

    def penetration(self, values) -> np.ndarray:
        """(P, P) fraction of part i's probes inside part j at joint ``values`` (diagonal 0)."""
        transforms = self.obj.part_transforms(values)
        inverse = np.linalg.inv(transforms)
        n = len(self.obj.parts)
        result = np.zeros((n, n))
        for i in range(n):
            if len(self.probes[i]) == 0:
                continue
            posed = self.probes[i] @ transforms[i][:3, :3].T + transforms[i][:3, 3]
            for j in range(n):
                if i == j:
                    continue
                local = posed @ inverse[j][:3, :3].T + inverse[j][:3, 3]
                result[i, j] = self.inside[j](local).mean()
        return result

    def collides(self, values) -> bool:
        return bool(np.any(self.penetration(values) > self.baseline + PENETRATION_TOLERANCE))
