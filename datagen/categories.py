"""Category manifests (``manifests/categories/*.toml``): load, validate, look up.

A category fixes what every instance shares: its parts (base first), its joints
with their sampling ranges and canonical values, the canonical orientation, the
default camera ranges and train/test counts, and the procedural generator.
Errors name the file and the field and say what was expected.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from datagen.kinematics import JOINT_TYPES

#: Joint value units a manifest may use; ``fraction`` means a fraction of the
#: asset's own [lower, upper] limits (drawers differ in depth between instances).
UNITS = {"revolute": ("deg", "rad", "fraction"), "prismatic": ("m", "fraction")}
AXIS_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")


def manifests_dir() -> Path:
    """The folder of editable manifests (``$STROBENET_MANIFESTS`` overrides)."""
    override = os.environ.get("STROBENET_MANIFESTS")
    return Path(override) if override else Path(__file__).resolve().parents[1] / "manifests"


#: A profile's table of settings by training view count: ``[by_views.1]`` holds what a fit on one
#: view takes instead of the profile's own values (e.g. more items per step, so it sees as many
#: images per step as a fit on the profile's ``views``). Resolved by :func:`load_profile`.
BY_VIEWS = "by_views"


def load_profile(kind: str, name: str, views: int | None = None) -> dict:
    """The training or evaluation profile ``manifests/profiles/<kind>/<name>.toml`` as a dict
    (kind: strobenet, occnet, ...) as a fit on ``views`` views trains with it: its ``by_views``
    table taken out and, when it has an entry for ``views``, that entry's fields set (a ``[model]``
    table is merged field by field). ``views`` None: the profile's own values. An unknown name
    lists the valid ones; a malformed ``by_views`` names the field."""
    folder = manifests_dir() / "profiles" / kind
    path = folder / f"{name}.toml"
    if not path.is_file():
        valid = sorted(p.stem for p in folder.glob("*.toml"))
        raise ValueError(f"Unknown {kind} profile {name!r}. Valid values are: {', '.join(valid) or '(none)'}")
    try:
        table = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML: {error}") from error
    return profile_for_views(table, views, path)


def profile_for_views(table: dict, views: int | None, where: str | Path = "profile") -> dict:
    """``table`` (a profile file's contents) as a fit on ``views`` views trains with it (see
    :func:`load_profile`); ``where`` names the file in errors."""
    table = dict(table)
    by_views = table.pop(BY_VIEWS, {})
    if not isinstance(by_views, dict):
        raise ValueError(f"{where}: field {BY_VIEWS!r}: expected a table of view counts, got {by_views!r}")
    for count, fields_ in by_views.items():
        if not (str(count).isdigit() and int(count) >= 1 and isinstance(fields_, dict)):
            raise ValueError(f"{where}: field '{BY_VIEWS}.{count}': expected a view count >= 1 holding a table "
                             f"of profile fields, got {fields_!r}")
    for key, value in (by_views.get(str(views), {}) if views is not None else {}).items():
        if isinstance(value, dict) and isinstance(table.get(key), dict):
            table[key] = {**table[key], **value}
        else:
            table[key] = value
    return table


class ManifestError(ValueError):
    """A manifest file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class JointRange:
    """A category joint. ``range``/``canonical`` are in ``unit`` (see :data:`UNITS`)."""

    name: str
    type: str
    parent: str
    child: str
    unit: str
    range: tuple[float, float]
    canonical: float

    def to_native(self, value: float, lower: float, upper: float) -> float:
        """``value`` in the manifest's unit -> radians/metres for an asset joint with these limits,
        measured from the category's zero (assets are conformed first: ``datagen.conventions``)."""
        if self.unit == "deg":
            return math.radians(value)
        if self.unit == "fraction":
            return lower + value * (upper - lower)
        return float(value)

    def native_range(self, lower: float, upper: float) -> tuple[float, float]:
        """The sampling range in native units, clipped to the asset's limits [lower, upper]
        (a real asset's joint may not reach the category's whole range; :meth:`clipped` tells)."""
        low, high = self.to_native(self.range[0], lower, upper), self.to_native(self.range[1], lower, upper)
        low, high = _clip(low, lower, upper), _clip(high, lower, upper)
        return low, high

    def native_canonical(self, lower: float, upper: float) -> float:
        """The canonical value in native units, clipped to the asset's limits."""
        return _clip(self.to_native(self.canonical, lower, upper), lower, upper)

    def clipped(self, lower: float, upper: float) -> bool:
        """Whether the asset's limits cut the category's range or canonical value."""
        raw = [self.to_native(v, lower, upper) for v in (*self.range, self.canonical)]
        return any(_clip(v, lower, upper) != v for v in raw)


def _clip(value: float, lower: float, upper: float) -> float:
    return float(min(max(value, lower), upper))


@dataclass(frozen=True)
class Category:
    name: str
    description: str
    generator: str
    parts: tuple[str, ...]
    joints: tuple[JointRange, ...]
    up: str
    front: str
    camera_distance: tuple[float, float]
    camera_elevation_deg: tuple[float, float]
    camera_azimuth_deg: tuple[float, float]
    train_instances: int
    test_instances: int
    path: Path

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)


