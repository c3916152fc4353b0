"""``datagen verify``: check a rendered dataset against its manifest and ``datagen/dataset_card.md``.

Per shard listed in the manifest: the file exists with the recorded size and
sha256; root attributes (``complete``, ``config_hash``, ``format_version``,
category, split); every instance group holds every field of the card with the
card's shape and dtype; values are in range and agree with each other (masks
and part ids, depth and background, NOCS/NAOCS in their volumes, NOCS equal to
the depth back-projected through the cameras, NAOCS equal to NOCS moved back by
the joint labels, unit axes, joint values within limits, occupancy labels: 0/1,
not (almost) all 0, and as many inside as the stored part meshes' volume implies).

Each problem is one :class:`Problem` (``shard-path: field: what is wrong``); a
check failing in many views is reported once with a count and its first place.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter that blosc-* datasets are stored with)
import numpy as np
import trimesh

from datagen.kinematics import joint_motion
from datagen.reader import Dataset, ShardInfo, open_dataset

# Tolerances (why): stored NOCS/NAOCS are float16, whose spacing is 2^-10 ~ 1e-3 near 1, so a
# stored value may be off by half of that from the float32 it came from.
#: Slack of range checks on float16 NOCS/NAOCS/occupancy points (NOCS units).
RANGE_TOLERANCE = 1e-3
#: NOCS vs depth back-projection and NAOCS vs re-canonicalised NOCS (NOCS units): float16
#: rounding of each side (5e-4) plus the renderer's centre-sampled depth error (~2.5e-5 m).
CONSISTENCY_TOLERANCE = 2e-3
#: | |axis| - 1 | for float32 axes, and the pivot's offset along its axis from the closest point.
UNIT_TOLERANCE = 1e-4
#: | |normal| - 1 | for float16 normals (3 components each rounded by up to 5e-4).
NORMAL_TOLERANCE = 5e-3
#: Native joint values (float64) beyond their limits, radians / metres.
LIMIT_TOLERANCE = 1e-6
#: float32 joint_value vs the native value relative to canonical (radians / NOCS units).
VALUE_TOLERANCE = 1e-4
#: Camera-frame joint pivots (float32, metres) vs extrinsics @ object_pose @ NOCS frame.
CAMERA_TOLERANCE = 1e-4
#: Orthonormality of stored rotations (float64).
RIGID_TOLERANCE = 1e-6
#: A shape with fewer of its N occupancy labels inside than this is (almost) empty: procedural shapes
#: measured 0.11-0.30 (thin eyeglasses to ovens); the winding-number failure on double-sided real
#: parts gave 0.
MIN_INSIDE_FRACTION = 0.02
#: The uniform points' inside fraction must match the part volumes over the sampled box's volume
#: within this relative slack (Monte-Carlo error of the volumes, float16 points, labels decided by
#: the surface band) plus VOLUME_SIGMAS binomial standard deviations of the fraction itself.
VOLUME_TOLERANCE = 0.25
VOLUME_SIGMAS = 5.0
#: Uniform points per part for the volume of a part that is not watertight (relative error ~2% for
#: a part filling a tenth of its box); watertight parts' volumes are exact. Seeded: verify is repeatable.
VOLUME_SAMPLES = 20_000
VOLUME_SEED = 0

#: The card's fields: path in the instance group -> (shape in symbols, dtype).
#: T poses, V views, H x W image, J joints, P parts, N occupancy points, S surface points.
CARD_FIELDS = {
    "canonical/occ_points": (("N", 3), "float16"), "canonical/occ_labels": (("N",), "uint8"),
    "canonical/surface_points": (("S", 3), "float16"), "canonical/surface_normals": (("S", 3), "float16"),
    "poses/joint_values": (("T", "J"), "float64"), "poses/joint_pivot": (("T", "J", 3), "float32"),
    "poses/joint_axis": (("T", "J", 3), "float32"), "poses/joint_value": (("T", "J"), "float32"),
    "poses/object_pose": (("T", 4, 4), "float64"), "poses/occ_points": (("T", "N", 3), "float16"),
    "poses/occ_labels": (("T", "N"), "uint8"), "poses/surface_points": (("T", "S", 3), "float16"),
    "poses/surface_normals": (("T", "S", 3), "float16"),
    "views/rgb": (("T", "V", "H", "W", 3), "uint8"), "views/depth": (("T", "V", "H", "W"), "float32"),
    "views/mask": (("T", "V", "H", "W"), "uint8"), "views/part_ids": (("T", "V", "H", "W"), "uint8"),
    "views/nocs": (("T", "V", "H", "W", 3), "float16"), "views/naocs": (("T", "V", "H", "W", 3), "float16"),
    "views/intrinsics": (("T", "V", 3, 3), "float64"), "views/extrinsics": (("T", "V", 4, 4), "float64"),
    "views/joint_pivot_cam": (("T", "V", "J", 3), "float32"), "views/joint_axis_cam": (("T", "V", "J", 3), "float32"),
    "views/gamma": (("T", "V"), "float32"), "views/seed": (("T", "V"), "int64"),
}
#: The card's instance attributes -> shape in symbols (None: a scalar or string).
CARD_ATTRS = {
    "index": None, "asset": None, "source": None, "seed": None, "scale": (3,), "nocs_rotation": (3, 3),
    "nocs_center": (3,), "nocs_diagonal": (), "part_names": ("P",), "joint_names": ("J",),
    "joint_types": ("J",), "joint_parents": ("J",), "joint_lower": ("J",), "joint_upper": ("J",),
    "joint_canonical": ("J",),
}
ROOT_ATTRS = ("format_version", "category", "split", "shard_index", "config_hash", "complete")


@dataclass(frozen=True)
class Problem:
    """One thing wrong: ``shard`` (path as shown to the user), ``field`` (e.g.
    ``train_00001/views/nocs``, or ``file``), and ``message``."""

    shard: str
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.shard}: {self.field}: {self.message}"


@dataclass
class VerifyReport:
    root: Path
    shards: int = 0
    instances: int = 0
    views: int = 0
    bytes: int = 0
    problems: list[Problem] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        if self.ok:
            return (f"{self.root}: OK, {self.shards} shards, {self.instances} instances, {self.views} views, "
                    f"{self.bytes / 1e6:.1f} MB checked")
        bad = len({p.shard for p in self.problems})
        return f"{self.root}: {len(self.problems)} problem(s) in {bad} of {self.shards} shard(s)"


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def verify_dataset(root: str | Path, progress: bool = False, on_problem: Callable[[Problem], None] | None = None,
                   workers: int = 1) -> VerifyReport:
    """Check every shard of the dataset at ``root``; returns the report (never raises on bad shards).

    A missing or corrupt manifest raises :class:`datagen.reader.DatasetError` (nothing to check against).
    ``on_problem`` is called with each problem as it is found. ``workers`` > 1 checks shards in
    that many processes; the report (problems in shard order) is the same as with one.
    """
    from tqdm import tqdm

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    dataset = open_dataset(root)
    report = VerifyReport(Path(root))
    shards = dataset.shards
    with contextlib.ExitStack() as stack:
        if workers > 1 and len(shards) > 1:
            pool = stack.enter_context(ProcessPoolExecutor(min(workers, len(shards)), mp_context=get_context("spawn")))
            # one task per shard; results come back in shard order
            found_per_shard = pool.map(_check_shard, itertools.repeat(str(root)), range(len(shards)))
        else:
            found_per_shard = (_ShardCheck(dataset, shard).run() for shard in shards)
        for shard, found in tqdm(zip(shards, found_per_shard, strict=True), total=len(shards), desc="verify",
                                 unit="shard", disable=not progress):
            report.problems.extend(found)
            if on_problem is not None:
                for problem in found:
                    on_problem(problem)
            report.shards += 1
            report.instances += len(shard.instances)
            report.views += shard.views
            report.bytes += shard.bytes
    return report


#: Instance fields compared by ``--rerender``, per picked (pose, view): images and per-view labels.
RERENDER_VIEW_FIELDS = ("rgb", "depth", "mask", "part_ids", "nocs", "naocs", "intrinsics", "extrinsics",
                        "joint_pivot_cam", "joint_axis_cam", "gamma", "seed")
#: ... per picked pose: joint labels, pose, occupancy samples.
RERENDER_POSE_FIELDS = ("joint_values", "joint_pivot", "joint_axis", "joint_value", "object_pose", "occ_points",
                        "occ_labels", "surface_points", "surface_normals")


def rerender_problems(root: str | Path, count: int, seed: int = 0, progress: bool = False) -> list[Problem]:
    """Re-render ``count`` random views (and their pose's occupancy) from the manifest's config
    and seeds, and compare them bit for bit with what is stored (rendering is deterministic, so
    any difference is an edit or corruption: a pixel, a label, a seed, a gamma, the config or a
    volume in the manifest). Each pick re-renders its whole instance into a temporary file.

    The manifest's config must hash to its ``config_hash`` (an edited config is reported and not
    re-rendered). Picks are drawn with ``seed`` over (instance, pose, view)."""
    import tempfile

    from tqdm import tqdm

    from datagen.config import RenderConfig
    from datagen.render.job import InstanceRef, render_instance

    dataset = open_dataset(root)
    manifest_path = Path(root) / "manifest.json"
    try:
        config = RenderConfig.from_dict(dataset.config)
    except (TypeError, ValueError) as error:
        return [Problem(str(manifest_path), "config", f"cannot be read back as a render config: {error}")]
    if config.hash != dataset.config_hash:
        return [Problem(str(manifest_path), "config_hash", f"is {dataset.config_hash}, but the config hashes to "
                                                          f"{config.hash} (config edited, or made by another "
                                                          "generator version): cannot re-render it")]
    items = [(shard, name) for shard in dataset.shards for name in shard.instances]
    rng = np.random.default_rng(seed)
    picks = [(items[int(rng.integers(len(items)))], int(rng.integers(config.poses)), int(rng.integers(config.views)))
             for _ in range(count)] if items else []
    problems = []
    for (shard, name), t, v in tqdm(picks, desc="rerender", unit="view", disable=not progress):
        label = str(dataset.root / shard.path)
        try:
            with h5py.File(dataset.root / shard.path, "r") as h5:
                stored = h5[name]
                attrs = stored.attrs
                source = _strings(attrs["source"])[0]
                ref = InstanceRef(shard.category, shard.split, int(attrs["index"]),
                                  None if int(attrs["asset_index"]) < 0 else int(attrs["asset_index"]),
                                  None if source.startswith("procedural:") else source)
                with tempfile.TemporaryDirectory(prefix="datagen-rerender-") as tmp:
                    with h5py.File(Path(tmp) / "instance.h5", "w") as fresh:
                        render_instance(fresh, ref, config, dataset.volume(shard.category, posed=True))
                        again = fresh[name]
                        fields = [(f"views/{k}", (t, v)) for k in RERENDER_VIEW_FIELDS]
                        fields += [(f"poses/{k}", (t,)) for k in RERENDER_POSE_FIELDS]
                        fields += [(f"canonical/{k}", ()) for k in ("occ_points", "occ_labels")]
                        for path, index in fields:
                            a, b = stored[path][index], again[path][index]
                            if not np.array_equal(a, b, equal_nan=True):
                                place = f"pose {t} view {v}" if len(index) == 2 else (f"pose {t}" if index else "")
                                differ = int(np.sum(a != b)) if np.shape(a) == np.shape(b) else "shape"
                                problems.append(Problem(label, f"{name}/{path}", f"re-rendered from the manifest's "
                                                        f"config and seeds, {place or 'the canonical shape'} differs "
                                                        f"from what is stored ({differ} values)"))
        except (OSError, KeyError, ValueError) as error:
            problems.append(Problem(label, name, f"cannot re-render: {type(error).__name__}: {error}"))
    return problems


_DATASETS: dict[str, Dataset] = {}


def _check_shard(root: str, index: int) -> list[Problem]:
    """Worker side of :func:`verify_dataset`: the problems of shard ``index`` (manifest read once per process)."""
    if root not in _DATASETS:
        _DATASETS[root] = open_dataset(root)
    dataset = _DATASETS[root]
    return _ShardCheck(dataset, dataset.shards[index]).run()


# ---------------------------------------------------------------------------- checks
def _rigid_error(m: np.ndarray) -> np.ndarray:
    """(...,) how far (..., 4, 4) matrices are from rigid transforms (0 = rigid)."""
    r = m[..., :3, :3]
    ortho = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
    last = np.abs(m[..., 3, :] - [0, 0, 0, 1]).max(axis=-1)
    det = np.abs(np.linalg.det(r) - 1)
    return np.nan_to_num(np.maximum(np.maximum(ortho, last), det), nan=np.inf)


def _outside(points: np.ndarray, low, high, tol: float) -> np.ndarray:
    """(...,) bool: points (..., 3) non-finite or outside [low - tol, high + tol]."""
    return ~np.all(np.isfinite(points) & (points >= np.asarray(low) - tol) & (points <= np.asarray(high) + tol),
                   axis=-1)


def _strings(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in np.atleast_1d(values)]


@dataclass
class _PendingDataset:
    """What the checks need of a manifest, for a shard that has none yet (``datagen render``
    checks each instance before it is assembled into a shard: :func:`check_rendered_instance`)."""

    root: Path
    config: dict
    categories: dict
    config_hash: str = ""
    format_version: str = ""

    def category_info(self, category: str) -> dict:
        return self.categories[category]

    def volume(self, category: str, posed: bool = True) -> tuple[np.ndarray, np.ndarray]:
        low, high = np.asarray(self.categories[category]["posed_volume" if posed else "canonical_volume"],
                               dtype=np.float64)
        return low, high


def check_rendered_instance(path: str | Path, name: str, category: str, split: str, config: dict,
                            category_info: dict, poses: int, views: int) -> list[Problem]:
    """The problems ``datagen verify`` would find in instance ``name`` of the file ``path``, short of
    the per-view image cross-checks (depth vs NOCS through the cameras, masks vs part ids): the
    attributes, layout, part meshes, occupancy (inside fractions included), joint labels and
    sampled values. ``datagen render`` runs it on every instance before a shard is assembled, so
    that it never marks complete a shard that verify rejects; the image maps are exact by
    construction (one render pass, tested) and their cross-checks cost about as much as rendering."""
    dataset = _PendingDataset(Path(path).parent, config, {category: category_info})
    shard = ShardInfo(Path(path).name, category, split, (name,), poses, poses * views, 0, "")
    check = _ShardCheck(dataset, shard)
    with h5py.File(path, "r") as h5:
        _InstanceCheck(check, h5[name], name).run(views=False)
    return check.problems


class _ShardCheck:
    def __init__(self, dataset: Dataset, shard: ShardInfo):
        self.dataset, self.shard = dataset, shard
        self.path = dataset.root / shard.path
        self.label = str(self.path)
        self.problems: list[Problem] = []
        config = dataset.config
        info = dataset.category_info(shard.category)
        occ = config.get("occupancy") if isinstance(config.get("occupancy"), dict) else {}
        self.uniform = int(occ.get("uniform", 0))
        self.dims = {"T": shard.poses, "V": shard.views_per_pose, "H": config["height"], "W": config["width"],
                     "P": len(info["parts"]), "J": len(info["joints"])}
        if "near" in occ and "uniform" in occ:
            self.dims["N"] = int(occ["near"]) + int(occ["uniform"])
        if "surface" in occ:
            self.dims["S"] = int(occ["surface"])
        self.info = info
        self.posed_volume = dataset.volume(shard.category, posed=True)
        self.canonical_volume = dataset.volume(shard.category, posed=False)

    def problem(self, field_: str, message: str) -> None:
        self.problems.append(Problem(self.label, field_, message))

    def run(self) -> list[Problem]:
        if not self.path.is_file():
            self.problem("file", "missing (listed in the manifest)")
            return self.problems
        size = self.path.stat().st_size
        if size != self.shard.bytes:
            self.problem("file", f"size {size} bytes, the manifest records {self.shard.bytes}")
        digest = sha256_of(self.path)
        if digest != self.shard.sha256:
            self.problem("sha256", f"checksum {digest[:16]}... does not match the manifest's "
                                   f"{self.shard.sha256[:16]}... (file changed or corrupt)")
        try:
            h5 = h5py.File(self.path, "r")
        except OSError as error:
            self.problem("file", f"cannot open as HDF5 (truncated or corrupt): {error}")
            return self.problems
        with h5:
            try:
                self.check_root(h5)
                groups = set(h5.keys())
            except (OSError, KeyError, RuntimeError) as error:
                self.problem("attrs", f"cannot read the shard's root: {error}")
                return self.problems
            for name in self.shard.instances:
                if name not in groups:
                    self.problem(name, "instance group missing (listed in the manifest)")
                    continue
                try:
                    _InstanceCheck(self, h5[name], name).run()
                except (OSError, KeyError, RuntimeError) as error:
                    self.problem(name, f"cannot read the instance group: {error}")
                except Exception as error:  # malformed content the checks did not foresee: report it, go on
                    self.problem(name, f"cannot check the instance ({type(error).__name__}: {error})")
            for name in sorted(groups - set(self.shard.instances)):
                self.problem(name, "group not listed in the manifest")
        return self.problems

    def check_root(self, h5: h5py.File) -> None:
        attrs = h5.attrs
        for key in ROOT_ATTRS:
            if key not in attrs:
                self.problem(f"attrs/{key}", "missing root attribute")
        if "complete" in attrs and not bool(attrs["complete"]):
            self.problem("attrs/complete", "is False: the shard was not finished")
        expected = {"config_hash": self.dataset.config_hash, "format_version": self.dataset.format_version,
                    "category": self.shard.category, "split": self.shard.split}
        for key, value in expected.items():
            if key in attrs and _strings(attrs[key])[0] != value:
                self.problem(f"attrs/{key}", f"is {_strings(attrs[key])[0]!r}, the manifest says {value!r}")
        if "instances" in attrs and _strings(attrs["instances"]) != list(self.shard.instances):
            self.problem("attrs/instances", f"{_strings(attrs['instances'])} differ from the manifest's "
                                            f"{list(self.shard.instances)}")


class _InstanceCheck:
    """Checks of one instance group; problems collected per (field, check) with a view count."""

    def __init__(self, shard: _ShardCheck, group: h5py.Group, name: str):
        self.s, self.g, self.name = shard, group, name
        self.dims = dict(shard.dims)
        self.counts: dict[tuple[str, str], list] = {}  # (field, what) -> [count, first place, detail]
        self.part_meshes: list[trimesh.Trimesh] | None = None  # object frame; None: some part unusable
        self.volumes: np.ndarray | None = None

    def problem(self, field_: str, message: str) -> None:
        self.s.problem(f"{self.name}/{field_}", message)

    def finding(self, field_: str, what: str, place: str, detail: str = "") -> None:
        entry = self.counts.setdefault((field_, what), [0, place, detail])
        entry[0] += 1

    def flush(self) -> None:
        for (field_, what), (count, place, detail) in self.counts.items():
            suffix = f" ({detail})" if detail else ""
            self.problem(field_, f"{what} in {count} place(s), first at {place}{suffix}")
        self.counts = {}

    def read(self, path: str, index=()) -> np.ndarray | None:
        try:
            return np.asarray(self.g[path][index])
        except (OSError, KeyError, RuntimeError, ValueError) as error:
            self.problem(path, f"cannot read ({error}); truncated or corrupt data")
            return None

    def run(self, views: bool = True) -> None:
        attrs_ok = self.check_attrs()
        ok = self.check_layout()
        if not attrs_ok:
            return
        self.check_parts()
        self.check_occupancy(ok)
        labels = self.check_poses(ok)
        if views:
            self.check_views(ok, labels)
        self.flush()

    # -------------------------------------------------------------- attributes
    def check_attrs(self) -> bool:
        attrs = self.g.attrs
        missing = [k for k in CARD_ATTRS if k not in attrs]
        for key in missing:
            self.problem(f"attrs/{key}", "missing attribute")
        if missing:
            return False
        a = {k: attrs[k] for k in CARD_ATTRS}
        J = self.dims["J"]
        ok = True
        for key, shape in CARD_ATTRS.items():
            if shape is None:
                continue
            expected = tuple(self.dims.get(d, d) for d in shape)
            actual = np.shape(a[key]) if not (shape == ("J",) and J == 0) else (0,)
            if actual != expected:
                self.problem(f"attrs/{key}", f"expected shape {expected}, got {actual}")
                ok = False
        if not ok:
            return False
        parts, joints = _strings(a["part_names"]), _strings(a["joint_names"]) if J else []
        if parts != list(self.s.info["parts"]):
            self.problem("attrs/part_names", f"{parts} differ from the manifest's category parts {self.s.info['parts']}")
        manifest_joints = [j["name"] for j in self.s.info["joints"]]
        if joints != manifest_joints:
            self.problem("attrs/joint_names", f"{joints} differ from the manifest's joints {manifest_joints}")
        self.types = _strings(a["joint_types"]) if J else []
        wrong = [t for t in self.types if t not in ("revolute", "prismatic")]
        if wrong:
            self.problem("attrs/joint_types", f"unknown joint type(s) {wrong}; expected revolute or prismatic")
            return False
        if self.types != [j["type"] for j in self.s.info["joints"]]:
            self.problem("attrs/joint_types", f"{self.types} differ from the manifest's "
                                              f"{[j['type'] for j in self.s.info['joints']]}")
        self.parents = np.asarray(a["joint_parents"]).astype(np.int64).reshape(-1)
        for k, parent in enumerate(self.parents):
            if not 1 <= parent < k + 2:
                self.problem("attrs/joint_parents", f"joint {k} has parent part {parent}; expected 1..{k + 1} "
                                                    f"(joint k moves part k + 2, parents come first)")
                return False
        rotation = np.asarray(a["nocs_rotation"], dtype=np.float64)
        m = np.eye(4)
        m[:3, :3] = rotation
        if _rigid_error(m) > RIGID_TOLERANCE:
            self.problem("attrs/nocs_rotation", "not a rotation matrix")
        self.diagonal = float(a["nocs_diagonal"])
        if not (np.isfinite(self.diagonal) and self.diagonal > 0):
            self.problem("attrs/nocs_diagonal", f"expected a positive length, got {self.diagonal}")
            return False
        scale = np.asarray(a["scale"], dtype=np.float64)
        if not np.all(np.isfinite(scale) & (scale > 0)):
            self.problem("attrs/scale", f"expected three positive factors, got {scale.tolist()}")
        self.lower, self.upper, self.canonical = (np.asarray(a[k], dtype=np.float64).reshape(-1)
                                                  for k in ("joint_lower", "joint_upper", "joint_canonical"))
        if np.any(self.lower > self.upper):
            self.problem("attrs/joint_lower", f"lower limits {self.lower.tolist()} above upper {self.upper.tolist()}")
        off = (self.canonical < self.lower - LIMIT_TOLERANCE) | (self.canonical > self.upper + LIMIT_TOLERANCE)
        if np.any(off):
            self.problem("attrs/joint_canonical", f"canonical values {self.canonical.tolist()} outside the limits")
        self.object_from_nocs = np.eye(4)
        self.object_from_nocs[:3, :3] = rotation.T * self.diagonal
        self.object_from_nocs[:3, 3] = rotation.T @ (np.asarray(a["nocs_center"], dtype=np.float64)
                                                     - 0.5 * self.diagonal)
        return True

    # -------------------------------------------------------------- layout
    def check_layout(self) -> set[str]:
        """Shapes/dtypes of the card's fields; returns the fields fit for value checks."""
        for symbol, path, axis in (("N", "canonical/occ_points", 0), ("S", "canonical/surface_points", 0)):
            if symbol not in self.dims and path in self.g:
                self.dims[symbol] = self.g[path].shape[axis]
        ok = set()
        for path, (shape, dtype) in CARD_FIELDS.items():
            if path not in self.g:
                self.problem(path, "missing field")
                continue
            node = self.g[path]
            if not isinstance(node, h5py.Dataset):
                self.problem(path, "expected an array, got a group")
                continue
            expected = tuple(self.dims.get(d, d) if isinstance(d, str) else d for d in shape)
            good = True
            if node.shape != expected:
                names = "x".join(str(d) for d in shape)
                self.problem(path, f"expected shape {expected} ({names}), got {node.shape}")
                good = False
            if node.dtype != np.dtype(dtype):
                self.problem(path, f"expected dtype {dtype}, got {node.dtype}")
                good = False
            if good:
                ok.add(path)
        return ok

    def check_parts(self) -> None:
        usable = []
        for name in self.s.info["parts"]:
            vertices = self.read(f"parts/{name}/vertices") if f"parts/{name}/vertices" in self.g else None
            faces = self.read(f"parts/{name}/faces") if f"parts/{name}/faces" in self.g else None
            if vertices is None or faces is None:
                if f"parts/{name}/vertices" not in self.g or f"parts/{name}/faces" not in self.g:
                    self.problem(f"parts/{name}", "missing part mesh (vertices and faces)")
                continue
            if vertices.dtype != np.float32 or vertices.ndim != 2 or vertices.shape[1:] != (3,):
                self.problem(f"parts/{name}/vertices", f"expected (Nv, 3) float32, got {vertices.shape} {vertices.dtype}")
                continue
            if faces.dtype != np.int32 or faces.ndim != 2 or faces.shape[1:] != (3,):
                self.problem(f"parts/{name}/faces", f"expected (Nf, 3) int32, got {faces.shape} {faces.dtype}")
                continue
            good = True
            if not np.all(np.isfinite(vertices)):
                self.problem(f"parts/{name}/vertices", "non-finite vertex coordinates")
                good = False
            if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
                self.problem(f"parts/{name}/faces", f"vertex indices outside 0..{len(vertices) - 1}")
                good = False
            if good:
                usable.append(trimesh.Trimesh(vertices.astype(np.float64), faces, process=False))
        if len(usable) == len(self.s.info["parts"]):
            self.part_meshes = usable

    def part_volumes(self) -> np.ndarray | None:
        """(P,) volume of each stored part mesh in NOCS units cubed; None where some part is unusable."""
        if self.volumes is None and self.part_meshes is not None:
            from datagen.occupancy import part_volume

            rng = np.random.default_rng(VOLUME_SEED)
            volumes = [part_volume(mesh, VOLUME_SAMPLES, rng) for mesh in self.part_meshes]
            self.volumes = np.array(volumes) / self.diagonal ** 3  # object frame (metres) -> NOCS units
        return self.volumes

    # -------------------------------------------------------------- occupancy
    def check_samples(self, prefix: str, index, volume, place: str, ok: set[str]) -> None:
        if {f"{prefix}/occ_points", f"{prefix}/occ_labels"} <= ok:
            points, labels = self.read(f"{prefix}/occ_points", index), self.read(f"{prefix}/occ_labels", index)
            if labels is not None and not np.all(labels <= 1):
                self.finding(f"{prefix}/occ_labels", "labels other than 0 and 1", place)
            elif labels is not None:
                self.check_inside_fraction(prefix, labels, volume, place)
            if points is not None:
                points = points.astype(np.float64)
                if not np.all(np.isfinite(points)):
                    self.finding(f"{prefix}/occ_points", "non-finite points", place)
                # The near-surface points (Gaussian noise, sigma 0.1) may leave the volume; the
                # trailing `uniform` points are drawn inside it.
                if self.s.uniform and len(points) >= self.s.uniform:
                    out = _outside(points[-self.s.uniform:], *volume, RANGE_TOLERANCE)
                    if out.any():
                        self.finding(f"{prefix}/occ_points", "uniform points outside the volume", place,
                                     f"{int(out.sum())} of {self.s.uniform}, volume {np.round(volume, 3).tolist()}")
        if {f"{prefix}/surface_points", f"{prefix}/surface_normals"} <= ok:
            points, normals = self.read(f"{prefix}/surface_points", index), self.read(f"{prefix}/surface_normals", index)
            if points is not None and not np.all(np.isfinite(points.astype(np.float64))):
                self.finding(f"{prefix}/surface_points", "non-finite points", place)
            if normals is not None:
                error = np.abs(np.linalg.norm(normals.astype(np.float64), axis=-1) - 1)
                if np.nan_to_num(error, nan=np.inf).max(initial=0) > NORMAL_TOLERANCE:
                    self.finding(f"{prefix}/surface_normals", "normals not of unit length", place,
                                 f"| |n| - 1 | up to {np.nanmax(error):.3g}")

    def check_inside_fraction(self, prefix: str, labels: np.ndarray, volume, place: str) -> None:
        """Labels (N,) of one shape: not (almost) all outside, and the trailing uniform points'
        inside fraction plausible for the part volumes over the volume of the box they fill."""
        inside = int(labels.sum())
        if inside < MIN_INSIDE_FRACTION * len(labels):
            self.finding(f"{prefix}/occ_labels", "almost no inside labels", place,
                         f"{inside} of {len(labels)} points inside, fewer than {MIN_INSIDE_FRACTION:.0%}")
        volumes, n = self.part_volumes(), self.s.uniform
        if volumes is None or not n or len(labels) < n:
            return
        box = float(np.prod(np.subtract(volume[1], volume[0])))
        # Parts may overlap: the shape's volume lies between the largest part's and their sum.
        low, high = (min(float(v) / box, 1.0) for v in (volumes.max(initial=0.0), volumes.sum()))
        fraction = float(labels[-n:].mean())
        slack_low = VOLUME_SIGMAS * np.sqrt(low * (1 - low) / n)
        slack_high = VOLUME_SIGMAS * np.sqrt(high * (1 - high) / n)
        if not low * (1 - VOLUME_TOLERANCE) - slack_low <= fraction <= high * (1 + VOLUME_TOLERANCE) + slack_high:
            self.finding(f"{prefix}/occ_labels", "inside fraction of the uniform points implausible for the part "
                         "volumes", place, f"{fraction:.4g} inside, the part meshes fill {low:.4g}..{high:.4g} of "
                         f"the sampled box")

    def check_occupancy(self, ok: set[str]) -> None:
        self.check_samples("canonical", (), self.s.canonical_volume, "the canonical shape", ok)
        for t in range(self.dims["T"]):
            self.check_samples("poses", (t,), self.s.posed_volume, f"pose {t}", ok)

    # -------------------------------------------------------------- poses
    def check_poses(self, ok: set[str]) -> dict[str, np.ndarray] | None:
        """Checks the per-pose arrays; returns those fit for the view checks."""
        J = self.dims["J"]
        p = {k: self.read(f"poses/{k}") for k in ("joint_values", "joint_pivot", "joint_axis", "joint_value",
                                                  "object_pose") if f"poses/{k}" in ok}
        p = {k: v for k, v in p.items() if v is not None}
        if "joint_values" in p:
            q = p["joint_values"]
            bad = ~np.isfinite(q) | (q < self.lower - LIMIT_TOLERANCE) | (q > self.upper + LIMIT_TOLERANCE)
            for t, k in zip(*np.nonzero(bad), strict=True):
                self.finding("poses/joint_values", "joint values outside the joint limits", f"pose {t}",
                             f"joint {k}: {q[t, k]:.6g} not in [{self.lower[k]:.6g}, {self.upper[k]:.6g}]")
            for k, (low, high) in enumerate(self.sampling_ranges()):
                for t in np.nonzero(~((q[:, k] >= low - LIMIT_TOLERANCE) & (q[:, k] <= high + LIMIT_TOLERANCE)))[0]:
                    self.finding("poses/joint_values", "joint values outside the category's sampling range",
                                 f"pose {t}", f"joint {k}: {q[t, k]:.6g} not in [{low:.6g}, {high:.6g}]")
            if "joint_value" in p:
                relative = q - self.canonical
                relative[:, [t == "prismatic" for t in self.types]] /= self.diagonal
                error = np.abs(p["joint_value"].astype(np.float64) - relative)
                for t, k in zip(*np.nonzero(~(error <= VALUE_TOLERANCE)), strict=True):
                    self.finding("poses/joint_value", "differs from joint_values relative to canonical",
                                 f"pose {t}", f"joint {k}: {p['joint_value'][t, k]:.6g} vs {relative[t, k]:.6g}")
        if "joint_axis" in p and J:
            norm = np.linalg.norm(p["joint_axis"].astype(np.float64), axis=-1)
            for t, k in zip(*np.nonzero(~(np.abs(norm - 1) <= UNIT_TOLERANCE)), strict=True):
                self.finding("poses/joint_axis", "axes not of unit length", f"pose {t}",
                             f"joint {k}: |axis| = {norm[t, k]:.6g}")
            if "joint_pivot" in p:
                pivot = p["joint_pivot"].astype(np.float64)
                along = np.abs(np.einsum("tjk,tjk->tj", pivot - 0.5, p["joint_axis"].astype(np.float64)))
                for t, k in zip(*np.nonzero(~(along <= UNIT_TOLERANCE)), strict=True):
                    self.finding("poses/joint_pivot", "pivot is not the axis point closest to (0.5, 0.5, 0.5)",
                                 f"pose {t}", f"joint {k}: {along[t, k]:.3g} along the axis")
        if "object_pose" in p:
            for t in np.nonzero(_rigid_error(p["object_pose"]) > RIGID_TOLERANCE)[0]:
                self.finding("poses/object_pose", "not a rigid transform", f"pose {t}")
        return p

    def sampling_ranges(self) -> list[tuple[float, float]]:
        """Native (radians / metres) sampling range of each joint: the manifest's range in its unit,
        converted with this instance's limits (as ``datagen render`` samples them)."""
        from datagen.categories import JointRange

        ranges = []
        for k, spec in enumerate(self.s.info["joints"]):
            joint = JointRange(spec["name"], spec["type"], spec.get("parent", ""), spec.get("child", ""),
                               spec.get("unit", "rad"), tuple(spec["range"]), spec.get("canonical", 0.0))
            ranges.append(joint.native_range(self.lower[k], self.upper[k]))
            canonical = joint.native_canonical(self.lower[k], self.upper[k])
            if not abs(canonical - self.canonical[k]) <= LIMIT_TOLERANCE:
                self.problem("attrs/joint_canonical", f"joint {k}: {self.canonical[k]:.6g}, the manifest's canonical "
                                                      f"{spec.get('canonical')} {spec.get('unit')} is {canonical:.6g}")
        return ranges

    # -------------------------------------------------------------- views
    def motions(self, p: dict, t: int) -> np.ndarray | None:
        """(P + 1, 4, 4) NOCS-frame motion canonical -> pose ``t`` per part id (index 0 unused)."""
        if not {"joint_pivot", "joint_axis", "joint_value"} <= set(p):
            return None
        P = self.dims["P"]
        motions = np.tile(np.eye(4), (P + 1, 1, 1))
        for k in range(self.dims["J"]):
            local = joint_motion(self.types[k], p["joint_pivot"][t, k].astype(np.float64),
                                 p["joint_axis"][t, k].astype(np.float64), float(p["joint_value"][t, k]))
            motions[k + 2] = local @ motions[self.parents[k]]
        return motions

    def check_views(self, ok: set[str], p: dict) -> None:
        P, V, H, W = self.dims["P"], self.dims["V"], self.dims["H"], self.dims["W"]
        rows, cols = np.mgrid[0:H, 0:W]
        fields = ("depth", "mask", "part_ids", "nocs", "naocs", "intrinsics", "extrinsics", "joint_pivot_cam",
                  "joint_axis_cam", "gamma")
        for t in range(self.dims["T"]):
            d = {f: self.read(f"views/{f}", (t,)) for f in fields if f"views/{f}" in ok}
            d = {k: v for k, v in d.items() if v is not None}
            if "rgb" in ok:
                self.read("views/rgb", (t,))  # readable (decompresses)
            motions = self.motions(p, t)
            for v in range(V):
                self.check_view(t, v, {k: a[v] for k, a in d.items()}, p, motions, rows, cols, P)

    def check_view(self, t: int, v: int, d: dict, p: dict, motions, rows, cols, P: int) -> None:
        place = f"pose {t} view {v}"
        mask, part_ids, depth = d.get("mask"), d.get("part_ids"), d.get("depth")
        fg = None
        if mask is not None:
            if not np.all(mask <= 1):
                self.finding("views/mask", "values other than 0 and 1", place, f"values {np.unique(mask).tolist()}")
            fg = mask == 1
        if part_ids is not None:
            if part_ids.max(initial=0) > P:
                self.finding("views/part_ids", f"part ids above P = {P}", place, f"max {int(part_ids.max())}")
            if mask is not None and not np.array_equal(mask == 1, part_ids > 0):
                self.finding("views/mask", "mask != (part_ids > 0)", place,
                             f"{int(((mask == 1) != (part_ids > 0)).sum())} pixels")
            if fg is None:
                fg = part_ids > 0
        if fg is None:
            return
        if depth is not None:
            if not np.all(np.isfinite(depth)) or np.any(depth < 0):
                self.finding("views/depth", "negative or non-finite depth", place)
            if np.any(depth[~fg] != 0):
                self.finding("views/depth", "non-zero depth on background (mask 0)", place,
                             f"{int((depth[~fg] != 0).sum())} pixels")
            if not np.all(depth[fg] > 0):
                self.finding("views/depth", "depth not positive on the object (mask 1)", place,
                             f"{int((~(depth[fg] > 0)).sum())} pixels")
        nocs = d.get("nocs")
        for name, volume in (("nocs", self.s.posed_volume), ("naocs", self.s.canonical_volume)):
            values = d.get(name)
            if values is None:
                continue
            values = values.astype(np.float64)
            out = _outside(values[fg], *volume, RANGE_TOLERANCE)
            if out.any():
                which = "posed volume" if name == "nocs" else "padded cube"
                self.finding(f"views/{name}", f"foreground values outside the {which} or non-finite", place,
                             f"{int(out.sum())} pixels, volume {np.round(volume, 3).tolist()}")
            if np.any(values[~fg] != 0):
                self.finding(f"views/{name}", "non-zero on background", place,
                             f"{int(np.any(values[~fg] != 0, axis=-1).sum())} pixels")
        if nocs is not None and "naocs" in d and part_ids is not None:
            base = part_ids == 1
            if not np.array_equal(nocs[base], d["naocs"][base]):
                self.finding("views/naocs", "differs from nocs on the base part (which never moves)", place)
        K, E = d.get("intrinsics"), d.get("extrinsics")
        if K is not None:
            if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1])):
                self.finding("views/intrinsics", "not a pinhole K with positive focal lengths", place,
                             f"fx {K[0, 0]:.4g}, fy {K[1, 1]:.4g}, last row {K[2].tolist()}")
                K = None
        if E is not None and _rigid_error(E) > RIGID_TOLERANCE:
            self.finding("views/extrinsics", "not a rigid transform", place)
            E = None
        if "gamma" in d and not (np.isfinite(d["gamma"]) and d["gamma"] > 0):
            self.finding("views/gamma", "gamma not positive", place, f"{float(d['gamma'])}")
        for name in ("joint_axis_cam",):
            if name in d and self.dims["J"]:
                norm = np.linalg.norm(d[name].astype(np.float64), axis=-1)
                if not np.all(np.abs(norm - 1) <= UNIT_TOLERANCE):
                    self.finding(f"views/{name}", "axes not of unit length", place, f"|axis| {norm.round(6).tolist()}")
        if E is None or "object_pose" not in p:
            return
        cam_from_nocs = E @ p["object_pose"][t] @ self.object_from_nocs
        if "joint_pivot_cam" in d and "joint_pivot" in p and self.dims["J"]:
            pivot = p["joint_pivot"][t].astype(np.float64)
            expected = pivot @ cam_from_nocs[:3, :3].T + cam_from_nocs[:3, 3]
            error = np.abs(d["joint_pivot_cam"].astype(np.float64) - expected).max()
            if not error <= CAMERA_TOLERANCE:
                self.finding("views/joint_pivot_cam", "differs from extrinsics @ object_pose @ NOCS frame @ "
                             "joint_pivot", place, f"by up to {error:.3g} m")
        if "joint_axis_cam" in d and "joint_axis" in p and self.dims["J"]:
            axis = p["joint_axis"][t].astype(np.float64) @ cam_from_nocs[:3, :3].T
            axis /= np.linalg.norm(axis, axis=-1, keepdims=True).clip(1e-12)
            error = np.abs(d["joint_axis_cam"].astype(np.float64) - axis).max()
            if not error <= UNIT_TOLERANCE * 10:
                self.finding("views/joint_axis_cam", "differs from the NOCS joint_axis rotated into the camera",
                             place, f"by up to {error:.3g}")
        if K is None or depth is None or nocs is None or not fg.any():
            return
        z = depth[fg].astype(np.float64)
        cam = np.stack([(cols[fg] + 0.5 - K[0, 2]) / K[0, 0] * z, (rows[fg] + 0.5 - K[1, 2]) / K[1, 1] * z, z], -1)
        nocs_from_cam = np.linalg.inv(cam_from_nocs)
        expected = cam @ nocs_from_cam[:3, :3].T + nocs_from_cam[:3, 3]
        stored = nocs[fg].astype(np.float64)
        error = np.abs(expected - stored).max()
        if not error <= CONSISTENCY_TOLERANCE:
            self.finding("views/nocs", "differs from the depth back-projected through intrinsics, extrinsics, "
                         "object_pose and the NOCS frame", place, f"by up to {error:.3g} NOCS units")
        if motions is not None and "naocs" in d and part_ids is not None:
            ids = part_ids[fg]
            inverse = np.linalg.inv(motions)
            moved = np.einsum("nij,nj->ni", inverse[ids.clip(0, P)][:, :3, :3], stored) + inverse[ids.clip(0, P)][:, :3, 3]
            error = np.abs(moved - d["naocs"][fg].astype(np.float64)).max()
            if not error <= CONSISTENCY_TOLERANCE:
                self.finding("views/naocs", "differs from nocs moved back to the canonical articulation by the "
                             "joint labels", place, f"by up to {error:.3g} NOCS units")
