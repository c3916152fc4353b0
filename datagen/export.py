"""``datagen export``: a subset of a dataset as plain files (PNG, OpenEXR, JSON, OBJ).

Layout under ``OUT``::

    export.json                                    source dataset, config hash, selection
    <category>/<split>/<instance>/instance.json    NOCS frame, parts, joints and limits, attributes
    <category>/<split>/<instance>/parts/<part>.obj part mesh, object frame, zero configuration, metres
    .../pose_TTT/joints.json                       joint labels: NOCS frame, and camera frame per view
    .../pose_TTT/view_VV_rgb.png                   uint8 RGB as stored (after the view's gamma)
    .../pose_TTT/view_VV_parts.png                 uint8 grey: part id per pixel (0 background, 1 base)
    .../pose_TTT/view_VV_mask.png                  uint8 grey: 255 object, 0 background
    .../pose_TTT/view_VV_depth.exr                 float32 channel Z: z-depth, metres; 0 background
    .../pose_TTT/view_VV_nocs.exr                  float32 channels R, G, B = NOCS x, y, z; 0 background
    .../pose_TTT/view_VV_naocs.exr                 float32 R, G, B = NAOCS x, y, z; 0 background
    .../pose_TTT/view_VV_camera.json               intrinsics, extrinsics, object pose, gamma, seed

EXR files are ZIP-compressed (lossless): the float16 maps of the shard read back exactly
as float32.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from datagen.reader import Dataset, InstanceKey, InstanceRecord, open_dataset

EXPORT_VERSION = "1.0"


@dataclass(frozen=True)
class ExportConfig:
    """What to export. root: dataset folder; out: output folder. categories, splits,
    instances: names (None = all); poses, views: indices (None = all)."""

    root: Path
    out: Path
    categories: tuple[str, ...] | None = None
    splits: tuple[str, ...] | None = None
    instances: tuple[str, ...] | None = None
    poses: tuple[int, ...] | None = None
    views: tuple[int, ...] | None = None


@dataclass
class ExportResult:
    out: Path
    instances: int = 0
    views: int = 0
    files: int = 0


def write_exr(path: Path, channels: dict[str, np.ndarray]) -> None:
    """Write float32 ``channels`` losslessly (ZIP), e.g. {"RGB": (H, W, 3)} or {"Z": (H, W)}.

    Arrays are made C-contiguous first: OpenEXR writes other layouts scrambled without error.
    """
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    data = {name: np.ascontiguousarray(array, dtype=np.float32) for name, array in channels.items()}
    OpenEXR.File(header, data).write(str(path))


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """Channels of an EXR written by :func:`write_exr` ({"RGB": (H, W, 3)} or {"Z": (H, W)})."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {name: np.array(channel.pixels) for name, channel in f.channels().items()}


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray, comment: str = "") -> None:
    """A triangle mesh as Wavefront OBJ (1-based faces; ``%.9g`` keeps float32 exact)."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(vertices, dtype=np.float64)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces, dtype=np.int64)]
    path.write_text("\n".join(lines) + "\n")


def _json(path: Path, data) -> None:
    path.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n")


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _pick(name: str, wanted: Sequence | None, valid: Sequence, option: str) -> list:
    if wanted is None:
        return list(valid)
    unknown = [w for w in wanted if w not in valid]
    if unknown:
        shown = ", ".join(str(v) for v in valid) if valid else "(none)"
        raise ValueError(f"{option}: unknown {name} {', '.join(str(u) for u in unknown)}. Valid values are: {shown}")
    return list(dict.fromkeys(wanted))


def select_instances(dataset: Dataset, config: ExportConfig) -> list[InstanceKey]:
    """The instances of ``config``'s selection (ValueError naming the option on unknown names)."""
    categories = _pick("category", config.categories, dataset.categories, "--category")
    keys = [k for k in dataset.instances() if k.category in categories]
    splits = _pick("split", config.splits, sorted({k.split for k in keys}), "--split")
    keys = [k for k in keys if k.split in splits]
    names = _pick("instance", config.instances, sorted({k.name for k in keys}), "--instances")
    return [k for k in keys if k.name in names]


def export_subset(config: ExportConfig, progress: bool = False) -> ExportResult:
    """Write the selection of ``config`` under ``config.out``; see the module docstring."""
    from tqdm import tqdm

    dataset = open_dataset(config.root)
    keys = select_instances(dataset, config)
    if not keys:
        raise ValueError(f"{config.root}: the selection holds no instance")
    records = [dataset.instance(*k) for k in keys]
    for record in records:  # check indices before writing anything
        _pick("pose", config.poses, range(record.num_poses), "--poses")
        _pick("view", config.views, range(record.num_views), "--views")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    result = ExportResult(out)
    _json(out / "export.json", {
        "export_version": EXPORT_VERSION, "source": str(Path(config.root).resolve()),
        "format_version": dataset.format_version, "config_hash": dataset.config_hash,
        "seed": dataset.manifest.get("seed"), "selection": asdict(config),
    })
    result.files += 1
    for record in tqdm(records, desc="export", unit="instance", disable=not progress):
        result.files += export_instance(record, out, config.poses, config.views)
        result.instances += 1
        result.views += len(config.poses or range(record.num_poses)) * len(config.views or range(record.num_views))
    return result


