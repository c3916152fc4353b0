"""The typed, saved configuration of a ``datagen render`` run.

Everything that changes a single output array is in :class:`RenderConfig`; its
hash identifies a dataset (a second run into the same folder with another hash
refuses unless ``--overwrite``). Options that do not change outputs (workers,
progress bars, shard selection) are not part of it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

FORMAT_VERSION = "1.0"

#: ``RenderConfig.compression`` names, each a set of HDF5 filters of the image arrays (one chunk
#: per view; :func:`image_filters` gives h5py's arguments). Measured on oven views at 320x240
#: (write / read ms per view, kB per view, one process, 1613 kB raw; 2026-12-21): blosc-lz4
#: 1.1 / 0.6 / 175, blosc-zstd1 2.6 / 1.6 / 138, shuffle-lzf 4.6 / 3.1-7.5 / 185, lzf 6.5 / 3.1 /
#: 266, shuffle-gzip1 5.9 / 2.6 / 149, none 0.9 / 0.6 / 1613; also tried: Blosc's blosclz (1.9 ms,
#: 172 kB), lz4hc (2.8 ms, 169 kB) and lz4 at level 9 (1.3 ms, 170 kB), Blosc2 with lz4 (2.4 ms,
#: 184 kB), bitshuffle + lz4 (1.8 ms, 244 kB), szip (2.7 ms, 414 kB). Shuffle regroups the bytes of
#: the float arrays (depth, NOCS, NAOCS) so that their mostly-equal high bytes compress; it does
#: nothing to uint8 arrays. Blosc (filter 32001) comes from ``hdf5plugin``, which every reader of
#: this package imports; plain h5py needs ``import hdf5plugin`` first, HDF5 tools outside Python
#: its plugin (e.g. Debian's hdf5-filter-plugin-blosc-serial). lzf is h5py's own filter (outside
#: Python, HDF5's lzf plugin); shuffle and gzip are standard HDF5.
COMPRESSIONS = ("blosc-lz4", "blosc-zstd1", "shuffle-lzf", "lzf", "shuffle-gzip1", "gzip", "none")
_BUILT_IN_FILTERS = {
    "shuffle-lzf": {"compression": "lzf", "shuffle": True},
    "lzf": {"compression": "lzf"},
    "shuffle-gzip1": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
    "gzip": {"compression": "gzip"},
    "none": {},
}
_BLOSC = {"blosc-lz4": ("lz4", 5), "blosc-zstd1": ("zstd", 1)}  # codec, level; byte shuffle


def image_filters(compression: str) -> Mapping:
    """h5py ``create_dataset`` keyword arguments of the compression named ``compression``
    (:data:`COMPRESSIONS`)."""
    if compression in _BLOSC:
        import hdf5plugin  # the filter's library, imported (with h5py) only when a dataset is written

        codec, level = _BLOSC[compression]
        return hdf5plugin.Blosc(cname=codec, clevel=level, shuffle=hdf5plugin.Blosc.SHUFFLE)
    if compression not in _BUILT_IN_FILTERS:
        raise ValueError(f"Unknown compression {compression!r}. Valid values are: {', '.join(COMPRESSIONS)}")
    return _BUILT_IN_FILTERS[compression]

#: Version of the procedural geometry, part of every config hash so that a cached dataset is never
#: reused across a change of what the generators build. Bump it whenever a generator, or the
#: solid-modelling library under them, changes an output mesh.
#: 1: manifold3d 3.x. 2: manifold3d 4.x: the same solids to float32 precision (bounds within 2e-8 m,
#: volumes within 2e-7 relative) but triangulated differently (up to 12% more or fewer faces), so
#: rendered arrays differ in the last bits.
GEOMETRY_VERSION = 2


@dataclass(frozen=True)
class OccupancyConfig:
    """Occupancy samples per shape (canonical per instance, posed per pose)."""

    near: int = 24576          # points near the surface, half at sigma_far and half at sigma_near
    uniform: int = 8192        # uniform points in the shape's volume
    surface: int = 4096        # surface points with normals
    sigma_far: float = 0.1     # NOCS units
    sigma_near: float = 0.01   # NOCS units
    padding: float = 0.05      # canonical volume = [-padding, 1 + padding]^3, NOCS units


@dataclass(frozen=True)
class SceneConfig:
    """Randomisation of poses and views (angles in degrees, lengths in bbox diagonals)."""

    yfov_deg: float = 45.0                      # vertical field of view
    scale_range: tuple[float, float] = (0.8, 1.2)   # per-axis scale augmentation; (1, 1) disables
    tilt_deg: float = 5.0                       # max object tilt away from upright
    translation: float = 0.1                    # max object translation per axis
    look_jitter: float = 0.05                   # std of the look-at point jitter
    gamma_range: tuple[float, float] = (0.7, 1.5)
    textured_background: float = 0.5           # probability of a procedural background texture


@dataclass(frozen=True)
class RenderConfig:
    """categories: names; poses/views per instance/pose; instance counts per split (None =
    the category's default); width x height pixels; renderer name; source/mapping: real URDF
    assets (a .urdf file, an asset folder or a folder of them) and an optional mapping file
    (None = procedural); derived_category: the category table derived from ``source`` when no
    category was given (``datagen.sources.derive_category``)."""

    categories: tuple[str, ...]
    poses: int = 20
    views: int = 8
    train_instances: int | None = None
    test_instances: int | None = None
    width: int = 320
    height: int = 240
    seed: int = 0
    renderer: str = "pyrender"
    source: str | None = None
    mapping: str | None = None
    derived_category: dict | None = None   # a category table derived from a --source URDF (no --category)
    instances_per_shard: int = 4
    compression: str = "blosc-lz4"     # one of COMPRESSIONS
    # 4x MSAA colour (pyrender only): a second, shaded draw per view, about 1.7x the render time;
    # depth, masks, part ids and NOCS/NAOCS stay centre-sampled and identical either way
    antialias: bool = False
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)

    def __post_init__(self) -> None:
        for name in ("poses", "views", "width", "height", "instances_per_shard"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("train_instances", "test_instances"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"Unknown compression {self.compression!r}. Valid values are: {', '.join(COMPRESSIONS)}")
        if self.antialias and self.renderer != "pyrender":
            raise ValueError(f"antialias is a pyrender option, got renderer {self.renderer!r}")
        if not self.categories:
            raise ValueError("at least one category is needed")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> RenderConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown render config field(s) {sorted(unknown)}; valid fields are {sorted(known)}")
        data = dict(data)
        data["categories"] = tuple(data["categories"])
        data["occupancy"] = OccupancyConfig(**data.get("occupancy", {}))
        scene = dict(data.get("scene", {}))
        for key in ("scale_range", "gamma_range"):
            if key in scene:
                scene[key] = tuple(scene[key])
        data["scene"] = SceneConfig(**scene)
        return cls(**data)

    @property
    def hash(self) -> str:
        """sha256 (first 16 hex digits) of the canonical JSON of this config and the versions of
        the format and of the procedural geometry."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=str)
        return hashlib.sha256(f"{FORMAT_VERSION}:{GEOMETRY_VERSION}:{text}".encode()).hexdigest()[:16]


def load_recipe(name_or_path: str) -> dict:
    """A dataset recipe (``manifests/datasets/<name>.toml`` or a path) as config fields."""
    from datagen.categories import manifests_dir

    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    path = Path(name_or_path)
    if not path.suffix:
        path = manifests_dir() / "datasets" / f"{name_or_path}.toml"
    if not path.exists():
        valid = sorted(p.stem for p in (manifests_dir() / "datasets").glob("*.toml"))
        raise ValueError(f"Unknown recipe {name_or_path!r}. Valid values are: {', '.join(valid)}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from error
    known = {f.name for f in fields(RenderConfig)}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {sorted(unknown)}; valid fields are {sorted(known)}")
    return data
