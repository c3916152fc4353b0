"""Read a ``datagen render`` dataset: the manifest, instances, views, and multi-view training items.

The layout is the one of ``datagen/dataset_card.md``. Three layers, numpy only
(``torch.utils.data.DataLoader`` turns the numpy arrays of :class:`MultiViewDataset`
items into tensors itself, so torch is never imported here):

- :func:`open_dataset` reads and validates ``manifest.json`` into a :class:`Dataset`
  (categories, splits, instances and the shard holding each).
- :class:`InstanceRecord` gives lazy access to one instance's stored arrays, as stored
  (dtypes of the card): ``view(t, v)``, ``pose(t)``, ``joint_labels(t)``,
  ``occupancy(t)``, ``part_meshes()``, ``nocs_frame``.
- :class:`MultiViewDataset` is a map-style dataset of Q-view items for training and
  evaluation, converted to network dtypes (float32, int64, channels first).

HDF5 files are opened lazily, at most one handle per shard per process, and
reopened after a fork (``os.getpid()`` is tracked), so a dataset may be handed to
DataLoader workers (fork or spawn) after it has been used in the parent.
Every h5py failure (truncated or corrupt shard, missing field) becomes a
:class:`DatasetError` naming the shard and the field.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter that blosc-* datasets are stored with)
import numpy as np

from datagen.frames import JointLabel, NocsFrame
from datagen.seeding import rng_for

MANIFEST_NAME = "manifest.json"
#: Major format versions this reader understands (``format_version`` "1.x").
SUPPORTED_MAJOR_VERSIONS = (1,)
#: Joint types as integers in :class:`MultiViewDataset` items (``joint_type``).
JOINT_TYPE_IDS = {"revolute": 0, "prismatic": 1}
#: ``views/<field>`` arrays with one entry per (pose, view).
VIEW_FIELDS = ("rgb", "depth", "mask", "part_ids", "nocs", "naocs", "intrinsics", "extrinsics",
               "joint_pivot_cam", "joint_axis_cam", "gamma", "seed")
#: ``poses/<field>`` arrays with one entry per pose (occupancy and surface samples aside).
POSE_FIELDS = ("joint_values", "joint_pivot", "joint_axis", "joint_value", "object_pose")


class DatasetError(ValueError):
    """A dataset is missing, malformed or corrupt; the message names the file and the field."""


class InstanceKey(NamedTuple):
    """One instance of a dataset: (category, split, name), e.g. ("laptop", "train", "train_00003")."""

    category: str
    split: str
    name: str

    def __str__(self) -> str:
        return f"{self.category}/{self.split}/{self.name}"


@dataclass(frozen=True)
class ShardInfo:
    """One shard as listed in the manifest. ``path`` is relative to the dataset root;
    ``views`` counts every (instance, pose, view) image in it; ``bytes``/``sha256`` of the file."""

    path: str
    category: str
    split: str
    instances: tuple[str, ...]
    poses: int
    views: int
    bytes: int
    sha256: str

    @property
    def views_per_pose(self) -> int:
        return self.views // max(len(self.instances) * self.poses, 1)


# ------------------------------------------------------------------ manifest
def _field(manifest_path: Path, table: Any, key: str, kind, expected: str, where: str = "") -> Any:
    if not isinstance(table, dict) or key not in table:
        raise DatasetError(f"{manifest_path}: field '{where}{key}': missing (expected {expected})")
    value = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        raise DatasetError(f"{manifest_path}: field '{where}{key}': expected {expected}, got {value!r}")
    return value


def _check_version(manifest_path: Path, version: str) -> None:
    try:
        major = int(str(version).split(".")[0])
    except ValueError:
        major = None
    if major not in SUPPORTED_MAJOR_VERSIONS:
        supported = ", ".join(f"{m}.x" for m in SUPPORTED_MAJOR_VERSIONS)
        raise DatasetError(f"{manifest_path}: field 'format_version': version {version!r} is not supported by "
                           f"this reader (supported: {supported}); update strobenet-toolkit or re-render")


def read_manifest(root: str | Path) -> dict:
    """``root/manifest.json`` parsed and checked field by field (see ``write_manifest`` in
    ``datagen/render/job.py``); raises :class:`DatasetError` naming the file and field."""
    path = Path(root) / MANIFEST_NAME
    if not Path(root).is_dir():
        raise DatasetError(f"{root}: not a folder")
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(f"{path}: not found; is {root} a datagen dataset? (the manifest is written last: "
                           "an unfinished render has none; run the same `datagen render` again)") from None
    except OSError as error:
        raise DatasetError(f"{path}: cannot read: {error.strerror}") from error
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as error:
        raise DatasetError(f"{path}: corrupt manifest, not valid JSON: {error}") from error
    if not isinstance(manifest, dict):
        raise DatasetError(f"{path}: corrupt manifest, expected a JSON object, got {type(manifest).__name__}")
    _check_version(path, _field(path, manifest, "format_version", str, "a version string such as '1.0'"))
    _field(path, manifest, "config_hash", str, "a hex string")
    config = _field(path, manifest, "config", dict, "the render config object")
    for key in ("width", "height", "poses", "views"):
        if _field(path, config, key, int, "a positive integer", "config.") < 1:
            raise DatasetError(f"{path}: field 'config.{key}': expected a positive integer, got {config[key]}")
    categories = _field(path, manifest, "categories", dict, "an object of categories")
    for name, info in categories.items():
        where = f"categories.{name}."
        _field(path, info, "parts", list, "a list of part names", where)
        for j, joint in enumerate(_field(path, info, "joints", list, "a list of joints", where)):
            _field(path, joint, "name", str, "a joint name", f"{where}joints[{j}].")
            _field(path, joint, "type", str, "a joint type", f"{where}joints[{j}].")
        for key in ("canonical_volume", "posed_volume"):
            box = _field(path, info, key, list, "[[x, y, z], [x, y, z]] low and high corners", where)
            try:
                low, high = np.asarray(box, dtype=np.float64)
                ok = low.shape == (3,) and bool(np.all(low < high))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise DatasetError(f"{path}: field '{where}{key}': expected [[x, y, z], [x, y, z]] with low < high, "
                                   f"got {box!r}")
    splits = _field(path, manifest, "splits", dict, "an object category -> split -> instance names")
    for name, table in splits.items():
        if name not in categories:
            raise DatasetError(f"{path}: field 'splits.{name}': category not in 'categories' "
                               f"({', '.join(categories)})")
        if not isinstance(table, dict) or not all(isinstance(v, list) for v in table.values()):
            raise DatasetError(f"{path}: field 'splits.{name}': expected an object split -> list of instance names")
    shards = _field(path, manifest, "shards", list, "a list of shards")
    for i, shard in enumerate(shards):
        where = f"shards[{i}]."
        _field(path, shard, "path", str, "a path relative to the dataset root", where)
        _field(path, shard, "category", str, "a category name", where)
        _field(path, shard, "split", str, "a split name", where)
        _field(path, shard, "instances", list, "a list of instance names", where)
        for key in ("poses", "views", "bytes"):
            if _field(path, shard, key, int, "a non-negative integer", where) < 0:
                raise DatasetError(f"{path}: field '{where}{key}': expected a non-negative integer, got {shard[key]}")
        _field(path, shard, "sha256", str, "a sha256 hex digest", where)
        if shard["category"] not in categories:
            raise DatasetError(f"{path}: field '{where}category': {shard['category']!r} is not in 'categories' "
                               f"({', '.join(categories)})")
        if Path(shard["path"]).is_absolute() or ".." in Path(shard["path"]).parts:
            raise DatasetError(f"{path}: field '{where}path': expected a path inside the dataset, got {shard['path']!r}")
    return manifest


def open_dataset(root: str | Path) -> Dataset:
    """The dataset in folder ``root`` (reads and validates its manifest; opens no shard)."""
    return Dataset(root)


# ------------------------------------------------------------------ shards
class _ShardFiles:
    """Open h5py files by path: at most one handle per shard per process, opened on first use."""

    def __init__(self) -> None:
        self._files: dict[Path, h5py.File] = {}
        self._pid = os.getpid()

    def get(self, path: Path) -> h5py.File:
        if self._pid != os.getpid():
            # Forked child: never use the parent's HDF5 handles; forget them and reopen here.
            self._files = {}
            self._pid = os.getpid()
        handle = self._files.get(path)
        if handle is None:
            if not path.exists():
                raise DatasetError(f"{path}: shard listed in the manifest is missing")
            try:
                handle = h5py.File(path, "r")
                complete = bool(handle.attrs.get("complete", False))
            except (OSError, KeyError, RuntimeError) as error:
                raise DatasetError(f"{path}: cannot read shard (truncated or corrupt? run `datagen verify`): "
                                   f"{error}") from error
            if not complete:
                handle.close()
                raise DatasetError(f"{path}: shard is not complete (attribute 'complete' is not True)")
            self._files[path] = handle
        return handle

    def close(self) -> None:
        if self._pid == os.getpid():
            for handle in self._files.values():
                handle.close()
        self._files = {}

    # Handles never travel to another process (DataLoader workers with spawn pickle the dataset).
    def __getstate__(self) -> dict:
        return {}

    def __setstate__(self, state: dict) -> None:
        self.__init__()


@contextmanager
def _shard_errors(shard: Path, what: str) -> Iterator[None]:
    """Turn h5py's errors while reading ``what`` of ``shard`` into a :class:`DatasetError`."""
    try:
        yield
    except DatasetError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as error:
        raise DatasetError(f"{shard}: {what}: cannot read ({type(error).__name__}: {error}); "
                           "the shard may be truncated or corrupt, run `datagen verify`") from error


