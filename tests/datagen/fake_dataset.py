"""A tiny, self-consistent dataset written with h5py exactly as ``datagen/dataset_card.md`` says.

Built without the renderer (like torchvision's ``inject_fake_data``), so reader,
verify, info, export and preview tests run in milliseconds. The geometry is
analytic but consistent, so every invariant ``datagen verify`` checks holds:
each foreground pixel lies on a plane facing the camera; its NOCS coordinate is
its back-projected depth taken through extrinsics, object pose and NOCS frame;
NAOCS moves each moving part back by its joint; joint labels, camera-frame
labels, masks and part ids agree; occupancy labels are inside the posed part meshes.

Use :func:`write_fake_dataset`; corrupt shards with :func:`flip_byte` / :func:`truncate`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import trimesh


@dataclass(frozen=True)
class FakeJoint:
    """A joint of a fake category, NOCS frame: axis (3,), pivot (3,) nearest to the cube centre,
    native limits and canonical value (radians / metres); the parent is the base."""

    name: str
    type: str
    axis: tuple[float, float, float]
    pivot: tuple[float, float, float]
    lower: float
    upper: float
    canonical: float


#: Fake categories: part names (base first) and joints (joint k moves part k + 2).
FAKE_CATEGORIES = {
    "laptop": (("base", "lid"), (FakeJoint("lid", "revolute", (1, 0, 0), (0.5, 0.2, 0.5), 0.0, 0.3, 0.15),)),
    "drawer": (("body", "drawer"), (FakeJoint("slide", "prismatic", (0, 0, 1), (0.5, 0.5, 0.5), 0.0, 0.05, 0.0),)),
    "eyeglasses": (("frame", "left", "right"),
                   (FakeJoint("left", "revolute", (0, 1, 0), (0.2, 0.5, 0.5), -0.1, 0.1, 0.0),
                    FakeJoint("right", "revolute", (0, -1, 0), (0.8, 0.5, 0.5), -0.1, 0.1, 0.0))),
}
DIAGONAL = 0.5           # NOCS diagonal of every fake instance, metres
CAMERA_DISTANCE = 1.5    # metres from the camera to the world origin
POSED_VOLUME = [[-0.3, -0.3, -0.3], [1.3, 1.3, 1.3]]
CANONICAL_VOLUME = [[-0.05] * 3, [1.05] * 3]
#: The base part of every fake instance, NOCS frame (low, high); moving parts: :func:`_moving_box`.
BASE_BOX = ((0.2, 0.2, 0.2), (0.8, 0.8, 0.8))


def _moving_box(k: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(low, high) of moving part k >= 1 at the canonical articulation, NOCS frame: a slab floating
    above the base, inside both volumes over the fake joints' small motions."""
    y = 0.82 + 0.06 * (k - 1)
    return (0.3, y, 0.3), (0.7, y + 0.04, 0.7)


def _in_box(points: np.ndarray, box) -> np.ndarray:
    return np.all((points > np.asarray(box[0])) & (points < np.asarray(box[1])), axis=-1)


