"""``datagen render``: plan a dataset, render its shards (in parallel, resumably), write the manifest.

A shard holds whole instances of one (category, split), so multi-view sets
across articulations stay inside one file. The local process pool renders one
instance per task (into a partial file of its own) and assembles each shard
from them when its last instance is done; one process, and each Ray task,
renders a whole shard. Every pose and view derives its seed from (seed,
category, split, instance, pose, view): outputs do not depend on ``--workers``,
``--backend`` or ``--shard``. A shard is written to a temporary name and renamed
when complete; a rerun removes partial files, skips complete shards and writes
the manifest last.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import multiprocessing.connection
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter that blosc-* datasets are stored with)
import numpy as np

from datagen import __version__
from datagen.articulated import ArticulatedObject
from datagen.categories import Category, get_category
from datagen.collisions import CollisionProbe
from datagen.config import FORMAT_VERSION, GEOMETRY_VERSION, RenderConfig, image_filters
from datagen.frames import joint_labels, nocs_frame, part_motions
from datagen.nocs import nocs_maps
from datagen.occupancy import OccupancyShape
from datagen.render.backends import check_backend, render_on_ray
from datagen.render.scene import apply_gamma, joint_ranges, sample_pose, sample_view
from datagen.seeding import derive_seed, rng_for
from datagen.sources import source_assets
from datagen.verify import check_rendered_instance, sha256_of

#: Procedural test instances use asset indices from here on, so the test set does
#: not change when the number of training instances does.
TEST_INDEX_OFFSET = 500_000
#: Instances used to bound a category's posed volume, and joint values per joint tried.
VOLUME_INSTANCES, VOLUME_STEPS = 16, 5
#: Up to this many joints the posed volume comes from a grid of VOLUME_STEPS values per joint;
#: beyond it (robot arms) from a conservative bound on each part's reach (:func:`_reach_balls`).
VOLUME_GRID_JOINTS = 3
RUN_RECORD = ".datagen/run.json"
#: Where a worker's time goes, as :func:`render_instance` reports it (seconds): the renderer's
#: start (once per process: GL context, programs); loading the asset; sampling poses and views
#: (cameras, lights, backgrounds); the render pass; maps (compositing, dtype conversion,
#: camera-frame labels); occupancy labels; storage (HDF5 writes and compression, assembly);
#: the check of each rendered instance before its shard is assembled (``write_instance``).
STAGES = ("startup", "asset", "sample", "render", "maps", "occupancy", "write", "verify")
#: HDF5 chunk cache of the files written (bytes). None: every chunk is written whole, so a cache
#: only delays the write; with a full disk the delayed write then failed in h5py's File.close
#: (see :func:`_new_h5`) instead of in the write that caused it.
WRITE_CHUNK_CACHE = 0
#: Free space below which a failed write is reported as a full disk.
DISK_FULL_BYTES = 16 << 20
#: A shard is not started unless the disk has this many times its estimated size free (running
#: out mid-write is handled too, see ``_new_h5``, but costs the work done so far).
DISK_HEADROOM = 1.25
#: Bytes per image pixel of the stored views before compression (rgb 3, depth 4, mask 1, part
#: ids 1, NOCS 6, NAOCS 6) and the fraction lzf keeps, with a margin (measured with lzf: 0.19 to
#: 0.23 of the raw size for ovens at 320x240 and laptops at 160x120, occupancy included).
RAW_BYTES_PER_PIXEL, COMPRESSED_FRACTION = 21, 0.3


class DiskFullError(OSError):
    """The output disk cannot hold the next shard (one line: free and needed bytes)."""

    def __init__(self, where: Path, free: int, needed: int):
        super().__init__(28, f"the disk is full: {free} bytes free at {where}, needed about {needed}")
        self.where, self.free, self.needed = where, free, needed

    def __reduce__(self):  # cross process boundaries with its fields (OSError pickles (errno, text))
        return DiskFullError, (self.where, self.free, self.needed)

    def __str__(self) -> str:
        return self.strerror


def estimate_shard_bytes(shard: ShardPlan, config: RenderConfig) -> int:
    """About how many bytes ``shard`` takes on disk (views, occupancy, part meshes)."""
    occ = config.occupancy
    views = len(shard.instances) * config.poses * config.views
    image = views * config.width * config.height * RAW_BYTES_PER_PIXEL
    samples = len(shard.instances) * (config.poses + 1) * ((occ.near + occ.uniform) * 7 + occ.surface * 12)
    return int((image + samples) * COMPRESSED_FRACTION) + (1 << 20)


@contextlib.contextmanager
def _quiet_hdf5_after_disk_full():
    """Drop what h5py prints after HDF5 ran out of space: every object it still holds then fails
    to close when freed, and Cython prints each failure (through ``sys.excepthook``, then
    ``sys.unraisablehook``). The write error itself is raised and reported once; anything else
    still reaches the previous hooks. The filters stay once the disk was full (HDF5's leftovers
    are freed later, up to the process's end)."""
    previous_except, previous_unraisable = sys.excepthook, sys.unraisablehook

    def except_hook(kind, value, traceback):
        if not (kind is RuntimeError and _is_disk_full(value)):
            previous_except(kind, value, traceback)

    def unraisable_hook(unraisable):
        if not ("h5py" in repr(getattr(unraisable, "object", "")) and _is_disk_full(unraisable.exc_value)):
            previous_unraisable(unraisable)

    sys.excepthook, sys.unraisablehook = except_hook, unraisable_hook
    full = False
    try:
        yield
    except (OSError, RuntimeError) as error:
        full = _is_disk_full(error)
        raise
    finally:
        if not full:
            sys.excepthook, sys.unraisablehook = previous_except, previous_unraisable


def _is_disk_full(error: BaseException) -> bool:
    text = str(error)
    return getattr(error, "errno", None) == 28 or "errno = 28" in text or "No space left" in text


# ---------------------------------------------------------------------------- plan
@dataclass(frozen=True)
class InstanceRef:
    """One dataset instance: procedural ``asset_index`` or a ``source`` asset folder."""

    category: str
    split: str
    index: int
    asset_index: int | None = None
    source: str | None = None

    @property
    def name(self) -> str:
        return f"{self.split}_{self.index:05d}"


@dataclass(frozen=True)
class ShardPlan:
    category: str
    split: str
    index: int
    instances: tuple[InstanceRef, ...]

    @property
    def relpath(self) -> str:
        return f"{self.category}/{self.split}/shard-{self.index:05d}.h5"


@dataclass
class DatasetPlan:
    config: RenderConfig
    shards: list[ShardPlan]
    volumes: dict[str, list[list[float]]] = field(default_factory=dict)  # category -> [low, high] NOCS
    broken: list[str] = field(default_factory=list)


def category_of(name: str, config: RenderConfig) -> Category:
    """The category ``name`` of ``config``: a manifest's, or the one derived from its source."""
    if config.derived_category is not None and config.derived_category.get("name") == name:
        from datagen.categories import category_from_table

        return category_from_table(config.derived_category, f"category derived from {config.source}")
    return get_category(name)


def _split_counts(config: RenderConfig, category: Category, available: int | None) -> dict[str, int]:
    test = category.test_instances if config.test_instances is None else config.test_instances
    if config.train_instances is not None:
        train = config.train_instances
    elif available is not None:
        train = max(available - test, 0)
    else:
        train = category.train_instances
    if available is not None and train + test > available:
        raise ValueError(f"--source has {available} usable {category.name} assets, {train} train + {test} test asked")
    return {"train": train, "test": test}


def plan_dataset(config: RenderConfig, on_broken: str = "stop", log: Callable[[str], None] = print) -> DatasetPlan:
    """Instances, shards and posed volumes of ``config`` (deterministic)."""
    shards: list[ShardPlan] = []
    plan = DatasetPlan(config, shards)
    for name in config.categories:
        category = category_of(name, config)
        refs: dict[str, list[InstanceRef]] = {}
        if config.source is None:
            counts = _split_counts(config, category, None)
            refs["train"] = [InstanceRef(name, "train", i, asset_index=i) for i in range(counts["train"])]
            refs["test"] = [InstanceRef(name, "test", i, asset_index=TEST_INDEX_OFFSET + i)
                            for i in range(counts["test"])]
        else:
            usable = []
            for folder in source_assets(config.source):
                try:
                    _check_source_asset(folder, category, config)
                    usable.append(folder)
                except ValueError as error:
                    if on_broken == "stop":
                        raise
                    plan.broken.append(f"{folder.name}: {error}")
                    log(f"skipping broken asset {folder.name}: {error}")
            order = rng_for(config.seed, "split", name).permutation(len(usable))
            counts = _split_counts(config, category, len(usable))
            chosen = [usable[i] for i in order]
            refs["train"] = [InstanceRef(name, "train", i, source=str(p)) for i, p in enumerate(chosen[:counts["train"]])]
            test_folders = chosen[counts["train"]:counts["train"] + counts["test"]]
            refs["test"] = [InstanceRef(name, "test", i, source=str(p)) for i, p in enumerate(test_folders)]
        for split, items in refs.items():
            for k in range(0, len(items), config.instances_per_shard):
                shards.append(ShardPlan(name, split, k // config.instances_per_shard,
                                        tuple(items[k:k + config.instances_per_shard])))
        sample = (refs["train"] + refs["test"])[:VOLUME_INSTANCES]
        plan.volumes[name] = posed_volume(category, [instance_object(r, config)[0] for r in sample], config)
    return plan


def _mapping_for(folder: Path, config: RenderConfig, category: Category):
    """The mapping of source asset ``folder``: ``--mapping`` (whole source, or per asset under
    "assets"), else the PartNet-Mobility table for such a folder, else None (the loader's default)."""
    return _mapping_and_label(folder, config, category)[0]


def _mapping_and_label(folder: Path, config: RenderConfig, category: Category) -> tuple[dict | None, str | None]:
    """(mapping, how errors name it: the file and the asset) of source asset ``folder``."""
    from datagen.sources import PARTNET_TABLE, is_partnet_folder, partnet_mapping

    name = folder.stem if folder.is_file() else folder.name
    if config.mapping is not None:
        from datagen.urdf import AssetError

        try:
            data = json.loads(Path(config.mapping).read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise AssetError(f"--mapping {config.mapping}: expected a readable JSON file: {error}") from error
        label = f"{config.mapping} (asset {name})"
        if isinstance(data, dict) and "assets" in data:
            entry = data["assets"].get(name, data.get("default"))
            if entry is None:
                raise AssetError(f'{config.mapping}: "assets" has no entry "{name}" and there is no "default"')
            return entry, f"{config.mapping} assets[\"{name}\"]"
        return data, label
    if config.derived_category is None and is_partnet_folder(folder):
        return partnet_mapping(folder, category), f"manifests/{PARTNET_TABLE} for {folder}"
    return None, None


def _load_source(folder: Path, category: Category, config: RenderConfig) -> ArticulatedObject:
    """A source asset loaded and conformed to ``category``'s frame and joint zeros."""
    from datagen.conventions import conform
    from datagen.urdf import load_articulated

    mapping, label = _mapping_and_label(folder, config, category)
    obj = load_articulated(folder, mapping=mapping, mapping_label=label)
    return conform(obj, category.up, category.front)


def _check_source_asset(folder: Path, category: Category, config: RenderConfig) -> None:
    """Refuse, naming the asset and the field, an asset that cannot satisfy ``category``."""
    obj = _load_source(folder, category, config)
    if config.derived_category is None and obj.part_names != category.parts:
        raise ValueError(f"{folder}: expected the parts {', '.join(category.parts)} (in that order), "
                         f"got {', '.join(obj.part_names)}")
    for spec, joint in zip(category.joints, obj.joints, strict=True):
        if spec.type != joint.type:
            raise ValueError(f"{folder}: joint {joint.name!r} is {joint.type}, category expects {spec.type}")
        if spec.unit == "fraction" and not joint.limited:
            raise ValueError(f"{folder}: joint {joint.name!r} has no limits; its range is a fraction of them")
        low, high = spec.native_range(joint.lower, joint.upper)
        if spec.range[0] < spec.range[1] and not low < high:
            raise ValueError(f"{folder}: joint {joint.name!r} (URDF {joint.source!r}): its limits "
                             f"[{joint.lower:.6g}, {joint.upper:.6g}] (from the category's zero) leave none of the "
                             f"category's range {list(spec.range)} {spec.unit}")
    for part in obj.parts if config.derived_category is None else ():
        if not part.mesh.area > 0:
            raise ValueError(f"{folder}: part {part.name!r} (links {', '.join(part.links) or 'none'}) has no surface; "
                             "every part of the category must be visible")


# ------------------------------------------------------------------ instances
def instance_object(ref: InstanceRef, config: RenderConfig) -> tuple[ArticulatedObject, np.ndarray]:
    """The scaled articulated object of ``ref`` and its scale (3,)."""
    from datagen.procedural import build_instance, write_asset
    from datagen.urdf import load_articulated

    category = category_of(ref.category, config)
    if ref.source is None:
        spec = build_instance(category.generator, ref.asset_index, config.seed)
        with tempfile.TemporaryDirectory(prefix="datagen-asset-") as tmp:
            obj = load_articulated(write_asset(spec, tmp))
    else:
        obj = _load_source(Path(ref.source), category, config)
    low, high = config.scene.scale_range
    scale = rng_for(config.seed, "scale", ref.category, ref.split, ref.index).uniform(low, high, 3)
    return obj.scaled(scale), scale


def posed_volume(category: Category, objects: list[ArticulatedObject], config: RenderConfig) -> list[list[float]]:
    """NOCS box holding every sampled articulation of ``objects`` plus padding, on a 0.05 grid."""
    pad = config.occupancy.padding
    low, high = np.full(3, -pad), np.full(3, 1 + pad)
    for obj in objects:
        lo, hi, canonical = joint_ranges(category, obj)
        frame = nocs_frame(obj, canonical, category.up, category.front)
        if len(lo) > VOLUME_GRID_JOINTS:  # a grid over many joints is too big: bound their reach instead
            for centre, radius in _reach_balls(obj, lo, hi):
                c = frame.to_nocs(centre[None])[0]
                low = np.minimum(low, c - radius / frame.diagonal - pad)
                high = np.maximum(high, c + radius / frame.diagonal + pad)
            continue
        grids = [np.linspace(a, b, VOLUME_STEPS) for a, b in zip(lo, hi, strict=True)]
        for values in itertools.product(*grids):
            points = frame.to_nocs(obj.posed_mesh(np.array(values)).vertices)
            low = np.minimum(low, points.min(0) - pad)
            high = np.maximum(high, points.max(0) + pad)
    step = 0.05
    return [(np.floor(low / step - 1e-9) * step).round(4).tolist(), (np.ceil(high / step + 1e-9) * step).round(4).tolist()]


def _reach_balls(obj: ArticulatedObject, low: np.ndarray, high: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """Balls (centre (3,), radius; object frame, metres) that hold every part at every joint value
    in [low, high]: the base's bounding sphere, and for each moving part a ball about the first
    joint origin of its chain (fixed in the base) whose radius adds, down the chain, the distance
    between consecutive joint origins (kept by a revolute parent, stretched by a prismatic
    parent's travel) and the part's own extent about its joint origin."""
    base = obj.parts[0].mesh.vertices
    balls = [((base.min(0) + base.max(0)) / 2, float(np.linalg.norm(base.max(0) - base.min(0)) / 2))]
    reach: dict[int, tuple[np.ndarray, float]] = {}  # part id -> (chain centre, reach of its joint origin)
    for k, joint in enumerate(obj.joints):
        travel = float(max(abs(low[k]), abs(high[k]))) if joint.type == "prismatic" else 0.0
        if joint.parent == 1:
            centre, radius = joint.origin, travel
        else:
            centre, parent_reach = reach[joint.parent]
            parent_joint = obj.joints[joint.parent - 2]
            radius = parent_reach + float(np.linalg.norm(joint.origin - parent_joint.origin)) + travel
        reach[joint.child] = (centre, radius)
        vertices = obj.parts[joint.child - 1].mesh.vertices
        extent = float(np.linalg.norm(vertices - joint.origin, axis=1).max()) if len(vertices) else 0.0
        balls.append((np.asarray(centre, dtype=np.float64), radius + extent))
    return balls


# ---------------------------------------------------------------------- render
_RENDERERS: dict = {}


def _renderer_key(config: RenderConfig) -> tuple:
    return config.renderer, config.width, config.height, config.antialias


def _renderer(config: RenderConfig):
    """One renderer per process and settings (EGL contexts cannot be shared across processes)."""
    from datagen.render import make_renderer

    key = _renderer_key(config)
    if key not in _RENDERERS:
        _RENDERERS[key] = make_renderer(*key)
    return _RENDERERS[key]


def _create(group: h5py.Group, name: str, shape, dtype, config: RenderConfig, chunks=None):
    """A dataset; chunked ones (the images) with the filters of ``config.compression``."""
    filters = image_filters(config.compression) if chunks else {}
    return group.create_dataset(name, shape=shape, dtype=dtype, chunks=chunks, **filters)


def _occupancy_arrays(samples) -> dict[str, np.ndarray]:
    """The stored occupancy arrays of ``samples`` by dataset name, in their stored dtypes."""
    return {"occ_points": samples.points.astype(np.float16), "occ_labels": samples.labels,
            "surface_points": samples.surface_points.astype(np.float16),
            "surface_normals": samples.surface_normals.astype(np.float16)}


def render_instance(h5: h5py.File, ref: InstanceRef, config: RenderConfig, volume, on_views=None,
                    poses: tuple[int, int] | None = None) -> dict:
    """Render every pose and view of ``ref`` into group ``/<ref.name>`` of ``h5``; returns timings (s).

    ``poses=(first, stop)`` renders only those poses (every dataset keeps its full size), and
    the canonical occupancy only with the first pose, for :func:`merge_pose_ranges`.
    """
    first_pose, stop_pose = (0, config.poses) if poses is None else poses
    timings = dict.fromkeys(STAGES, 0.0)
    t0 = time.perf_counter()
    category = category_of(ref.category, config)
    obj, scale = instance_object(ref, config)
    _, _, canonical = joint_ranges(category, obj)
    frame = nocs_frame(obj, canonical, category.up, category.front)
    t1 = time.perf_counter()
    first = _renderer_key(config) not in _RENDERERS
    renderer = _renderer(config)
    renderer.load([p.mesh for p in obj.parts])  # the first load also compiles the programs
    T, V, H, W, J, P = config.poses, config.views, config.height, config.width, len(obj.joints), len(obj.parts)
    seed_keys = (config.seed, ref.category, ref.split, ref.index)
    timings["asset"] += (t1 - t0) if first else time.perf_counter() - t0
    timings["startup"] += (time.perf_counter() - t1) if first else 0.0

    g = h5.create_group(ref.name)
    g.attrs.update({
        "index": ref.index, "asset": obj.name, "source": ref.source or f"procedural:{category.generator}",
        "asset_index": -1 if ref.asset_index is None else ref.asset_index, "seed": derive_seed(*seed_keys),
        "scale": scale, "nocs_rotation": frame.rotation, "nocs_center": frame.center,
        "nocs_diagonal": frame.diagonal, "part_names": list(obj.part_names), "joint_names": list(obj.joint_names),
        "joint_types": [j.type for j in obj.joints], "joint_parents": obj.parent_parts,
        "joint_lower": [j.lower for j in obj.joints], "joint_upper": [j.upper for j in obj.joints],
        "joint_canonical": canonical,
        # Where the asset's limits cut the category's range (a real asset may not open as far).
        "joint_sample_range": np.array([spec.native_range(j.lower, j.upper) for spec, j in
                                        zip(category.joints, obj.joints, strict=True)]).reshape(-1, 2),
        "joint_range_clipped": np.array([spec.clipped(j.lower, j.upper) for spec, j in
                                         zip(category.joints, obj.joints, strict=True)], dtype=bool),
        "conversion": json.dumps(obj.metadata.get("conversion", {}), sort_keys=True),
    })
    for part in obj.parts:
        g.create_dataset(f"parts/{part.name}/vertices", data=part.mesh.vertices.astype(np.float32))
        g.create_dataset(f"parts/{part.name}/faces", data=part.mesh.faces.astype(np.int32))

    occ = config.occupancy
    pad = occ.padding
    t0 = time.perf_counter()
    occupancy_shape = OccupancyShape([p.mesh for p in obj.parts])  # prepared once, in the parts' frames
    if first_pose == 0:
        samples = occupancy_shape.samples(frame.matrix @ obj.part_transforms(canonical),
                                          (np.full(3, -pad), np.full(3, 1 + pad)), occ.near, occ.uniform,
                                          occ.surface, (occ.sigma_far, occ.sigma_near),
                                          rng_for(*seed_keys, "occupancy"))
        for key, value in _occupancy_arrays(samples).items():
            g.create_dataset(f"canonical/{key}", data=value)
    timings["occupancy"] += time.perf_counter() - t0

    n_occ = occ.near + occ.uniform
    # per-pose and per-view labels are small: kept here and written once at the end
    pose_labels = {key: np.zeros(shape, dtype) for key, shape, dtype in (
        ("joint_values", (T, J), np.float64), ("joint_pivot", (T, J, 3), np.float32),
        ("joint_axis", (T, J, 3), np.float32), ("joint_value", (T, J), np.float32),
        ("object_pose", (T, 4, 4), np.float64))}
    view_labels = {key: np.zeros(shape, dtype) for key, shape, dtype in (
        ("intrinsics", (T, V, 3, 3), np.float64), ("extrinsics", (T, V, 4, 4), np.float64),
        ("joint_pivot_cam", (T, V, J, 3), np.float32), ("joint_axis_cam", (T, V, J, 3), np.float32),
        ("gamma", (T, V), np.float32), ("seed", (T, V), np.int64))}
    occupancy = {key: _create(g, f"poses/{key}", shape, dtype, config) for key, shape, dtype in (
        ("occ_points", (T, n_occ, 3), np.float16), ("occ_labels", (T, n_occ), np.uint8),
        ("surface_points", (T, occ.surface, 3), np.float16), ("surface_normals", (T, occ.surface, 3), np.float16))}
    image_sets = {
        "rgb": ((H, W, 3), np.uint8), "depth": ((H, W), np.float32), "mask": ((H, W), np.uint8),
        "part_ids": ((H, W), np.uint8), "nocs": ((H, W, 3), np.float16), "naocs": ((H, W, 3), np.float16),
    }
    # one chunk per view; the V views of a pose are gathered here and written in one call per
    # array (dataset handles kept: each h5py group lookup and small write costs ~0.1-0.2 ms)
    images = {key: _create(g, f"views/{key}", (T, V, *shape), dtype, config, chunks=(1, 1, *shape))
              for key, (shape, dtype) in image_sets.items()}
    pose_images = {key: np.empty((V, *shape), dtype) for key, (shape, dtype) in image_sets.items()}

    probe = CollisionProbe(obj, canonical, rng_for(*seed_keys, "probes"))
    for t in range(first_pose, stop_pose):
        t0 = time.perf_counter()
        pose = sample_pose(rng_for(*seed_keys, "pose", t), category, obj, frame, config.scene, probe)
        labels = joint_labels(obj, pose.values, canonical, frame)
        naocs_from_nocs = np.concatenate([np.eye(4)[None], np.linalg.inv(part_motions(labels, P))])
        timings["sample"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        posed = occupancy_shape.samples(frame.matrix @ obj.part_transforms(pose.values), volume, occ.near,
                                        occ.uniform, occ.surface, (occ.sigma_far, occ.sigma_near),
                                        rng_for(*seed_keys, "occupancy", t))
        timings["occupancy"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        pose_labels["joint_values"][t] = pose.values
        pose_labels["joint_pivot"][t] = [lab.pivot for lab in labels]
        pose_labels["joint_axis"][t] = [lab.axis for lab in labels]
        pose_labels["joint_value"][t] = [lab.value for lab in labels]
        pose_labels["object_pose"][t] = pose.object_pose
        for key, value in _occupancy_arrays(posed).items():
            occupancy[key][t] = value
        timings["write"] += time.perf_counter() - t0

        part_poses = pose.object_pose @ obj.part_transforms(pose.values)
        nocs_from_world = frame.matrix @ np.linalg.inv(pose.object_pose)
        world_from_nocs = pose.object_pose @ frame.inverse
        pivots = np.array([lab.pivot for lab in labels]).reshape(J, 3)
        axes = np.array([lab.axis for lab in labels]).reshape(J, 3)
        for v in range(V):
            t0 = time.perf_counter()
            view_seed = derive_seed(*seed_keys, "view", t, v)
            view = sample_view(np.random.default_rng(view_seed), category, obj, frame, pose, W, H, config.scene)
            t1 = time.perf_counter()
            out = renderer.render(part_poses, view.camera, view.appearance, nocs_from_world, naocs_from_nocs,
                                  maps_dtype=np.float16)  # the stored dtype, converted by the readback
            t2 = time.perf_counter()
            mask = out.part_ids > 0
            if out.nocs is None:  # a backend without NOCS targets: back-project its depth
                out.nocs, out.naocs = nocs_maps(out.depth, out.part_ids, view.camera, nocs_from_world,
                                                naocs_from_nocs)
            # stored dtypes converted here, in numpy: HDF5's own float32 -> float16 and bool -> uint8
            # conversions made the writes about 2x slower (measured, benchmark perf datagen)
            pose_images["rgb"][v] = apply_gamma(np.where(mask[..., None], out.rgb, view.background), view.gamma)
            pose_images["depth"][v] = out.depth
            pose_images["mask"][v] = mask
            pose_images["part_ids"][v] = out.part_ids
            pose_images["nocs"][v] = out.nocs
            pose_images["naocs"][v] = out.naocs
            cam_from_nocs = view.camera.extrinsics @ world_from_nocs
            view_labels["intrinsics"][t, v] = view.camera.intrinsics
            view_labels["extrinsics"][t, v] = view.camera.extrinsics
            view_labels["joint_pivot_cam"][t, v] = pivots @ cam_from_nocs[:3, :3].T + cam_from_nocs[:3, 3]
            axes_cam = axes @ cam_from_nocs[:3, :3].T
            view_labels["joint_axis_cam"][t, v] = axes_cam / np.linalg.norm(axes_cam, axis=-1,
                                                                            keepdims=True).clip(1e-12)
            view_labels["gamma"][t, v] = view.gamma
            view_labels["seed"][t, v] = view_seed
            timings["sample"] += t1 - t0
            timings["render"] += t2 - t1
            timings["maps"] += time.perf_counter() - t2
        t0 = time.perf_counter()
        for key, value in pose_images.items():
            images[key][t] = value
        timings["write"] += time.perf_counter() - t0
        if on_views is not None:
            on_views(V)
    t0 = time.perf_counter()
    for group, arrays in (("poses", pose_labels), ("views", view_labels)):
        for key, value in arrays.items():
            g.create_dataset(f"{group}/{key}", data=value)
    timings["write"] += time.perf_counter() - t0
    return timings


# ---------------------------------------------------------------------- shards
def shard_complete(path: Path, config_hash: str) -> bool:
    """True when ``path`` is a finished shard of the dataset ``config_hash``."""
    try:
        with h5py.File(path, "r") as f:
            return bool(f.attrs.get("complete", False)) and f.attrs.get("config_hash") == config_hash
    except OSError:
        return False


def write_shard(shard: ShardPlan, config: RenderConfig, out: Path, volume, on_views=None) -> dict:
    """Render ``shard`` to ``out/<relpath>`` atomically, instance after instance, through the
    same instance files and assembly as the process pool (so the shard holds the same arrays
    whichever way it was made); returns its timings."""
    final = out / shard.relpath
    prepare_shard(final)
    timings: dict[str, float] = {}
    needed = estimate_shard_bytes(shard, config)
    free = shutil.disk_usage(final.parent).free
    if free < DISK_HEADROOM * needed:
        raise DiskFullError(final.parent, free, int(DISK_HEADROOM * needed))
    try:
        parts = {}
        for ref in shard.instances:
            parts[ref.name], t = write_instance(shard, ref, config, out, volume, on_views)
            for key, value in t.items():
                timings[key] = timings.get(key, 0.0) + value
        timings["write"] = timings.get("write", 0.0) + assemble_shard(shard, config, out, parts)
    except BaseException:
        prepare_shard(final)  # no partial files left behind
        raise
    return timings


def prepare_shard(final: Path) -> None:
    """Make ``final``'s folder and remove what a killed run left of it (its partial files)."""
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_partials(final)


def remove_partials(final: Path) -> None:
    """Delete the partial files (instances, the shard's own temporary) a killed run left beside
    ``final``. Also for a complete shard: a kill after its rename, before its instance files are
    deleted (:func:`assemble_shard`), leaves them beside the finished file."""
    for stale in final.parent.glob(f"{final.name}.partial-*"):
        stale.unlink(missing_ok=True)


def write_instance(shard: ShardPlan, ref: InstanceRef, config: RenderConfig, out: Path, volume,
                   on_views=None, poses: tuple[int, int] | None = None) -> tuple[str, dict]:
    """Render one instance of ``shard`` (or only ``poses=(first, stop)`` of it) into a partial
    file of its own beside the shard, for :func:`assemble_shard` (so that the instances of one
    shard can render in parallel); returns the file's path and the timings. Call
    :func:`prepare_shard` for the shard first."""
    final = out / shard.relpath
    part = "" if poses is None else f"-poses{poses[0]}"
    path = final.with_name(f"{final.name}.partial-{ref.name}{part}-{os.getpid()}")
    try:
        with _new_h5(path) as h5:
            timings = render_instance(h5, ref, config, volume, on_views, poses)
    except (OSError, RuntimeError) as error:  # h5py raises RuntimeError when closing onto a full disk
        path.unlink(missing_ok=True)
        raise _write_error(final, error, estimate_shard_bytes(shard, config), f" (instance {ref.name})") from error
    if poses is None:  # a pose range is checked once its instance is whole (merge_pose_ranges)
        timings["verify"] = check_instance(shard, ref, config, path, volume)
    return str(path), timings


def check_instance(shard: ShardPlan, ref: InstanceRef, config: RenderConfig, path: str | Path, volume) -> float:
    """Run verify's checks on the whole rendered instance ``ref`` in file ``path`` before it goes
    into its shard (``datagen.verify.check_rendered_instance``): a problem deletes the file and
    raises ``ValueError`` naming the asset, so no shard is ever marked complete with data verify
    rejects. Returns the seconds taken."""
    t0 = time.perf_counter()
    problems = check_rendered_instance(path, ref.name, shard.category, shard.split, config.to_dict(),
                                       category_info(shard.category, config, volume), config.poses, config.views)
    if problems:
        Path(path).unlink(missing_ok=True)
        asset = ref.source or f"procedural {ref.category} instance {ref.asset_index}"
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ValueError(f"{asset}: the rendered instance fails datagen verify, so shard {shard.relpath} is not "
                         f"marked complete: {problems[0].field}: {problems[0].message}{more}")
    return time.perf_counter() - t0


def merge_pose_ranges(ref: InstanceRef, parts: list[tuple[tuple[int, int], str]]) -> str:
    """Merge the files of one instance rendered in pose ranges (``parts``: ((first, stop), path),
    the first from pose 0) into the first file, which is returned; the others are deleted.
    Compressed chunks are copied as stored; HDF5's object copy in :func:`assemble_shard` then
    lays the instance out as if it had been rendered whole (the same arrays)."""
    (_, target), *others = sorted(parts)
    with h5py.File(target, "r+") as dst:
        group = dst[ref.name]
        for (first, stop), path in others:
            with h5py.File(path, "r") as src:
                for prefix in ("poses", "views"):
                    for key, source in src[f"{ref.name}/{prefix}"].items():
                        _copy_poses(source, group[f"{prefix}/{key}"], first, stop)
            Path(path).unlink()
    return target


def _copy_poses(source: h5py.Dataset, target: h5py.Dataset, first: int, stop: int) -> None:
    """Poses [first, stop) (the leading axis) of ``source`` into ``target``, chunks as stored."""
    if source.chunks is None:
        target[first:stop] = source[first:stop]
        return
    # one chunk per view: (1, 1, H, W[, C]); a compressed chunk copied without decoding it
    for index in itertools.product(range(first, stop), *(range(0, n, c) for n, c in
                                                          zip(source.shape[1:], source.chunks[1:], strict=True))):
        mask, data = source.id.read_direct_chunk(index)
        target.id.write_direct_chunk(index, data, mask)


def assemble_shard(shard: ShardPlan, config: RenderConfig, out: Path, parts: dict[str, str]) -> float:
    """Write ``shard`` atomically from the instance files of :func:`write_instance` (``parts``:
    instance name -> path; groups copied as stored, compressed chunks and all), then delete them.
    Returns the seconds taken."""
    start = time.perf_counter()

    def fill(h5: h5py.File) -> None:
        for ref in shard.instances:
            with h5py.File(parts[ref.name], "r") as part:
                part.copy(part[ref.name], h5, name=ref.name)

    _write_atomically(out / shard.relpath, shard, config, fill)
    for path in parts.values():
        Path(path).unlink(missing_ok=True)
    return time.perf_counter() - start


def _write_atomically(final: Path, shard: ShardPlan, config: RenderConfig, fill: Callable[[h5py.File], None]) -> None:
    """Write the shard file ``final`` under a temporary name: root attributes, ``fill(h5)``, then
    ``complete``, fsync and rename into place."""
    partial = final.with_name(f"{final.name}.partial-{os.getpid()}")
    try:
        with _new_h5(partial) as h5:
            h5.attrs.update({"format_version": FORMAT_VERSION, "category": shard.category, "split": shard.split,
                             "shard_index": shard.index, "config_hash": config.hash, "complete": False,
                             "instances": [r.name for r in shard.instances]})
            fill(h5)
            h5.attrs["complete"] = True
        with open(partial, "rb") as f:
            os.fsync(f.fileno())
        os.replace(partial, final)
    except (OSError, RuntimeError) as error:  # h5py raises RuntimeError when closing onto a full disk
        partial.unlink(missing_ok=True)
        raise _write_error(final, error, estimate_shard_bytes(shard, config)) from error
    finally:
        partial.unlink(missing_ok=True)


@contextlib.contextmanager
def _new_h5(path: Path):
    """An HDF5 file created at ``path`` for writing, flushed at the end of the block.

    A failed block leaves the file emptied before it is closed: closing flushes what HDF5
    still holds, and such a flush failing on a full disk inside h5py's ``File.close`` left
    h5py in a state that crashed the interpreter at exit (h5py 3.16 / HDF5 2.0, measured).
    """
    h5 = h5py.File(path, "w", libver="latest", rdcc_nbytes=WRITE_CHUNK_CACHE)
    try:
        with _quiet_hdf5_after_disk_full():
            yield h5
            h5.flush()
    except BaseException:
        os.truncate(path, 0)  # the file is garbage now; freeing its space lets the close succeed
        try:
            h5.close()
        except (OSError, RuntimeError):
            pass  # a second symptom of the error being raised, which is the one to report
        raise
    h5.close()


def _write_error(final: Path, error: OSError | RuntimeError, needed: int, what: str = "") -> OSError:
    """The error to raise for a failed write of shard ``final``: :class:`DiskFullError` (one line,
    free and needed bytes) when the disk ran out, else an ``OSError`` naming the shard."""
    free = shutil.disk_usage(final.parent).free
    if _is_disk_full(error) or free < DISK_FULL_BYTES:
        return DiskFullError(final.parent, free, needed)
    return OSError(f"writing shard {final}{what}: {getattr(error, 'strerror', None) or error}")


# ------------------------------------------------------------------- manifest
def category_info(name: str, config: RenderConfig, posed_volume) -> dict:
    """The manifest's entry for category ``name``: parts, joints, canonical and posed volumes
    (and the derived category's table for a URDF rendered without one)."""
    c = category_of(name, config)
    info = {
        "parts": list(c.parts), "joints": [{"name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
                                            "unit": j.unit, "range": list(j.range), "canonical": j.canonical}
                                           for j in c.joints],
        "canonical_volume": [[-config.occupancy.padding] * 3, [1 + config.occupancy.padding] * 3],
        "posed_volume": [list(map(float, v)) for v in posed_volume],
    }
    if config.derived_category is not None and config.derived_category.get("name") == name:
        info["derived"] = config.derived_category
    return info


def write_manifest(out: Path, plan: DatasetPlan, checksums: dict[str, str] | None = None) -> dict:
    """Write ``manifest.json`` (atomically) and ``DATASET_CARD.md`` for a complete ``plan``;
    ``checksums``: sha256 by shard relpath of the shards this run wrote (the others are hashed here)."""
    config = plan.config
    checksums = checksums or {}
    shards, splits, total_bytes, total_views = [], {}, 0, 0
    for shard in plan.shards:
        path = out / shard.relpath
        if not shard_complete(path, config.hash):
            raise ValueError(f"shard {shard.relpath} is missing or incomplete; run the same command again")
        size = path.stat().st_size
        views = len(shard.instances) * config.poses * config.views
        shards.append({"path": shard.relpath, "category": shard.category, "split": shard.split,
                       "instances": [r.name for r in shard.instances], "poses": config.poses,
                       "views": views, "bytes": size,
                       "sha256": checksums.get(shard.relpath) or sha256_of(path)})
        splits.setdefault(shard.category, {}).setdefault(shard.split, []).extend(r.name for r in shard.instances)
        total_bytes += size
        total_views += views
    categories = {}
    for name in config.categories:
        categories[name] = category_info(name, config, plan.volumes[name])
        splits.setdefault(name, {}).setdefault("train", [])
        splits[name].setdefault("test", [])
    manifest = {
        "format_version": FORMAT_VERSION, "generator": _generator_info(),
        "config": config.to_dict(), "config_hash": config.hash, "seed": config.seed,
        "categories": categories, "splits": splits, "shards": shards, "broken_assets": plan.broken,
        "totals": {"views": total_views, "bytes": total_bytes, "shards": len(shards)},
    }
    card = (Path(__file__).resolve().parents[1] / "dataset_card.md").read_text().format(
        format_version=FORMAT_VERSION, generator_version=_generator_text(), seed=config.seed, config_hash=config.hash,
        categories=", ".join(config.categories), num_views=total_views, num_shards=len(shards),
        total_bytes=f"{total_bytes / 1e6:.1f} MB", compression=config.compression,
        colour_sampling="4x MSAA (antialias)" if config.antialias else "centre-sampled (no anti-aliasing)",
        occ_near=config.occupancy.near,
        occ_uniform=config.occupancy.uniform, occ_surface=config.occupancy.surface)
    _atomic_write(out / "DATASET_CARD.md", card)
    _atomic_write(out / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    return manifest


def _generator_info() -> dict:
    """What made the dataset: the generator's version and its procedural geometry's."""
    from importlib.metadata import version

    return {"name": "datagen", "version": __version__, "geometry_version": GEOMETRY_VERSION,
            "manifold3d": version("manifold3d")}


def _generator_text() -> str:
    info = _generator_info()
    return f"{info['version']} (procedural geometry v{info['geometry_version']}, manifold3d {info['manifold3d']})"


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except OSError as error:
        free = shutil.disk_usage(path.parent).free
        tmp.unlink(missing_ok=True)
        if _is_disk_full(error):
            raise DiskFullError(path.parent, free, len(text.encode())) from error
        raise


# ------------------------------------------------------------------------- run
def prepare_output(out: Path, config: RenderConfig, overwrite: bool) -> None:
    """Claim ``out`` for ``config``: refuse a different config unless ``overwrite``."""
    record = out / RUN_RECORD
    try:
        out.mkdir(parents=True, exist_ok=True)
        if record.exists():
            previous = json.loads(record.read_text())
            if previous.get("config_hash") != config.hash:
                if not overwrite:
                    raise ValueError(f"{out} holds a dataset with another config (hash {previous.get('config_hash')},"
                                     f" this run {config.hash}); use --overwrite to replace it or --out elsewhere")
                for name in set(previous.get("config", {}).get("categories", [])) | set(config.categories):
                    shutil.rmtree(out / name, ignore_errors=True)
                for name in ("manifest.json", "DATASET_CARD.md"):
                    (out / name).unlink(missing_ok=True)
        elif overwrite:
            for name in config.categories:
                shutil.rmtree(out / name, ignore_errors=True)
            (out / "manifest.json").unlink(missing_ok=True)
        record.parent.mkdir(exist_ok=True)
        _atomic_write(record, json.dumps({"config_hash": config.hash, "config": config.to_dict()}, indent=2))
    except PermissionError as error:
        raise ValueError(f"output folder {out} is not writable: {error.strerror}") from error


_QUEUE = None


def _init_worker(queue) -> None:
    global _QUEUE
    _QUEUE = queue
    # llvmpipe's raster threads are pinned by datagen.render.pyrender_backend (determinism).
    # a worker outlived a `kill -9` of the run and kept rendering into a shard that the next
    # run resumes: leave as soon as the parent is gone
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_with, args=(parent.sentinel,), daemon=True).start()


def _exit_with(sentinel) -> None:
    multiprocessing.connection.wait([sentinel])
    os._exit(1)


def _worker(shard: ShardPlan, ref: InstanceRef, config: RenderConfig, out: str, volume,
            poses: tuple[int, int] | None) -> tuple[str, dict]:
    return write_instance(shard, ref, config, Path(out), volume, on_views=lambda n: _QUEUE.put(n), poses=poses)


def _pool_units(todo: list[ShardPlan], poses: int, workers: int) -> list[tuple]:
    """Tasks (shard, instance, pose range or None for all) in plan order: one per instance,
    but the last ``workers`` instances split into ``workers`` pose ranges each, so that the
    workers finish together (with whole instances the last one ran alone)."""
    units = [(s, ref, None) for s in todo for ref in s.instances]
    if workers < 2 or poses < 2:
        return units
    bounds = np.linspace(0, poses, min(workers, poses) + 1).round().astype(int)
    tail = units[-workers:]
    return units[:-workers] + [(s, ref, (int(a), int(b))) for s, ref, _ in tail
                               for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def _render_instances_in_pool(todo: list[ShardPlan], config: RenderConfig, out: Path, volumes: dict, workers: int,
                              on_views: Callable[[int], None], checksums: dict[str, str] | None = None) -> dict:
    """Render ``todo`` on ``workers`` processes, one task per instance (the last ones per pose
    range, see :func:`_pool_units`), in plan order: every worker stays busy to the end (a task
    per shard left one worker idle through the last shard). Each shard is assembled from its
    instance files, in the plan's order, as soon as its last instance is done, and its sha256
    put in ``checksums`` (by relpath) while the workers render on (hashed at the end, a 4640-view
    dataset's 1 GB took 1.2-1.8 s of one core with the other idle). Returns the summed timings."""
    timings: dict[str, float] = {}
    for shard in todo:
        prepare_shard(out / shard.relpath)
    units = _pool_units(todo, config.poses, workers)
    ranges: dict[tuple[str, str], int] = {}  # (shard, instance) -> pose-range tasks
    for shard, ref, _ in units:
        ranges[shard.relpath, ref.name] = ranges.get((shard.relpath, ref.name), 0) + 1
    pieces: dict[tuple[str, str], list] = {key: [] for key in ranges}  # done: ((first, stop), path)
    parts: dict[str, dict[str, str]] = {s.relpath: {} for s in todo}  # shard -> instance -> whole file
    ctx = get_context("spawn")
    # views done, from the workers (inherited at their start; no manager process that a kill -9
    # of this one would leave behind)
    queue = ctx.Queue()
    try:
        with ProcessPoolExecutor(min(workers, len(units)), mp_context=ctx, initializer=_init_worker,
                                 initargs=(queue,)) as pool:
            pending = {pool.submit(_worker, s, ref, config, str(out), volumes[s.category], poses): (s, ref, poses)
                       for s, ref, poses in units}
            try:
                while pending:
                    done, _ = wait(pending, timeout=0.2)
                    while not queue.empty():
                        on_views(queue.get())
                    for future in done:
                        shard, ref, poses = pending.pop(future)
                        path, t = _result(future, shard, out, config)
                        for key, value in t.items():
                            timings[key] = timings.get(key, 0.0) + value
                        key = shard.relpath, ref.name
                        pieces[key].append((poses or (0, config.poses), path))
                        if len(pieces[key]) < ranges[key]:
                            continue
                        start = time.perf_counter()
                        done_pieces = pieces.pop(key)
                        whole = done_pieces[0][1] if len(done_pieces) == 1 else merge_pose_ranges(ref, done_pieces)
                        timings["write"] = timings.get("write", 0.0) + time.perf_counter() - start
                        if len(done_pieces) > 1:
                            timings["verify"] = timings.get("verify", 0.0) + check_instance(
                                shard, ref, config, whole, volumes[shard.category])
                        parts[shard.relpath][ref.name] = whole
                        if len(parts[shard.relpath]) == len(shard.instances):
                            timings["write"] += assemble_shard(shard, config, out, parts.pop(shard.relpath))
                            if checksums is not None:
                                checksums[shard.relpath] = sha256_of(out / shard.relpath)
            except BaseException:
                for future in pending:  # fail now, not after every queued instance has rendered
                    future.cancel()
                raise
    except BaseException:
        for relpath in parts:  # the shards not assembled: no partial files left behind
            prepare_shard(out / relpath)
        raise
    while not queue.empty():  # the workers have exited: everything they sent is here
        on_views(queue.get())
    queue.close()
    return timings


def _result(future, shard: ShardPlan, out: Path, config: RenderConfig) -> dict:
    """A worker's timings; a worker that died (a crash, the kernel's OOM killer, HDF5 after a
    full disk) becomes one clear error instead of a BrokenProcessPool traceback."""
    from concurrent.futures.process import BrokenProcessPool

    try:
        result = future.result()
    except DiskFullError as error:
        raise DiskFullError(out, shutil.disk_usage(out).free, estimate_shard_bytes(shard, config)) from error
    except BrokenProcessPool as error:
        free = shutil.disk_usage(out).free
        needed = estimate_shard_bytes(shard, config)
        if free < DISK_HEADROOM * needed:
            raise DiskFullError(out, free, needed) from error
        raise RuntimeError(f"a worker process died while rendering {shard.relpath} (killed or crashed; "
                           "finished shards are kept: run the same command again to resume)") from error
    return result


@dataclass
class RunResult:
    manifest: dict | None
    rendered: list[str]
    skipped: list[str]
    timings: dict
    seconds: float


def run(config: RenderConfig, out: str | Path, workers: int = 1, shard: tuple[int, int] | None = None,
        overwrite: bool = False, progress: bool = True, on_broken: str = "stop", backend: str = "local",
        address: str | None = None) -> RunResult:
    """Render the dataset of ``config`` into ``out`` (resuming what is complete).

    ``shard=(i, n)`` renders only shards ``k`` with ``k % n == i`` (cluster array jobs);
    the manifest is written by whichever call finds every shard complete.
    ``backend``: ``local`` (``workers`` processes) or ``ray`` (one Ray task per shard on
    the cluster at ``address``, or on a local Ray instance of ``workers`` CPUs); see
    :mod:`datagen.render.backends`. Outputs do not depend on it.
    """
    from tqdm import tqdm

    start = time.perf_counter()
    out = Path(out)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if shard is not None and not 0 <= shard[0] < shard[1]:
        raise ValueError(f"--shard must be i/N with 0 <= i < N, got {shard[0]}/{shard[1]}")
    check_backend(backend, address)
    plan = plan_dataset(config, on_broken, log=lambda s: print(s, file=sys.stderr))
    prepare_output(out, config, overwrite)
    mine = [s for k, s in enumerate(plan.shards) if shard is None or k % shard[1] == shard[0]]
    todo = [s for s in mine if not shard_complete(out / s.relpath, config.hash)]
    skipped = [s.relpath for s in mine if s not in todo]
    for relpath in skipped:  # complete, but maybe with a killed run's instance files beside it
        remove_partials(out / relpath)
    total_views = sum(len(s.instances) for s in todo) * config.poses * config.views
    timings: dict[str, float] = {}
    checksums: dict[str, str] = {}  # of the shards assembled by the process pool

    def add(t: dict) -> None:
        for key, value in t.items():
            timings[key] = timings.get(key, 0.0) + value

    with tqdm(total=total_views, unit="view", desc="render", disable=not progress, smoothing=0.05) as bar:
        if backend == "ray":
            for t in render_on_ray(todo, config, out, plan.volumes, workers, address,
                                   on_views=bar.update if progress else None):
                add(t)
        elif workers == 1 or not todo:
            for s in todo:
                add(write_shard(s, config, out, plan.volumes[s.category], on_views=bar.update))
        else:
            add(_render_instances_in_pool(todo, config, out, plan.volumes, workers, bar.update, checksums))
    complete = all(shard_complete(out / s.relpath, config.hash) for s in plan.shards)
    manifest = write_manifest(out, plan, checksums) if complete else None
    return RunResult(manifest, [s.relpath for s in todo], skipped, timings, time.perf_counter() - start)