def _strings(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in np.atleast_1d(values)]


# ------------------------------------------------------------------ dataset
class Dataset:
    """A rendered dataset: its manifest and lazy access to its instances.

    root: the dataset folder (holding ``manifest.json``).
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.manifest = read_manifest(self.root)
        self.shards = tuple(ShardInfo(s["path"], s["category"], s["split"], tuple(s["instances"]), s["poses"],
                                      s["views"], s["bytes"], s["sha256"]) for s in self.manifest["shards"])
        self._shard_of: dict[InstanceKey, ShardInfo] = {}
        for shard in self.shards:
            for name in shard.instances:
                key = InstanceKey(shard.category, shard.split, name)
                if key in self._shard_of:
                    raise DatasetError(f"{self.manifest_path}: instance {key} is listed in two shards "
                                       f"({self._shard_of[key].path}, {shard.path})")
                self._shard_of[key] = shard
        for category, table in self.manifest["splits"].items():
            for split, names in table.items():
                for name in names:
                    if InstanceKey(category, split, name) not in self._shard_of:
                        raise DatasetError(f"{self.manifest_path}: field 'splits.{category}.{split}': instance "
                                           f"{name!r} is in no shard")
        self._files = _ShardFiles()

    def __repr__(self) -> str:
        return f"Dataset({str(self.root)!r}, {len(self._shard_of)} instances in {len(self.shards)} shards)"

    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST_NAME

    @property
    def format_version(self) -> str:
        return self.manifest["format_version"]

    @property
    def config_hash(self) -> str:
        return self.manifest["config_hash"]

    @property
    def config(self) -> dict:
        return self.manifest["config"]

    @property
    def image_size(self) -> tuple[int, int]:
        """(height, width) in pixels."""
        return self.config["height"], self.config["width"]

    @property
    def categories(self) -> list[str]:
        return list(self.manifest["categories"])

    def category_info(self, category: str) -> dict:
        """The manifest's entry for ``category``: parts, joints, canonical_volume, posed_volume."""
        self._check_category(category)
        return self.manifest["categories"][category]

    def volume(self, category: str, posed: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(low (3,), high (3,)) NOCS box of the posed shapes (or the canonical padded cube)."""
        box = self.category_info(category)["posed_volume" if posed else "canonical_volume"]
        low, high = np.asarray(box, dtype=np.float64)
        return low, high

    def splits(self, category: str) -> dict[str, list[str]]:
        """split -> instance names of ``category``."""
        self._check_category(category)
        return {split: list(names) for split, names in self.manifest["splits"].get(category, {}).items()}

    def instances(self, category: str | None = None, split: str | None = None) -> list[InstanceKey]:
        """Instance keys (in manifest order), optionally of one category and/or split."""
        if category is not None:
            self._check_category(category)
        keys = [k for k in self._shard_of if (category is None or k.category == category)
                and (split is None or k.split == split)]
        if split is not None and not keys:
            valid = sorted({k.split for k in self._shard_of if category is None or k.category == category})
            known = {s for c in self.manifest["splits"].values() for s in c}
            if split not in known:
                raise DatasetError(f"Unknown split {split!r}. Valid values are: {', '.join(valid)}")
        return keys

    def shard_of(self, key: InstanceKey) -> ShardInfo:
        try:
            return self._shard_of[InstanceKey(*key)]
        except KeyError:
            raise DatasetError(f"{self.root}: no instance {InstanceKey(*key)} in this dataset") from None

    def shard_path(self, key: InstanceKey) -> Path:
        """Absolute path of the shard holding instance ``key``."""
        return self.root / self.shard_of(key).path

    def instance(self, category: str, split: str, name: str) -> InstanceRecord:
        """Lazy access to one instance (opens nothing until an array is read)."""
        key = InstanceKey(category, split, name)
        shard = self.shard_of(key)
        return InstanceRecord(self, key, self.root / shard.path, shard.poses, shard.views_per_pose)

    def open_shard(self, path: Path) -> h5py.File:
        """This process's read-only handle of shard ``path`` (opened on first use)."""
        return self._files.get(Path(path))

    def close(self) -> None:
        """Close this process's open shard handles (they reopen on the next read)."""
        self._files.close()

    def __enter__(self) -> Dataset:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_category(self, category: str) -> None:
        if category not in self.manifest["categories"]:
            raise DatasetError(f"Unknown category {category!r} in {self.root}. Valid values are: "
                               f"{', '.join(self.manifest['categories'])}")


class InstanceRecord:
    """One stored instance: every array of the card's ``/<instance>/`` group, read lazily.

    Arrays come back as stored (dtypes and frames of ``datagen/dataset_card.md``).
    ``t`` indexes poses (0..T-1), ``v`` views of a pose (0..V-1).
    """

    def __init__(self, dataset: Dataset, key: InstanceKey, shard: Path, num_poses: int, num_views: int):
        self.dataset, self.key, self.shard = dataset, key, shard
        self.num_poses, self.num_views = num_poses, num_views

    def __repr__(self) -> str:
        return f"InstanceRecord({str(self.key)!r}, shard={str(self.shard)!r})"

    # ------------------------------------------------------------- low level
    def _group(self) -> h5py.Group:
        handle = self.dataset.open_shard(self.shard)
        with _shard_errors(self.shard, self.key.name):
            if self.key.name not in handle:
                raise DatasetError(f"{self.shard}: {self.key.name}: instance group missing from the shard")
            return handle[self.key.name]

    def read(self, field: str, index: tuple = ()) -> np.ndarray:
        """The stored array ``field`` (e.g. "views/nocs"), or ``field[index]``."""
        group = self._group()
        with _shard_errors(self.shard, f"{self.key.name}/{field}"):
            return np.asarray(group[field][index] if index != () else group[field][()])

    def _check_index(self, t: int, v: int | None = None) -> None:
        if not 0 <= t < self.num_poses:
            raise IndexError(f"{self.key}: pose {t} out of range 0..{self.num_poses - 1}")
        if v is not None and not 0 <= v < self.num_views:
            raise IndexError(f"{self.key}: view {v} out of range 0..{self.num_views - 1}")

    # ------------------------------------------------------------- attributes
    @cached_property
    def attrs(self) -> dict:
        """The instance group's attributes (strings as ``str``, arrays as numpy)."""
        group = self._group()
        with _shard_errors(self.shard, f"{self.key.name} attributes"):
            return {k: v for k, v in group.attrs.items()}

    def _attr(self, name: str):
        try:
            return self.attrs[name]
        except KeyError:
            raise DatasetError(f"{self.shard}: {self.key.name}: attribute {name!r} is missing") from None

    @property
    def part_names(self) -> list[str]:
        """(P,) part order = part ids 1..P."""
        return _strings(self._attr("part_names"))

    @property
    def joint_names(self) -> list[str]:
        return _strings(self._attr("joint_names")) if self.num_joints else []

    @property
    def joint_types(self) -> list[str]:
        return _strings(self._attr("joint_types")) if self.num_joints else []

    @property
    def joint_parents(self) -> np.ndarray:
        """(J,) int64 parent part id of each joint; joint k moves part k + 2."""
        return np.asarray(self._attr("joint_parents"), dtype=np.int64).reshape(-1)

    @property
    def num_parts(self) -> int:
        return len(self.part_names)

    @property
    def num_joints(self) -> int:
        return self.num_parts - 1

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lower, upper, canonical), each (J,) float64, native units (radians / metres)."""
        return tuple(np.asarray(self._attr(k), dtype=np.float64).reshape(-1)
                     for k in ("joint_lower", "joint_upper", "joint_canonical"))

    @property
    def nocs_frame(self) -> NocsFrame:
        """Object frame (metres) -> NOCS frame similarity of this instance."""
        return NocsFrame(np.asarray(self._attr("nocs_rotation"), dtype=np.float64).reshape(3, 3),
                         np.asarray(self._attr("nocs_center"), dtype=np.float64).reshape(3),
                         float(self._attr("nocs_diagonal")))

    @property
    def image_size(self) -> tuple[int, int]:
        """(height, width) in pixels."""
        return self.dataset.image_size

    # ------------------------------------------------------------- arrays
    def view(self, t: int, v: int, fields: Sequence[str] = VIEW_FIELDS) -> dict[str, np.ndarray]:
        """The ``views/*`` arrays of pose ``t``, view ``v`` as stored: rgb (H, W, 3) uint8, depth (H, W)
        float32 metres, mask/part_ids (H, W) uint8, nocs/naocs (H, W, 3) float16 NOCS frame,
        intrinsics (3, 3), extrinsics (4, 4) world -> camera, joint_pivot_cam/joint_axis_cam (J, 3)
        camera frame, gamma, seed."""
        self._check_index(t, v)
        unknown = [f for f in fields if f not in VIEW_FIELDS]
        if unknown:
            raise ValueError(f"Unknown view field(s) {unknown}. Valid values are: {', '.join(VIEW_FIELDS)}")
        return {f: self.read(f"views/{f}", (t, v)) for f in fields}

    def pose(self, t: int, fields: Sequence[str] = POSE_FIELDS) -> dict[str, np.ndarray]:
        """The ``poses/*`` arrays of pose ``t``: joint_values (J,) native units; joint_pivot/joint_axis
        (J, 3) and joint_value (J,) NOCS frame; object_pose (4, 4) object -> world."""
        self._check_index(t)
        unknown = [f for f in fields if f not in POSE_FIELDS]
        if unknown:
            raise ValueError(f"Unknown pose field(s) {unknown}. Valid values are: {', '.join(POSE_FIELDS)}")
        return {f: self.read(f"poses/{f}", (t,)) for f in fields}

    def joint_labels(self, t: int) -> list[JointLabel]:
        """Joint labels of pose ``t`` in the NOCS frame (as :class:`datagen.frames.JointLabel`)."""
        pose = self.pose(t, ("joint_pivot", "joint_axis", "joint_value"))
        parents = self.joint_parents
        return [JointLabel(name, kind, pose["joint_pivot"][k].astype(np.float64),
                           pose["joint_axis"][k].astype(np.float64), float(pose["joint_value"][k]),
                           int(parents[k]), k + 2)
                for k, (name, kind) in enumerate(zip(self.joint_names, self.joint_types, strict=True))]

    def occupancy(self, t: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(points (N, 3) float16, labels (N,) uint8 1 = inside): canonical shape (NAOCS) when ``t``
        is None, else the shape posed as in pose ``t`` (NOCS frame)."""
        if t is None:
            return self.read("canonical/occ_points"), self.read("canonical/occ_labels")
        self._check_index(t)
        return self.read("poses/occ_points", (t,)), self.read("poses/occ_labels", (t,))

    def surface(self, t: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(points (S, 3), unit outward normals (S, 3)) float16 on the canonical (``t`` None) or posed surface."""
        if t is None:
            return self.read("canonical/surface_points"), self.read("canonical/surface_normals")
        self._check_index(t)
        return self.read("poses/surface_points", (t,)), self.read("poses/surface_normals", (t,))

    def part_meshes(self) -> dict:
        """part name -> ``trimesh.Trimesh`` in the object frame, zero configuration, scaled (metres)."""
        import trimesh

        meshes = {}
        for name in self.part_names:
            vertices = self.read(f"parts/{name}/vertices").astype(np.float64)
            faces = self.read(f"parts/{name}/faces").astype(np.int64)
            meshes[name] = trimesh.Trimesh(vertices, faces, process=False)
        return meshes


# ------------------------------------------------------------------ training items
#: Every field a :class:`MultiViewDataset` item can hold (``pose_index``, ``view_index`` and
#: ``instance`` are always there). Shapes: Q views, H x W pixels, J joints, N occupancy points.
ITEM_FIELDS = (
    "rgb",                   # (Q, 3, H, W) float32 in [0, 1], display values after the view's gamma
    "mask",                  # (Q, H, W) float32 in {0, 1}
    "nocs",                  # (Q, 3, H, W) float32, NOCS frame, articulation shown; 0 on background
    "naocs",                 # (Q, 3, H, W) float32, NOCS frame, canonical articulation; 0 on background
    "part_ids",              # (Q, H, W) int64, 0 background, 1 base, 2..P moving parts
    "depth",                 # (Q, H, W) float32 z-depth, metres, camera frame; 0 on background
    "intrinsics",            # (Q, 3, 3) float32 OpenCV K, pixels
    "extrinsics",            # (Q, 4, 4) float32 world -> camera (OpenCV)
    "object_pose",           # (Q, 4, 4) float32 object frame -> world, of each view's pose
    "joint_pivot",           # (Q, J, 3) float32 NOCS frame, as posed in each view's pose
    "joint_axis",            # (Q, J, 3) float32 unit, NOCS frame
    "joint_value",           # (Q, J) float32 relative to canonical: radians / NOCS units (prismatic)
    "joint_pivot_cam",       # (Q, J, 3) float32 camera frame, metres
    "joint_axis_cam",        # (Q, J, 3) float32 unit, camera frame
    "joint_type",            # (J,) int64, see JOINT_TYPE_IDS
    "occ_canonical_points",  # (N, 3) float32 NAOCS (canonical shape)
    "occ_canonical_labels",  # (N,) float32 in {0, 1}, 1 = inside
    "occ_posed_points",      # (N, 3) float32 NOCS frame, shape posed as in the FIRST view's pose
    "occ_posed_labels",      # (N,) float32 in {0, 1}
)
MODES = ("same_pose", "stroboscope")
_IMAGE_FIELDS = {"rgb", "mask", "nocs", "naocs", "part_ids", "depth", "intrinsics", "extrinsics",
                 "joint_pivot_cam", "joint_axis_cam"}
_POSE_ITEM_FIELDS = {"object_pose", "joint_pivot", "joint_axis", "joint_value"}


class MultiViewDataset:
    """Q-view items of one category and split, for ``torch.utils.data.DataLoader``.

    Length: one item per (instance, pose) pair, in both modes; item ``i`` is instance
    ``item_key(i)[0]`` and its FIRST view shows pose ``item_key(i)[1]`` (so every pose is the
    first view's pose exactly once per epoch, and ``occ_posed_*`` is that pose's shape).

    - ``mode="same_pose"``: the Q views are Q distinct views of that pose (needs Q <= V).
    - ``mode="stroboscope"`` (the paper's setting): view q shows pose ``pose_index[q]``; the
      Q poses are distinct when T >= Q (the first one is the item's pose, the others random),
      otherwise every pose appears and the rest repeat, with distinct views where possible.

    Randomness: views, extra poses and occupancy points come from generators seeded by
    (seed, epoch, category, split, instance, pose) — call :meth:`set_epoch` before iterating each
    epoch (DataLoader workers copy the dataset when an epoch starts, so this reaches them unless
    ``persistent_workers=True``). Streams are separate for views and occupancy, so changing
    ``occupancy_points`` does not change the views drawn. ``deterministic=True`` drops the epoch:
    the same choice every time (evaluation). Arrays are numpy; DataLoader's default collate
    makes them tensors. See :data:`ITEM_FIELDS` for shapes, dtypes and frames.

    root: dataset folder or an opened :class:`Dataset`. occupancy_points: N points drawn
    without replacement per shape (None = all stored points). fields: item fields to load.
    """

    def __init__(self, root: str | Path | Dataset, category: str, split: str, num_views: int,
                 mode: str = "same_pose", occupancy_points: int | None = 2048, seed: int = 0,
                 deterministic: bool = False, fields: Sequence[str] = ITEM_FIELDS):
        self.dataset = root if isinstance(root, Dataset) else open_dataset(root)
        if mode not in MODES:
            raise ValueError(f"Unknown mode {mode!r}. Valid values are: {', '.join(MODES)}")
        if isinstance(num_views, bool) or not isinstance(num_views, int | np.integer) or num_views < 1:
            raise ValueError(f"num_views must be an integer >= 1, got {num_views!r}")
        if occupancy_points is not None and occupancy_points < 1:
            raise ValueError(f"occupancy_points must be >= 1 or None (all), got {occupancy_points}")
        if isinstance(fields, str):
            raise ValueError(f"fields must be a sequence of field names, got the string {fields!r}")
        unknown = [f for f in fields if f not in ITEM_FIELDS]
        if unknown:
            raise ValueError(f"Unknown item field(s) {unknown}. Valid values are: {', '.join(ITEM_FIELDS)}")
        self.category, self.split, self.num_views, self.mode = category, split, int(num_views), mode
        self.occupancy_points, self.seed, self.deterministic = occupancy_points, seed, deterministic
        self.fields = tuple(fields)
        self.epoch = 0
        self.instance_keys = self.dataset.instances(category, split)
        self._items: list[tuple[int, int]] = []
        for i, key in enumerate(self.instance_keys):
            shard = self.dataset.shard_of(key)
            if mode == "same_pose" and self.num_views > shard.views_per_pose:
                raise ValueError(f"num_views={num_views} > {shard.views_per_pose} views per pose of {key} "
                                 "in same_pose mode; use fewer views or mode='stroboscope'")
            if self.num_views > shard.poses * shard.views_per_pose:
                raise ValueError(f"num_views={num_views} > {shard.poses * shard.views_per_pose} images of {key}")
            self._items.extend((i, t) for t in range(shard.poses))
        self._records: dict[int, InstanceRecord] = {}
        occ = self.dataset.config.get("occupancy", {})
        stored = occ.get("near", 0) + occ.get("uniform", 0) if isinstance(occ, dict) else 0
        if occupancy_points is not None and stored and occupancy_points > stored:
            raise ValueError(f"occupancy_points={occupancy_points} > {stored} stored occupancy points per shape")

    def __repr__(self) -> str:
        return (f"MultiViewDataset({str(self.dataset.root)!r}, {self.category!r}, {self.split!r}, "
                f"num_views={self.num_views}, mode={self.mode!r}, {len(self)} items)")

    def __len__(self) -> int:
        return len(self._items)

    def set_epoch(self, epoch: int) -> None:
        """Draw other random views/poses/points from now on (ignored when deterministic)."""
        if isinstance(epoch, bool) or not isinstance(epoch, int | np.integer) or epoch < 0:
            raise ValueError(f"epoch must be a non-negative integer, got {epoch!r}")
        self.epoch = int(epoch)

    def item_key(self, index: int) -> tuple[InstanceKey, int]:
        """(instance key, first view's pose) of item ``index``."""
        instance, t = self._items[index]
        return self.instance_keys[instance], t

    def record(self, instance: int) -> InstanceRecord:
        if instance not in self._records:
            self._records[instance] = self.dataset.instance(*self.instance_keys[instance])
        return self._records[instance]

    def _rng(self, key: InstanceKey, t: int, stream: str) -> np.random.Generator:
        epoch = "fixed" if self.deterministic else self.epoch
        return rng_for(self.seed, stream, epoch, key.category, key.split, key.name, t)

    def choose(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(pose_index (Q,), view_index (Q,)) of item ``index``."""
        instance, t0 = self._items[index]
        key = self.instance_keys[instance]
        shard = self.dataset.shard_of(key)
        T, V, Q = shard.poses, shard.views_per_pose, self.num_views
        rng = self._rng(key, t0, "views")
        if self.mode == "same_pose":
            return np.full(Q, t0, dtype=np.int64), rng.choice(V, Q, replace=False).astype(np.int64)
        others = rng.permutation([t for t in range(T) if t != t0])
        poses = [t0, *others[:Q - 1].tolist()]
        while len(poses) < Q:  # fewer poses than views: every pose is used, then repeats
            poses.append(int(rng.integers(T)))
        used: dict[int, set[int]] = {}
        views = []
        for t in poses:
            free = [v for v in range(V) if v not in used.setdefault(t, set())]
            v = int(rng.choice(free)) if free else int(rng.integers(V))
            used[t].add(v)
            views.append(v)
        return np.asarray(poses, dtype=np.int64), np.asarray(views, dtype=np.int64)

    def __getitem__(self, index: int) -> dict[str, np.ndarray]:
        if isinstance(index, np.integer):
            index = int(index)
        if not isinstance(index, int):
            raise TypeError(f"index must be an integer, got {type(index).__name__}")
        if index < 0:
            index += len(self)
        if not 0 <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        instance, t0 = self._items[index]
        record = self.record(instance)
        poses, views = self.choose(index)
        wanted = set(self.fields)
        item: dict[str, np.ndarray] = {}

        view_fields = [f for f in VIEW_FIELDS if f in wanted & _IMAGE_FIELDS]
        if "mask" in wanted and "mask" not in view_fields:
            view_fields.append("mask")
        per_view = [record.view(int(t), int(v), view_fields) for t, v in zip(poses, views, strict=True)]
        stacked = {f: np.stack([pv[f] for pv in per_view]) for f in view_fields}
        if "rgb" in wanted:
            item["rgb"] = np.ascontiguousarray(stacked["rgb"].transpose(0, 3, 1, 2), dtype=np.float32) / 255.0
        if "mask" in wanted:
            item["mask"] = stacked["mask"].astype(np.float32)
        for f in ("nocs", "naocs"):
            if f in wanted:
                item[f] = np.ascontiguousarray(stacked[f].transpose(0, 3, 1, 2), dtype=np.float32)
        if "part_ids" in wanted:
            item["part_ids"] = stacked["part_ids"].astype(np.int64)
        for f in ("depth", "intrinsics", "extrinsics", "joint_pivot_cam", "joint_axis_cam"):
            if f in wanted:
                item[f] = stacked[f].astype(np.float32)

        pose_fields = [f for f in POSE_FIELDS if f in wanted & _POSE_ITEM_FIELDS]
        if pose_fields:
            per_pose = {int(t): record.pose(int(t), pose_fields) for t in np.unique(poses)}
            for f in pose_fields:
                item[f] = np.stack([per_pose[int(t)][f] for t in poses]).astype(np.float32)
        if "joint_type" in wanted:
            item["joint_type"] = np.array([JOINT_TYPE_IDS[k] for k in record.joint_types], dtype=np.int64)

        key = self.instance_keys[instance]
        for shape, t in (("canonical", None), ("posed", t0)):
            if f"occ_{shape}_points" in wanted or f"occ_{shape}_labels" in wanted:
                points, labels = record.occupancy(t)
                if self.occupancy_points is not None:
                    if self.occupancy_points > len(points):
                        raise DatasetError(f"{record.shard}: {key.name}: {len(points)} occupancy points stored, "
                                           f"occupancy_points={self.occupancy_points} asked")
                    rng = self._rng(key, t0, f"occupancy-{shape}")
                    chosen = rng.choice(len(points), self.occupancy_points, replace=False)
                    points, labels = points[chosen], labels[chosen]
                if f"occ_{shape}_points" in wanted:
                    item[f"occ_{shape}_points"] = points.astype(np.float32)
                if f"occ_{shape}_labels" in wanted:
                    item[f"occ_{shape}_labels"] = labels.astype(np.float32)

        item["pose_index"] = poses
        item["view_index"] = views
        item["instance"] = np.int64(instance)
        return item