class _Fields:
    """Typed access to a parsed TOML table with file/field-naming errors."""

    def __init__(self, path: Path, table: dict, prefix: str = ""):
        self.path, self.table, self.prefix = path, table, prefix

    def fail(self, key: str, expected: str, got=None) -> ManifestError:
        shown = "missing" if got is None else f"got {got!r}"
        return ManifestError(f"{self.path}: field '{self.prefix}{key}': expected {expected}, {shown}")

    def get(self, key: str, kind, expected: str, default=None):
        if key not in self.table:
            if default is not None:
                return default
            raise self.fail(key, expected)
        value = self.table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise self.fail(key, expected, value)
        if kind is float and not math.isfinite(value):
            raise self.fail(key, expected, value)
        return value

    def pair(self, key: str, expected: str = "two numbers [low, high] with low <= high", default=None):
        value = self.table.get(key, default)
        ok = (
            isinstance(value, list) and len(value) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
            and value[0] <= value[1]
        )
        if not ok:
            raise self.fail(key, expected, value if key in self.table else None)
        return float(value[0]), float(value[1])

    def sub(self, key: str) -> _Fields:
        value = self.table.get(key)
        if not isinstance(value, dict):
            raise self.fail(key, "a table", value)
        return _Fields(self.path, value, f"{self.prefix}{key}.")


def load_category(path: str | Path) -> Category:
    """Parse and validate one category manifest file."""
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text())
    except OSError as error:
        raise ManifestError(f"{path}: cannot read manifest: {error.strerror}") from error
    except tomllib.TOMLDecodeError as error:
        raise ManifestError(f"{path}: not valid TOML: {error}") from error
    return category_from_table(table, path)


def category_from_table(table: dict, path: str | Path) -> Category:
    """Validate a category table (a manifest file's fields; also a category derived from a URDF,
    ``datagen.sources.derive_category``); ``path`` names it in errors."""
    path = Path(path)
    f = _Fields(path, table)
    name = f.get("name", str, "a category name")
    parts = f.get("parts", list, "a list of part names, base first")
    if not parts or not all(isinstance(p, str) and p for p in parts) or len(set(parts)) != len(parts):
        raise f.fail("parts", "a non-empty list of distinct part names, base first", parts)
    raw_joints = f.get("joints", list, "a list of joint tables ([[joints]])", default=[])
    if len(raw_joints) != len(parts) - 1:
        raise f.fail("joints", f"{len(parts) - 1} joints (one per moving part)", f"{len(raw_joints)} joints")
    joints = []
    declared = {parts[0]}
    for index, raw in enumerate(raw_joints):
        if not isinstance(raw, dict):
            raise f.fail(f"joints[{index}]", "a table", raw)
        j = _Fields(path, raw, f"joints[{index}].")
        jtype = j.get("type", str, f"one of {', '.join(JOINT_TYPES)}")
        if jtype not in JOINT_TYPES:
            raise j.fail("type", f"one of {', '.join(JOINT_TYPES)}", jtype)
        unit = j.get("unit", str, f"one of {', '.join(UNITS[jtype])}")
        if unit not in UNITS[jtype]:
            raise j.fail("unit", f"one of {', '.join(UNITS[jtype])} for a {jtype} joint", unit)
        child = j.get("child", str, "a part name")
        parent = j.get("parent", str, "a part name")
        if child != parts[index + 1]:
            raise j.fail("child", f"{parts[index + 1]!r} (joints follow the order of parts)", child)
        if parent not in declared:
            raise j.fail("parent", f"one of {sorted(declared)} (a part declared before the child)", parent)
        declared.add(child)
        low, high = j.pair("range")
        canonical = j.get("canonical", float, "a number")
        if unit == "fraction" and not (0.0 <= low and high <= 1.0 and 0.0 <= canonical <= 1.0):
            raise j.fail("range", "fractions within [0, 1]", [low, high])
        joints.append(JointRange(j.get("name", str, "a joint name"), jtype, parent, child, unit,
                                 (low, high), canonical))
    if len({j.name for j in joints}) != len(joints):
        raise f.fail("joints", "distinct joint names", [j.name for j in joints])
    orientation = f.sub("orientation")
    up = orientation.get("up", str, f"one of {', '.join(AXIS_NAMES)}")
    front = orientation.get("front", str, f"one of {', '.join(AXIS_NAMES)}")
    for key, axis in (("up", up), ("front", front)):
        if axis not in AXIS_NAMES:
            raise orientation.fail(key, f"one of {', '.join(AXIS_NAMES)}", axis)
    if up[1] == front[1]:
        raise orientation.fail("front", f"an axis other than up ({up})", front)
    camera = f.sub("camera")
    splits = f.sub("splits")
    train = splits.get("train", int, "a non-negative integer")
    test = splits.get("test", int, "a non-negative integer")
    if train < 0 or test < 0:
        raise splits.fail("train", "non-negative integers", [train, test])
    distance = camera.pair("distance")
    if distance[0] <= 0:
        raise camera.fail("distance", "positive distances (in object bounding-box diagonals)", list(distance))
    return Category(
        name=name,
        description=f.get("description", str, "a one-line description", default=""),
        generator=f.get("generator", str, "a procedural generator name"),
        parts=tuple(parts),
        joints=tuple(joints),
        up=up,
        front=front,
        camera_distance=distance,
        camera_elevation_deg=camera.pair("elevation_deg"),
        camera_azimuth_deg=camera.pair("azimuth_deg"),
        train_instances=train,
        test_instances=test,
        path=path,
    )


def _registry() -> dict[str, Category]:
    folder = manifests_dir() / "categories"
    registry: dict[str, Category] = {}
    for path in sorted(folder.glob("*.toml")):
        category = load_category(path)
        if category.name in registry:
            raise ManifestError(f"{path}: category {category.name!r} is already defined in {registry[category.name].path}")
        registry[category.name] = category
    return registry


def category_names() -> list[str]:
    return sorted(_registry())


def get_category(name: str) -> Category:
    """The category called ``name``; an unknown name lists the valid ones."""
    registry = _registry()
    if name not in registry:
        raise ValueError(f"Unknown category {name!r}. Valid values are: {', '.join(sorted(registry))}")
    return registry[name]
