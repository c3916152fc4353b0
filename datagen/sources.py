"""Source assets on disk: find them, map PartNet-Mobility folders, derive a category from a URDF.

``datagen render --source PATH`` takes one asset folder, a folder of asset folders, or a single
URDF file (:func:`source_assets`). Each asset's mapping onto the category comes from, in order:
``--mapping`` (one JSON for the source, optionally per asset under ``"assets"``), the table in
``manifests/sources/partnet_mobility.toml`` for a PartNet-Mobility folder
(:func:`partnet_mapping`: semantic labels -> parts, the source's up/front and closed limits), or
the ``<urdf stem>.json`` beside the URDF (procedural assets). Without ``--category`` the category
is derived from the URDF itself (:func:`derive_category`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from datagen.categories import manifests_dir
from datagen.urdf import PARTNET_META, PARTNET_URDF, AssetError, load_articulated, read_joints

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["derive_category", "is_partnet_folder", "partnet_mapping", "source_assets"]

#: PartNet-Mobility's per-link labels: "link_1 hinge screen" (link, joint kind, semantic label).
PARTNET_SEMANTICS = "semantics.txt"
#: The table of PartNet-Mobility labels per category.
PARTNET_TABLE = Path("sources") / "partnet_mobility.toml"
#: Default camera of a derived category: distances in bounding-box diagonals, angles in degrees.
DERIVED_CAMERA = {"distance": [1.3, 2.0], "elevation_deg": [10.0, 60.0], "azimuth_deg": [-180.0, 180.0]}


# ------------------------------------------------------------------------ finding assets
def _holds_urdf(folder: Path) -> bool:
    return (folder / PARTNET_URDF).is_file() or any(p.is_file() for p in folder.glob("*.urdf"))


def source_assets(path: str | Path) -> list[Path]:
    """The assets of ``--source PATH``: a ``.urdf`` file, an asset folder (holding
    ``mobility.urdf`` or one ``*.urdf``), or a folder of asset folders (sorted by name)."""
    path = Path(path)
    if path.is_file():
        if path.suffix.lower() != ".urdf":
            raise ValueError(f"--source {path}: expected a .urdf file or a folder, got a {path.suffix or 'plain'} file")
        return [path]
    if not path.is_dir():
        raise ValueError(f"--source {path}: no such file or folder")
    if _holds_urdf(path):
        return [path]
    found = sorted(p for p in path.iterdir() if p.is_dir() and _holds_urdf(p))
    if not found:
        raise ValueError(f"--source {path}: expected a .urdf file, an asset folder or a folder of asset folders; "
                         "found no URDF")
    return found


def is_partnet_folder(path: Path) -> bool:
    """Whether ``path`` is a PartNet-Mobility asset folder (mobility.urdf + semantics.txt)."""
    return path.is_dir() and (path / PARTNET_URDF).is_file() and (path / PARTNET_SEMANTICS).is_file()


# ------------------------------------------------------------------------ PartNet-Mobility
def load_partnet_table() -> dict:
    path = manifests_dir() / PARTNET_TABLE
    try:
        return tomllib.loads(path.read_text())
    except OSError as error:
        raise ValueError(f"{path}: cannot read the PartNet-Mobility table: {error.strerror}") from error
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from error


def read_semantics(folder: Path) -> dict[str, str]:
    """``semantics.txt`` as link name -> semantic label."""
    path = folder / PARTNET_SEMANTICS
    labels = {}
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        words = line.split()
        if not words:
            continue
        if len(words) != 3:
            raise AssetError(f'{path}:{number}: expected "LINK JOINT_KIND LABEL", got "{line.strip()}"')
        labels[words[0]] = words[2]
    return labels


def _model_category(folder: Path) -> str | None:
    import json

    path = folder / PARTNET_META
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise AssetError(f"{path}: expected valid JSON, got a parse error: {error}") from error
    value = meta.get("model_cat") if isinstance(meta, dict) else None
    return value if isinstance(value, str) else None


def partnet_mapping(folder: str | Path, category, table: Mapping | None = None) -> dict:
    """The mapping of a PartNet-Mobility folder onto ``category`` (a :class:`Category`), from
    the labels in its ``semantics.txt`` and the table in ``manifests/sources/``.

    Raises :class:`AssetError` naming the folder when the asset is of another category
    (``meta.json``'s ``model_cat``), when a label is neither a part's nor foldable, or when a
    moving part matches no link or several links the table cannot tell apart.
    """
    folder = Path(folder)
    table = load_partnet_table() if table is None else table
    entry = table.get("categories", {}).get(category.name)
    if entry is None:
        known = sorted(table.get("categories", {}))
        raise AssetError(f"{folder}: the PartNet-Mobility table has no category {category.name!r} "
                         f"(it maps {', '.join(known)}); pass --mapping")
    model_cat = _model_category(folder)
    if model_cat is not None and model_cat not in entry.get("model_cat", []):
        raise AssetError(f"{folder / PARTNET_META}: model_cat is {model_cat!r}, not a {category.name} "
                         f"(expected one of {entry.get('model_cat')})")
    labels = read_semantics(folder)
    root, joints = read_joints(folder)
    parent_joint = {j.child: j for j in joints}
    wanted = {part: list(names) for part, names in entry["parts"].items()}
    if list(wanted) != list(category.parts):
        raise ValueError(f"{manifests_dir() / PARTNET_TABLE}: categories.{category.name}.parts: expected the "
                         f"category's parts {list(category.parts)} in order, got {list(wanted)}")
    fold = set(entry.get("fold", []))
    claimed: dict[str, list[str]] = {part: [] for part in wanted}
    for link, label in labels.items():
        parts = [part for part, names in wanted.items() if label in names]
        if not parts:
            if label in fold:
                continue
            raise AssetError(f"{folder / PARTNET_SEMANTICS}: link {link!r} is labelled {label!r}, which is no part of "
                             f"a {category.name} ({', '.join(f'{p}: {n}' for p, n in wanted.items())}) "
                             f"and not foldable ({', '.join(sorted(fold)) or 'none'})")
        for part in parts:
            claimed[part].append(link)
    base = category.parts[0]
    mapping = {"category": category.name, "source": table.get("name", "partnet-mobility"),
               "up": table.get("up"), "front": table.get("front"), "parts": {}, "joints": {}}
    mapping["parts"][base] = claimed[base]
    moving = category.parts[1:]
    sides = entry.get("sides", {})
    shared = [p for p in moving if sides.get(p)]
    assigned = _by_side(folder, mapping, category, shared, claimed, sides) if shared else {}
    for part in moving:
        links = assigned.get(part, claimed[part])
        movable = [link for link in links if link in parent_joint and parent_joint[link].type != "fixed"]
        if len(movable) != 1:
            raise AssetError(f"{folder / PARTNET_SEMANTICS}: part {part!r} ({', '.join(wanted[part])}) needs one "
                             f"moving link, found {len(movable)}: {movable or 'none'}")
        mapping["parts"][part] = links
        spec = dict(entry.get("joints", {}).get(part, {}))
        mapping["joints"][part] = {"joint": parent_joint[movable[0]].name, **spec}
    if not mapping["parts"][base]:
        mapping["parts"][base] = [root]  # no labelled body: the root link alone is the base
    return mapping


def _by_side(folder: Path, mapping: dict, category, parts: list[str], claimed: dict, sides: Mapping) -> dict:
    """Assign links claimed by several parts (two "leg"s, two "drawer"s) by where their geometry
    lies along each part's ``sides`` axis of the category frame (e.g. left temple at -x)."""
    from datagen.conventions import frame_rotation, parse_convention
    from datagen.frames import AXIS_VECTORS

    links = sorted({link for part in parts for link in claimed[part]})
    if len(links) != len(parts):
        raise AssetError(f"{folder / PARTNET_SEMANTICS}: parts {parts} need {len(parts)} links, found {len(links)}: "
                         f"{links}")
    obj = load_articulated(folder, mapping=None)  # one part per moving link, named after it
    rotation = frame_rotation(parse_convention(mapping, str(folder)), category.up, category.front)
    centroid = {p.name: rotation @ p.mesh.vertices.mean(0) for p in obj.parts if p.name in links}
    missing = [link for link in links if link not in centroid]
    if missing:
        raise AssetError(f"{folder}: links {missing} are not moving parts of the URDF")
    assigned, free = {}, list(links)
    for part in parts:
        direction = np.asarray(AXIS_VECTORS[sides[part]])
        best = max(free, key=lambda link: float(direction @ centroid[link]))
        assigned[part] = [best]
        free.remove(best)
    return assigned


# ------------------------------------------------------------------------ derived categories
def _slug(name: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_").lower()
    return slug or "urdf"


def derive_category(path: str | Path, up: str = "+z", front: str = "+x", test: int = 0) -> dict:
    """A category table (the fields of a ``manifests/categories`` file) for a URDF with no
    category: parts = the root link group, then one part per movable joint in URDF order (named
    after its child link); joints from the URDF's types and limits (continuous joints over a
    full turn, [-pi, pi]); canonical articulation at the lower limits (0 where unlimited);
    cameras from the bounding box; ``up``/``front`` as given (URDF robots: +z up, +x forward)."""
    obj = load_articulated(path, mapping=None)
    joints = []
    for joint in obj.joints:
        if joint.limited:
            low, high = joint.lower, joint.upper
        else:
            low, high = -math.pi, math.pi
        joints.append({"name": joint.name, "type": joint.type, "parent": obj.parts[joint.parent - 1].name,
                       "child": obj.parts[joint.child - 1].name, "unit": "rad" if joint.type == "revolute" else "m",
                       "range": [float(low), float(high)],
                       "canonical": float(joint.lower) if math.isfinite(joint.lower) else 0.0})
    return {"name": _slug(obj.name), "description": f"derived from {path}", "generator": "none",
            "parts": list(obj.part_names), "joints": joints, "orientation": {"up": up, "front": front},
            "camera": dict(DERIVED_CAMERA), "splits": {"train": 1, "test": test}, "derived_from": str(path)}
