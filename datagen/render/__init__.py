"""Renderer backends behind one interface, registered by name.

A renderer has ``load(part_meshes)``, ``render(part_poses, camera, appearance,
nocs_from_world=None, naocs_from_nocs=None) -> RenderedView`` (a backend may draw the
NOCS/NAOCS maps from those transforms, or leave them to :func:`datagen.nocs.nocs_maps`)
and ``close()``; see :mod:`datagen.render.base` for frames.
"""

from __future__ import annotations

import importlib

#: name -> "module:Class", imported only when asked for (SAPIEN is an optional extra).
RENDERERS = {
    "pyrender": "datagen.render.pyrender_backend:PyrenderRenderer",
    "sapien": "datagen.render.sapien_backend:SapienRenderer",
}


def renderer_names() -> list[str]:
    return sorted(RENDERERS)


def make_renderer(name: str, width: int, height: int, antialias: bool = False):
    """A new renderer ``name`` for ``width`` x ``height`` images (``antialias``: 4x MSAA colour, pyrender only)."""
    if name not in RENDERERS:
        raise ValueError(f"Unknown renderer {name!r}. Valid values are: {', '.join(renderer_names())}")
    module, cls = RENDERERS[name].split(":")
    renderer = getattr(importlib.import_module(module), cls)
    if name == "pyrender":
        return renderer(width, height, samples=4 if antialias else 1)
    if antialias:
        raise ValueError(f"antialias is a pyrender option, got renderer {name!r}")
    return renderer(width, height)
