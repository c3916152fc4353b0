"""Seeds derived from (global seed, category, instance, pose, view).

Every random choice in the project takes a ``numpy.random.Generator`` made here,
so any single item can be regenerated alone and results never depend on the
order or the number of worker processes.
"""

from __future__ import annotations

import zlib

import numpy as np


def _word(key: int | str) -> int:
    if isinstance(key, str):
        # crc32, not hash(): Python salts str hashes per process.
        return zlib.crc32(key.encode("utf-8"))
    if isinstance(key, bool | np.bool_) or int(key) != key or key < 0:
        raise ValueError(f"seed keys must be non-negative integers or strings, got {key!r}")
    return int(key)


def derive_seed(seed: int, *keys: int | str) -> int:
    """A 63-bit integer seed for the item named by ``keys`` under global ``seed``."""
    sequence = np.random.SeedSequence([_word(seed), *(_word(k) for k in keys)])
    return int(sequence.generate_state(2, dtype=np.uint32).astype(np.uint64) @ np.array([1 << 31, 1], dtype=np.uint64))


def rng_for(seed: int, *keys: int | str) -> np.random.Generator:
    """A generator for the item named by ``keys``; see :func:`derive_seed`."""
    return np.random.default_rng(derive_seed(seed, *keys))
