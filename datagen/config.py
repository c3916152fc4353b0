"""The typed, saved configuration of a ``datagen render`` run.

Everything that changes a single output array is in :class:`RenderConfig`; its
hash identifies a dataset (a second run into the same folder with another hash
refuses unless ``--overwrite``). Options that do not change outputs (workers,
progress bars, shard selection) are not part of it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

FORMAT_VERSION = "1.0"

#: ``RenderConfig.compression`` -> h5py filters of the image arrays (one chunk per view); every one
#: is built into h5py (lzf is h5py's own filter: outside Python, HDF5 tools need its plugin; gzip
#: and shuffle are standard HDF5). Measured on oven views at 320x240 (write ms / kB per view,
#: 1613 kB raw): none 0.7 / 1613, lzf 2.5 / 269, shuffle-lzf 2.7 / 187, gzip (level 4) 7.0 / 179,
#: shuffle-gzip1 4.5 / 151; szip (built in too) 2.7 / 414 was left out. Shuffle regroups the bytes of
#: the float arrays (depth, NOCS, NAOCS) so that their mostly-equal high bytes compress; it does
#: nothing to uint8 arrays.
COMPRESSION_FILTERS = {
    "shuffle-lzf": {"compression": "lzf", "shuffle": True},
    "lzf": {"compression": "lzf"},
    "shuffle-gzip1": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
    "gzip": {"compression": "gzip"},
    "none": {},
}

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
    compression: str = "shuffle-lzf"   # a key of COMPRESSION_FILTERS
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
        if self.compression not in COMPRESSION_FILTERS:
            raise ValueError(f"Unknown compression {self.compression!r}. Valid values are: "
                             f"{', '.join(COMPRESSION_FILTERS)}")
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