def _rotation(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _rigid(rotation: np.ndarray, translation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rotation, translation
    return m


def _motion(joint: FakeJoint, value: float) -> np.ndarray:
    """(4, 4) NOCS-frame motion of the child from canonical by ``value`` (rad / NOCS units)."""
    if joint.type == "prismatic":
        return _rigid(np.eye(3), value * np.asarray(joint.axis, dtype=np.float64))
    r = _rotation(joint.axis, value)
    pivot = np.asarray(joint.pivot, dtype=np.float64)
    return _rigid(r, pivot - r @ pivot)


def _apply(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ m[:3, :3].T + m[:3, 3]


def _instance(g: h5py.Group, category: str, index: int, poses: int, views: int, height: int, width: int,
              n_occ: int, n_surface: int, rng: np.random.Generator) -> None:
    parts, joints = FAKE_CATEGORIES[category]
    P, J, T, V, H, W = len(parts), len(joints), poses, views, height, width
    rotation = _rotation((0, 1, 0), 0.1 * index)        # object -> canonical orientation
    center = np.array([0.01, 0.02 * index, -0.01])
    nocs_from_object = _rigid(rotation / DIAGONAL, -center / DIAGONAL + 0.5)
    object_from_nocs = np.linalg.inv(nocs_from_object)
    g.attrs.update({
        "index": index, "asset": f"fake_{category}_{index:05d}", "source": "procedural:fake", "asset_index": index,
        "seed": 1000 + index, "scale": np.array([1.0, 1.1, 0.9]), "nocs_rotation": rotation,
        "nocs_center": center, "nocs_diagonal": DIAGONAL, "part_names": list(parts),
        "joint_names": [j.name for j in joints], "joint_types": [j.type for j in joints],
        "joint_parents": np.ones(J, dtype=np.int64), "joint_lower": [j.lower for j in joints],
        "joint_upper": [j.upper for j in joints], "joint_canonical": [j.canonical for j in joints],
    })
    # Part meshes agree with the occupancy labels in every shape: in the canonical articulation (NOCS
    # frame) the base is BASE_BOX and moving part k a slab floating above it (_moving_box); they are
    # stored at the zero configuration in the object frame, and labels test each part as posed.
    lower, upper = np.array([j.lower for j in joints]), np.array([j.upper for j in joints])
    canonical = np.array([j.canonical for j in joints])
    prismatic = [j.type == "prismatic" for j in joints]
    boxes = [BASE_BOX] + [_moving_box(k) for k in range(1, P)]
    for k, name in enumerate(parts):
        box = trimesh.creation.box(bounds=boxes[k])
        if k:  # canonical -> zero configuration
            zero = -canonical[k - 1] / (DIAGONAL if prismatic[k - 1] else 1.0)
            box.apply_transform(_motion(joints[k - 1], zero))
        box.apply_transform(object_from_nocs)
        g.create_dataset(f"parts/{name}/vertices", data=box.vertices.astype(np.float32))
        g.create_dataset(f"parts/{name}/faces", data=box.faces.astype(np.int32))

    def occupancy(prefix: str, shape: tuple, low, high) -> np.ndarray:
        points = rng.uniform(low, high, (*shape, n_occ, 3))
        surface = rng.uniform(0.2, 0.8, (*shape, n_surface, 3))
        normals = np.zeros_like(surface)
        normals[..., 1] = 1.0
        g.create_dataset(f"{prefix}/occ_points", data=points.astype(np.float16))
        g.create_dataset(f"{prefix}/surface_points", data=surface.astype(np.float16))
        g.create_dataset(f"{prefix}/surface_normals", data=normals.astype(np.float16))
        return points

    def labels(points: np.ndarray, relative_values) -> np.ndarray:
        """(N,) uint8: ``points`` (N, 3) inside the parts moved from canonical by ``relative_values`` (J,)."""
        inside = _in_box(points, BASE_BOX)
        for k, joint in enumerate(joints):
            inside |= _in_box(_apply(np.linalg.inv(_motion(joint, relative_values[k])), points), boxes[k + 1])
        return inside.astype(np.uint8)

    canonical_points = occupancy("canonical", (), *CANONICAL_VOLUME)
    posed_points = occupancy("poses", (T,), *POSED_VOLUME)

    joint_values = lower + rng.random((T, J)) * (upper - lower)
    relative = joint_values - canonical
    relative[:, prismatic] /= DIAGONAL
    g.create_dataset("canonical/occ_labels", data=labels(canonical_points, np.zeros(J)))
    g.create_dataset("poses/occ_labels", data=np.stack([labels(posed_points[t], relative[t]) for t in range(T)]))
    pivots = np.broadcast_to(np.array([j.pivot for j in joints], dtype=np.float64), (T, J, 3))
    axes = np.array([j.axis for j in joints], dtype=np.float64)
    axes = np.broadcast_to(axes / np.linalg.norm(axes, axis=1, keepdims=True), (T, J, 3))
    object_pose = np.stack([_rigid(_rotation((0, 1, 0), 0.3 * t), (0.01 * t, 0.0, 0.02)) for t in range(T)])
    p = g["poses"]
    p["joint_values"] = joint_values
    p["joint_pivot"] = pivots.astype(np.float32)
    p["joint_axis"] = axes.astype(np.float32)
    p["joint_value"] = relative.astype(np.float32)
    p["object_pose"] = object_pose

    # Views: a camera CAMERA_DISTANCE m from the world origin, turned about y; the object seen
    # as a tilted plane over the central half of the image, one vertical strip per part.
    fx = 2.0 * W
    K = np.array([[fx, 0, W / 2], [0, fx, H / 2], [0, 0, 1.0]])
    chunk_rgb, chunk_map = (1, 1, H, W, 3), (1, 1, H, W)
    vg = g.create_group("views")
    data = {
        "rgb": np.zeros((T, V, H, W, 3), np.uint8), "depth": np.zeros((T, V, H, W), np.float32),
        "mask": np.zeros((T, V, H, W), np.uint8), "part_ids": np.zeros((T, V, H, W), np.uint8),
        "nocs": np.zeros((T, V, H, W, 3), np.float16), "naocs": np.zeros((T, V, H, W, 3), np.float16),
        "intrinsics": np.zeros((T, V, 3, 3)), "extrinsics": np.zeros((T, V, 4, 4)),
        "joint_pivot_cam": np.zeros((T, V, J, 3), np.float32), "joint_axis_cam": np.zeros((T, V, J, 3), np.float32),
        "gamma": np.zeros((T, V), np.float32), "seed": np.zeros((T, V), np.int64),
    }
    rows, cols = np.mgrid[0:H, 0:W]
    r0, r1, c0, c1 = H // 4, H - H // 4, W // 4, W - W // 4
    for t in range(T):
        motions = np.stack([np.eye(4)] + [_motion(j, relative[t, k]) for k, j in enumerate(joints)])
        for v in range(V):
            extrinsics = _rigid(_rotation((0, 1, 0), 0.2 * v - 0.1), (0.0, 0.0, CAMERA_DISTANCE))
            cam_from_nocs = extrinsics @ object_pose[t] @ object_from_nocs
            nocs_from_cam = np.linalg.inv(cam_from_nocs)
            shift = (t + v) % 2
            inside = (rows >= r0) & (rows < r1) & (cols >= c0 + shift) & (cols < c1 + shift)
            strip = np.minimum((cols - c0 - shift) * P // max(c1 - c0, 1), P - 1) + 1
            part_ids = np.where(inside, strip, 0).astype(np.uint8)
            depth = np.where(inside, CAMERA_DISTANCE + 0.05 * (cols - W / 2) / W + 0.02 * v, 0).astype(np.float32)
            x = (cols + 0.5 - K[0, 2]) / K[0, 0] * depth
            y = (rows + 0.5 - K[1, 2]) / K[1, 1] * depth
            cam = np.stack([x, y, depth], axis=-1).astype(np.float64)
            nocs = _apply(nocs_from_cam, cam)
            naocs = nocs.copy()
            for part_id in range(2, P + 1):
                sel = part_ids == part_id
                naocs[sel] = _apply(np.linalg.inv(motions[part_id - 1]), nocs[sel])
            fg = inside[..., None]
            data["rgb"][t, v] = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
            data["depth"][t, v] = depth
            data["mask"][t, v] = inside
            data["part_ids"][t, v] = part_ids
            data["nocs"][t, v] = np.where(fg, nocs, 0)
            data["naocs"][t, v] = np.where(fg, naocs, 0)
            data["intrinsics"][t, v] = K
            data["extrinsics"][t, v] = extrinsics
            data["joint_pivot_cam"][t, v] = _apply(cam_from_nocs, pivots[t])
            axes_cam = axes[t] @ cam_from_nocs[:3, :3].T
            data["joint_axis_cam"][t, v] = axes_cam / np.linalg.norm(axes_cam, axis=-1, keepdims=True)
            data["gamma"][t, v] = 0.8 + 0.1 * v
            data["seed"][t, v] = 10_000 * index + 100 * t + v
    for key, value in data.items():
        chunks = chunk_rgb if value.ndim == 5 else chunk_map if key in ("depth", "mask", "part_ids") else None
        vg.create_dataset(key, data=value, chunks=chunks, compression="lzf" if chunks else None)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_fake_dataset(root: str | Path, categories=("laptop",), train: int = 2, test: int = 1, poses: int = 3,
                       views: int = 2, height: int = 12, width: int = 16, n_near: int = 48, n_uniform: int = 16,
                       n_surface: int = 16, instances_per_shard: int = 2, seed: int = 0) -> Path:
    """Write a complete fake dataset (shards, manifest, card) under ``root``; returns ``root``.

    Categories are names of :data:`FAKE_CATEGORIES`. Follows ``write_manifest`` of
    ``datagen/render/job.py`` for the manifest.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    config_hash = f"fake{seed:012d}"
    config = {
        "categories": list(categories), "poses": poses, "views": views, "train_instances": train,
        "test_instances": test, "width": width, "height": height, "seed": seed, "renderer": "fake",
        "source": None, "mapping": None, "instances_per_shard": instances_per_shard, "compression": "lzf",
        "occupancy": {"near": n_near, "uniform": n_uniform, "surface": n_surface, "sigma_far": 0.1,
                      "sigma_near": 0.01, "padding": 0.05},
        "scene": {"yfov_deg": 45.0, "scale_range": [1.0, 1.0], "tilt_deg": 0.0, "translation": 0.0,
                  "look_jitter": 0.0, "gamma_range": [0.7, 1.5], "textured_background": 0.0},
    }
    rng = np.random.default_rng(seed)
    shards, splits, cats, total_bytes, total_views = [], {}, {}, 0, 0
    for category in categories:
        parts, joints = FAKE_CATEGORIES[category]
        cats[category] = {
            "parts": list(parts),
            "joints": [{"name": j.name, "type": j.type, "parent": parts[0], "child": parts[k + 1],
                        "unit": "rad" if j.type == "revolute" else "m", "range": [j.lower, j.upper],
                        "canonical": j.canonical} for k, j in enumerate(joints)],
            "canonical_volume": CANONICAL_VOLUME, "posed_volume": POSED_VOLUME,
        }
        splits[category] = {"train": [], "test": []}
        for split, count in (("train", train), ("test", test)):
            names = [f"{split}_{i:05d}" for i in range(count)]
            splits[category][split] = names
            for s, k in enumerate(range(0, count, instances_per_shard)):
                members = names[k:k + instances_per_shard]
                rel = f"{category}/{split}/shard-{s:05d}.h5"
                path = root / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                with h5py.File(path, "w", libver="latest") as h5:
                    h5.attrs.update({"format_version": "1.0", "category": category, "split": split,
                                     "shard_index": s, "config_hash": config_hash, "complete": False,
                                     "instances": members})
                    for name in members:
                        _instance(h5.create_group(name), category, int(name.split("_")[1]), poses, views, height,
                                  width, n_near + n_uniform, n_surface, rng)
                    h5.attrs["complete"] = True
                size = path.stat().st_size
                n_views = len(members) * poses * views
                shards.append({"path": rel, "category": category, "split": split, "instances": members,
                               "poses": poses, "views": n_views, "bytes": size, "sha256": _sha256(path)})
                total_bytes += size
                total_views += n_views
    manifest = {
        "format_version": "1.0", "generator": {"name": "datagen", "version": "0.1.0"}, "config": config,
        "config_hash": config_hash, "seed": seed, "categories": cats, "splits": splits, "shards": shards,
        "broken_assets": [], "totals": {"views": total_views, "bytes": total_bytes, "shards": len(shards)},
    }
    (root / "DATASET_CARD.md").write_text("# fake dataset card\n")
    (root / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return root


def rewrite_manifest_entry(root: Path, relpath: str) -> None:
    """Update the manifest's bytes/sha256 of shard ``relpath`` after a test edited it on purpose
    (so a test sees the content check, not the checksum mismatch)."""
    manifest = json.loads((root / "manifest.json").read_text())
    for shard in manifest["shards"]:
        if shard["path"] == relpath:
            shard["bytes"] = (root / relpath).stat().st_size
            shard["sha256"] = _sha256(root / relpath)
    (root / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")


def flip_byte(path: Path, offset: int | None = None) -> None:
    """Invert one byte of ``path`` (default: the middle of the file)."""
    data = bytearray(path.read_bytes())
    offset = len(data) // 2 if offset is None else offset
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


def truncate(path: Path, fraction: float = 0.5) -> None:
    """Cut ``path`` to ``fraction`` of its size."""
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])
