"""Renderer backends behind one interface, registered by name.

A renderer has ``load(part_meshes)``, ``render(part_poses, camera, appearance) ->
RenderedView`` and ``close()``; see :mod:`datagen.render.base` for frames.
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


def make_renderer(name: str, width: int, height: int):
    """A new renderer ``name`` for ``width`` x ``height`` images."""
    if name not in RENDERERS:
        raise ValueError(f"Unknown renderer {name!r}. Valid values are: {', '.join(renderer_names())}")
    module, cls = RENDERERS[name].split(":")
    return getattr(importlib.import_module(module), cls)(width, height)