def export_instance(record: InstanceRecord, out: Path, poses: Sequence[int] | None = None,
                    views: Sequence[int] | None = None) -> int:
    """Write one instance's files under ``out/<category>/<split>/<instance>``; returns the file count."""
    key = record.key
    folder = out / key.category / key.split / key.name
    (folder / "parts").mkdir(parents=True, exist_ok=True)
    frame = record.nocs_frame
    lower, upper, canonical = record.joint_limits()
    parents = record.joint_parents
    attrs = {k: v for k, v in record.attrs.items() if k not in ("part_names", "joint_names", "joint_types",
                                                                "joint_parents", "joint_lower", "joint_upper",
                                                                "joint_canonical")}
    _json(folder / "instance.json", {
        "instance": str(key), "shard": str(record.shard),
        "nocs_frame": {"object_to_nocs": frame.matrix, "rotation": frame.rotation, "center": frame.center,
                       "diagonal": frame.diagonal, "decode": "p_nocs = (R p - center) / diagonal + 0.5"},
        "parts": [{"id": i + 1, "name": n, "mesh": f"parts/{n}.obj"} for i, n in enumerate(record.part_names)],
        "joints": [{"name": n, "type": t, "parent": int(parents[k]), "child": k + 2, "lower": lower[k],
                    "upper": upper[k], "canonical": canonical[k], "units": "radians" if t == "revolute" else "metres"}
                   for k, (n, t) in enumerate(zip(record.joint_names, record.joint_types, strict=True))],
        "attrs": attrs,
    })
    files = 1
    for name, mesh in record.part_meshes().items():
        write_obj(folder / "parts" / f"{name}.obj", mesh.vertices, mesh.faces,
                  f"{key} part {name}: object frame, zero configuration, metres (datagen export)")
        files += 1
    poses = list(range(record.num_poses)) if poses is None else list(poses)
    views = list(range(record.num_views)) if views is None else list(views)
    for t in poses:
        pose_dir = folder / f"pose_{t:03d}"
        pose_dir.mkdir(exist_ok=True)
        pose = record.pose(t)
        camera_labels = {}
        for v in views:
            d = record.view(t, v)
            stem = pose_dir / f"view_{v:02d}"
            Image.fromarray(np.ascontiguousarray(d["rgb"]), "RGB").save(f"{stem}_rgb.png")
            Image.fromarray(np.ascontiguousarray(d["part_ids"]), "L").save(f"{stem}_parts.png")
            Image.fromarray(np.ascontiguousarray(d["mask"] * np.uint8(255)), "L").save(f"{stem}_mask.png")
            write_exr(Path(f"{stem}_depth.exr"), {"Z": d["depth"]})
            write_exr(Path(f"{stem}_nocs.exr"), {"RGB": d["nocs"]})
            write_exr(Path(f"{stem}_naocs.exr"), {"RGB": d["naocs"]})
            _json(Path(f"{stem}_camera.json"), {
                "width": int(d["rgb"].shape[1]), "height": int(d["rgb"].shape[0]),
                "intrinsics": d["intrinsics"], "extrinsics_world_to_camera": d["extrinsics"],
                "object_pose_object_to_world": pose["object_pose"],
                "camera_from_nocs": d["extrinsics"] @ pose["object_pose"] @ frame.inverse,
                "gamma": float(d["gamma"]), "seed": int(d["seed"]),
                "conventions": "OpenCV camera (x right, y down, z forward); pixel centres at +0.5; "
                               "depth is z-depth in metres",
            })
            files += 7
            camera_labels[f"view_{v:02d}"] = (d["joint_pivot_cam"], d["joint_axis_cam"])
        joints = []
        for k, label in enumerate(record.joint_labels(t)):
            joints.append({
                "name": label.name, "type": label.type, "parent": label.parent, "child": label.child,
                "value": label.value, "value_units": "radians" if label.type == "revolute" else "NOCS units",
                "native_value": pose["joint_values"][k], "pivot_nocs": label.pivot, "axis_nocs": label.axis,
                "camera": {name: {"pivot": pivot[k], "axis": axis[k]} for name, (pivot, axis) in camera_labels.items()},
            })
        _json(pose_dir / "joints.json", {
            "pose": t, "joints": joints,
            "frames": "pivot/axis *_nocs: NOCS frame as posed (pivot = axis point nearest (0.5, 0.5, 0.5)); "
                      "camera: per view, camera frame, metres; value relative to the canonical articulation",
        })
        files += 1
    return files
