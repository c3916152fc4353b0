"""``datagen info``: what a rendered dataset holds, from its manifest (no shard is opened)."""

from __future__ import annotations

from pathlib import Path

from datagen.reader import open_dataset


def dataset_info(root: str | Path) -> dict:
    """Summary of the dataset at ``root`` as a JSON-able dict.

    Keys: root, format_version, generator, config_hash, seed, resolution [W, H], poses, views
    (per pose), categories (name -> parts, joints, posed_volume, splits: split -> instances),
    shards, total_bytes, total_views (images), bytes_per_view.
    """
    dataset = open_dataset(root)
    manifest = dataset.manifest
    categories = {}
    for name in dataset.categories:
        info = dataset.category_info(name)
        splits = dataset.splits(name)
        categories[name] = {
            "parts": list(info["parts"]),
            "joints": [f"{j['name']} ({j['type']})" for j in info["joints"]],
            "posed_volume": info["posed_volume"],
            "splits": {split: len(names) for split, names in splits.items()},
        }
    total_bytes = sum(s.bytes for s in dataset.shards)
    total_views = sum(s.views for s in dataset.shards)
    views_per_pose = sorted({s.views_per_pose for s in dataset.shards}) or [dataset.config["views"]]
    poses = sorted({s.poses for s in dataset.shards}) or [dataset.config["poses"]]
    generator = manifest.get("generator", {})
    return {
        "root": str(dataset.root),
        "format_version": dataset.format_version,
        "generator": f"{generator.get('name', '?')} {generator.get('version', '?')}",
        "config_hash": dataset.config_hash,
        "seed": manifest.get("seed", dataset.config.get("seed")),
        "resolution": [dataset.config["width"], dataset.config["height"]],
        "poses": poses[0] if len(poses) == 1 else poses,
        "views": views_per_pose[0] if len(views_per_pose) == 1 else views_per_pose,
        "categories": categories,
        "shards": len(dataset.shards),
        "total_bytes": total_bytes,
        "total_views": total_views,
        "bytes_per_view": total_bytes / total_views if total_views else 0.0,
        "broken_assets": len(manifest.get("broken_assets", [])),
    }


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def format_info(info: dict) -> str:
    """The text ``datagen info`` prints for :func:`dataset_info`'s dict."""
    width, height = info["resolution"]
    lines = [
        f"dataset        {info['root']}",
        f"format         {info['format_version']} ({info['generator']}), config hash {info['config_hash']}, "
        f"seed {info['seed']}",
        f"images         {width}x{height}, {info['poses']} poses x {info['views']} views per instance",
        f"shards         {info['shards']}, {_size(info['total_bytes'])}, {info['total_views']} views, "
        f"{_size(info['bytes_per_view'])} per view",
    ]
    if info.get("broken_assets"):
        lines.append(f"broken assets  {info['broken_assets']} skipped (see manifest.json)")
    for name, c in info["categories"].items():
        splits = ", ".join(f"{split} {count}" for split, count in c["splits"].items())
        lines.append(f"{name:<14} {splits} instances; parts {', '.join(c['parts'])}; "
                     f"joints {', '.join(c['joints']) or '-'}")
        low, high = c["posed_volume"]
        lines.append(f"{'':<14} posed volume [{', '.join(f'{v:g}' for v in low)}] .. "
                     f"[{', '.join(f'{v:g}' for v in high)}] (NOCS)")
    return "\n".join(lines)
