"""The registry of baseline methods (no torch import: command-line tools read it before torch loads)."""

from __future__ import annotations

from dataclasses import dataclass

#: Which occupancy a method learns and which shape its meshes show.
TARGETS = ("canonical", "posed")


@dataclass(frozen=True)
class OccNetMethod:
    """A registered OccNet variant: ``target`` is which occupancy supervises it and which
    shape its meshes show: "canonical" (canonical articulation, padded NOCS cube) or
    "posed" (the first input view's articulation, the category's posed volume)."""

    name: str
    target: str
    description: str


METHODS: dict[str, OccNetMethod] = {}


def register_method(method: OccNetMethod) -> OccNetMethod:
    """Add ``method`` to :data:`METHODS`; a duplicate name or an unknown target raises ValueError."""
    if method.name in METHODS:
        raise ValueError(f"method {method.name!r} is already registered")
    if method.target not in TARGETS:
        raise ValueError(f"Unknown method target {method.target!r}. Valid values are: {', '.join(TARGETS)}")
    METHODS[method.name] = method
    return method


def get_method(name: str) -> OccNetMethod:
    """The registered method ``name``; an unknown name lists the valid ones."""
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"Unknown method {name!r}. Valid values are: {', '.join(METHODS)}") from None


register_method(OccNetMethod("occnet-c", "canonical", "OccNet supervised with the canonical-articulation shape"))
register_method(OccNetMethod("occnet-f", "posed", "OccNet supervised with the shape in the first view's articulation"))
