"""Procedural articulated objects: a registry of generators, one module per category.

A generator is a function ``build(rng: numpy.random.Generator, name: str) -> AssetSpec``
registered with :func:`register_generator`. An instance is a pure function of
(category, instance index, seed): see :func:`build_instance`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec, write_asset
from datagen.seeding import rng_for

__all__ = [
    "AssetSpec", "JointSpec", "PartSpec", "write_asset",
    "register_generator", "get_generator", "generator_names", "build_instance",
]

Generator = Callable[[np.random.Generator, str], AssetSpec]
_GENERATORS: dict[str, Generator] = {}

#: Modules that register generators when imported (one per category family).
_MODULES = ("laptop", "oven", "eyeglasses", "drawer_cabinet", "washing_machine", "storage_box", "box_lid")


def register_generator(name: str) -> Callable[[Generator], Generator]:
    """Decorator registering a generator under ``name``; a duplicate name raises."""

    def decorate(fn: Generator) -> Generator:
        if name in _GENERATORS:
            raise ValueError(f"procedural generator {name!r} is already registered")
        _GENERATORS[name] = fn
        return fn

    return decorate


def _load_all() -> None:
    for module in _MODULES:
        try:
            importlib.import_module(f"datagen.procedural.{module}")
        except ModuleNotFoundError as error:
            if error.name != f"datagen.procedural.{module}":
                raise


def generator_names() -> list[str]:
    _load_all()
    return sorted(_GENERATORS)


def get_generator(name: str) -> Generator:
    _load_all()
    if name not in _GENERATORS:
        raise ValueError(f"Unknown procedural generator {name!r}. Valid values are: {', '.join(sorted(_GENERATORS))}")
    return _GENERATORS[name]


def build_instance(generator: str, index: int, seed: int = 0) -> AssetSpec:
    """The ``index``-th instance of ``generator`` under ``seed`` (deterministic)."""
    if index < 0:
        raise ValueError(f"instance index must be >= 0, got {index}")
    rng = rng_for(seed, "asset", generator, index)
    return get_generator(generator)(rng, f"{generator}_{index:05d}")
