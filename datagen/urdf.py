"""Load any articulated URDF asset (PartNet-Mobility, procedural, hand-written) as an
:class:`~datagen.articulated.ArticulatedObject`.

There is one path into the toolkit for every asset: :func:`load_articulated`.

Frames (``shared/METHOD.md``, ``datagen/articulated.py``): part geometry and joint
origins/axes come out in the **object frame** = the root link's frame at the
**zero configuration** (every mapped URDF joint at value 0; unmapped movable
joints frozen at 0 clipped into their limits), in the URDF's units (metres).

Parts: links joined by fixed joints form one part. Without a mapping the base
part (id 1, ``"base"``) is the root link plus its fixed descendants, and every
movable joint (topological order, parents first, ties in document order) starts a
part named after its child link. With a mapping
``{"category": ..., "parts": {part: [link, ...]}, "joints": {category_joint: urdf_joint}}``
(the JSON :func:`datagen.procedural.asset.write_asset` writes beside its URDF)
parts follow the mapping's order, the first being the base; the root link and every link
attached by a fixed (or unmapped) joint fold into their part without being listed. A mapping
may also give the asset's conventions (``"up"``, ``"front"``, and joints as
``{"joint": urdf_joint, "closed": "lower" | "upper" | value, "opens": +1 | -1}``); they are parsed
into ``metadata["convention"]`` and applied by :func:`datagen.conventions.conform`.

Safety: URDF (and COLLADA) XML is parsed with entity resolution, DTD loading
and network access off, and any document with a DOCTYPE or entity declaration
is rejected outright. Mesh paths may not leave the asset's folder.

Every problem with the input raises :class:`AssetError`, whose one-line
message names the file, the line and element, and what was expected versus got.
"""

from __future__ import annotations

import heapq
import io
import json
import math
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import trimesh
from lxml import etree

from datagen.articulated import BASE_PART_ID, ArticulatedObject, Joint, Part
from datagen.conventions import parse_convention
from datagen.kinematics import rotation_matrix

__all__ = ["AssetError", "JointInfo", "load_articulated", "read_joints"]

#: The URDF a PartNet-Mobility folder holds.
PARTNET_URDF = "mobility.urdf"
#: PartNet-Mobility's per-instance metadata file, stored under ``metadata["meta"]``.
PARTNET_META = "meta.json"
#: Name of the base part when no mapping names it.
BASE_PART_NAME = "base"

#: URDF joint types we load, and the data-model type each becomes.
JOINT_TYPE_MAP = {
    "revolute": "revolute",
    "continuous": "revolute",
    "prismatic": "prismatic",
    "fixed": None,
}
#: Joint types that need ``<limit lower= upper=>``.
LIMITED_TYPES = ("revolute", "prismatic")
#: Mesh formats read through trimesh (lower-case suffixes).
MESH_FORMATS = (".obj", ".stl", ".dae", ".ply")
#: URDF ``<geometry>`` elements we turn into triangles.
GEOMETRY_TAGS = ("mesh", "box", "cylinder", "sphere")

#: Segments around a ``<cylinder>``: ~1 px facets on a 320x240 render of a 0.3 m object.
CYLINDER_SECTIONS = 32
#: Icosphere subdivisions for a ``<sphere>`` (1280 triangles): smooth at render size.
SPHERE_SUBDIVISIONS = 3
#: Longest list of names quoted in one error message before it is cut short.
MAX_NAMES_IN_MESSAGE = 12
#: Mesh ``scale=`` factors outside [1 / MAX_SCALE, MAX_SCALE] are refused (a 1e-300 or 1e300
#: scale is a broken asset, and its geometry overflows or vanishes downstream).
MAX_SCALE = 1e6
#: Revolute and prismatic limits beyond this (radians / metres) are refused: no object turns
#: more than a few times, and a limit of -1e308 turns sines and cosines into noise.
MAX_LIMIT = 1e4


@dataclass(frozen=True)
class LoadLimits:
    """What one asset may hold; beyond a limit it is refused with the limit named (a hostile or
    broken file must not hang or exhaust a worker). Raise them with the environment variable
    ``DATAGEN_LIMITS`` (for example ``DATAGEN_LIMITS="triangles=2e7,links=5000"``), which
    ``datagen render --limit NAME=VALUE`` sets for its workers.

    file_bytes: one URDF, COLLADA or mesh file. links, visuals: per URDF. triangles: all parts
    together. coordinate: largest |vertex coordinate| in metres after scaling and placement.
    """

    file_bytes: int = 512 << 20
    links: int = 2000
    visuals: int = 20000
    triangles: int = 10_000_000
    coordinate: float = 1e4

    @classmethod
    def from_environment(cls) -> LoadLimits:
        text = os.environ.get("DATAGEN_LIMITS", "").strip()
        if not text:
            return cls()
        values = {}
        names = [f.name for f in fields(cls)]
        for item in text.split(","):
            key, _, value = item.partition("=")
            key = key.strip()
            if key not in names:
                raise AssetError(f'DATAGEN_LIMITS: unknown limit "{key}"; valid limits are {", ".join(names)}')
            try:
                number = float(value)
            except ValueError:
                raise AssetError(f'DATAGEN_LIMITS: {key}: expected a number, got "{value}"') from None
            if not number > 0:
                raise AssetError(f"DATAGEN_LIMITS: {key}: expected a positive number, got {value}")
            values[key] = number if key == "coordinate" else int(number)
        return cls(**values)

#: Byte patterns that mark a DTD, in the encodings XML parsers auto-detect
#: (ASCII-compatible, UTF-16 and UTF-32 of both byte orders). Anything else is
#: caught after parsing by the ``docinfo.internalDTD`` check.
_DTD_MARKERS = tuple(
    marker.encode(codec)
    for marker in ("<!DOCTYPE", "<!ENTITY")
    for codec in ("ascii", "utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be")
)


class AssetError(ValueError):
    """A URDF asset, its meshes or its mapping are invalid (one-line message)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


# --------------------------------------------------------------------------- public API
def load_articulated(
    path: str | Path, mapping: Mapping | str | Path | None = None, mapping_label: str | None = None
) -> ArticulatedObject:
    """Load a URDF asset as an :class:`ArticulatedObject` (object frame, zero configuration).

    path: a ``.urdf`` file, or a folder holding ``mobility.urdf`` (PartNet-Mobility)
        or exactly one ``*.urdf``.
    mapping: ``{"parts": {part: [link, ...]}, "joints": {category_joint: urdf_joint},
        "category": ...}`` as a dict or a JSON file path. ``None`` uses ``<urdf stem>.json``
        beside the URDF when it has "parts" and "joints" keys, else one part per
        movable joint (see the module docstring).

    mapping_label: how errors name a mapping given as a dict (e.g. "map.json (asset 10211)").

    Raises :class:`AssetError` for any invalid input.
    """
    urdf_path = _find_urdf(Path(path))
    mapping_data, mapping_label = _load_mapping(mapping, urdf_path, mapping_label)
    root = _parse_xml(_read_bytes(urdf_path, "URDF"), str(urdf_path))
    if root.tag != "robot":
        raise AssetError(
            f"{_at(urdf_path, root)}: expected a <robot> root element, got <{root.tag}>"
        )
    robot_name = root.get("name")
    if not robot_name:
        raise AssetError(f"{_at(urdf_path, root)}: needs name=, got none")

    links = _parse_links(root, urdf_path)
    joints = _parse_joints(root, urdf_path, links)
    root_link, order = _joint_tree(links, joints, urdf_path)

    if mapping_data is None:
        plan = _auto_parts(root_link, order)
    else:
        plan = _mapped_parts(mapping_data, mapping_label, root_link, order, links, joints)

    link_frames = _zero_frames(root_link, order, plan.frozen)
    limits = LoadLimits.from_environment()
    parts, triangles = [], 0
    for index, (name, part_links) in enumerate(plan.parts):
        chunks = []
        for link in part_links:
            for vertices, faces in _link_geometry(links[link], urdf_path, link_frames[link]):
                triangles += len(faces)
                if triangles > limits.triangles:
                    raise AssetError(f"{urdf_path}: more than {limits.triangles} triangles (at link \"{link}\"); "
                                     "raise the limit with DATAGEN_LIMITS=triangles=N")
                reach = float(np.abs(vertices).max()) if len(vertices) else 0.0
                if not reach <= limits.coordinate:
                    raise AssetError(f'{urdf_path}: link "{link}": vertex coordinates reach {reach:.3g} m, beyond '
                                     f"+-{limits.coordinate:g} m (scale or placement broken?; raise the limit with "
                                     "DATAGEN_LIMITS=coordinate=X)")
                chunks.append((vertices, faces))
        parts.append(Part(name, BASE_PART_ID + index, _merge(chunks), tuple(part_links)))
    for part in parts:
        if len(part.mesh.faces) and not part.mesh.area > 0:
            raise AssetError(f"{urdf_path}: part \"{part.name}\" (links {', '.join(part.links)}): every triangle "
                             "is degenerate (area 0); expected a surface")

    object_joints = []
    for name, urdf_joint, parent_part, child_part in plan.joints:
        joint = joints[urdf_joint]
        frame = link_frames[joint.parent] @ joint.origin
        axis = frame[:3, :3] @ joint.axis
        object_joints.append(
            Joint(
                name=name,
                type=JOINT_TYPE_MAP[joint.type],
                parent=parent_part,
                child=child_part,
                origin=frame[:3, 3].copy(),
                axis=axis / np.linalg.norm(axis),
                lower=joint.lower,
                upper=joint.upper,
                source=joint.name,
            )
        )

    metadata: dict[str, object] = {
        "urdf": str(urdf_path),
        "category": None if mapping_data is None else mapping_data.get("category"),
        "mapping": mapping_label,
    }
    if mapping_data is not None:
        metadata["convention"] = mapping_data["convention"]
    if mapping_data is not None and "params" in mapping_data:
        metadata["params"] = mapping_data["params"]
    meta_path = urdf_path.parent / PARTNET_META
    if meta_path.is_file():
        metadata["meta"] = _read_json(meta_path)
    return ArticulatedObject(robot_name, tuple(parts), tuple(object_joints), urdf_path, metadata)


@dataclass(frozen=True)
class JointInfo:
    """One URDF joint as written (no geometry loaded): limits in radians / metres."""

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float


def read_joints(path: str | Path) -> tuple[str, list[JointInfo]]:
    """The root link and the joints of a URDF (file or asset folder) in topological order,
    parents first, without loading any mesh. Raises :class:`AssetError` for invalid input."""
    urdf_path = _find_urdf(Path(path))
    root = _parse_xml(_read_bytes(urdf_path, "URDF"), str(urdf_path))
    links = _parse_links(root, urdf_path)
    joints = _parse_joints(root, urdf_path, links)
    root_link, order = _joint_tree(links, joints, urdf_path)
    return root_link, [JointInfo(j.name, j.type, j.parent, j.child, j.lower, j.upper) for j in order]


# --------------------------------------------------------------------------- files
def _find_urdf(path: Path) -> Path:
    if path.is_file():
        return path
    if not path.exists():
        raise AssetError(
            f"{path}: no such file or folder; expected a .urdf file or an asset folder"
        )
    if not path.is_dir():
        raise AssetError(f"{path}: expected a .urdf file or an asset folder, got neither")
    if (path / PARTNET_URDF).is_file():
        return path / PARTNET_URDF
    found = sorted(p for p in path.glob("*.urdf") if p.is_file())
    if len(found) == 1:
        return found[0]
    if not found:
        raise AssetError(
            f"{path}: expected {PARTNET_URDF} or one *.urdf file in the folder, found none"
        )
    raise AssetError(
        f"{path}: expected one *.urdf file in the folder, found {len(found)}: "
        f"{_names([p.name for p in found])}; pass the file itself"
    )


def _read_bytes(path: Path, what: str, where: str | None = None) -> bytes:
    """The bytes of a regular file (a FIFO or device would block or never end) within the size
    limit (:class:`LoadLimits`)."""
    label = f"{where}: {what} file {path}" if where else f"{path}: {what} file"
    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise AssetError(f"{label}: expected a regular file, got a {_file_kind(info.st_mode)}")
        limit = LoadLimits.from_environment().file_bytes
        if info.st_size > limit:
            raise AssetError(f"{label}: {info.st_size} bytes exceeds the limit of {limit} bytes "
                             "(raise it with DATAGEN_LIMITS=file_bytes=N)")
        return path.read_bytes()
    except OSError as exc:
        prefix = (
            f"{where}: cannot read {what} file {path}"
            if where
            else f"{path}: cannot read {what} file"
        )
        raise AssetError(f"{prefix}: {exc.strerror or exc}") from exc


def _read_json(path: Path) -> object:
    try:
        return json.loads(_read_bytes(path, "JSON"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise AssetError(f"{path}: expected valid JSON, got a parse error: {exc}") from exc


def _parse_xml(data: bytes, label: str) -> etree._Element:
    """Parse untrusted XML: no DTD, no entities, no network, default size limits."""
    if any(marker in data for marker in _DTD_MARKERS):
        raise AssetError(
            f"{label}: entity declarations are not allowed (found a <!DOCTYPE>/<!ENTITY> declaration)"
        )
    parser = etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        line = f":{exc.lineno}" if exc.lineno else ""
        raise AssetError(f"{label}{line}: malformed XML: {exc.msg}") from exc
    if root is None:
        raise AssetError(f"{label}: expected an XML document, got an empty one")
    if root.getroottree().docinfo.internalDTD is not None:
        raise AssetError(f"{label}: entity declarations are not allowed (found a DOCTYPE)")
    return root


# --------------------------------------------------------------------------- messages
def _tag(element: etree._Element) -> str:
    name = element.get("name")
    return f'<{element.tag} name="{name}">' if name is not None else f"<{element.tag}>"


def _at(file: Path | str, element: etree._Element, *inner: etree._Element) -> str:
    """``file:line: <link name="x"> <visual>``: where a message points."""
    last = inner[-1] if inner else element
    line = f":{last.sourceline}" if last.sourceline else ""
    return " ".join([f"{file}{line}: {_tag(element)}", *(_tag(e) for e in inner)])


def _names(names) -> str:
    names = [str(n) for n in names]
    shown = ", ".join(repr(n) for n in names[:MAX_NAMES_IN_MESSAGE])
    more = len(names) - MAX_NAMES_IN_MESSAGE
    return f"[{shown}{f', ... {more} more' if more > 0 else ''}]"


# --------------------------------------------------------------------------- numbers, frames
def _floats(
    element: etree._Element | None,
    attribute: str,
    count: int | tuple[int, ...],
    default: tuple[float, ...] | None,
    where: str,
) -> np.ndarray:
    """Attribute ``attribute`` of ``element`` as finite floats (``count`` of them)."""
    counts = (count,) if isinstance(count, int) else count
    text = None if element is None else element.get(attribute)
    if text is None:
        if default is None:
            raise AssetError(f"{where}: needs {attribute}=, got none")
        return np.array(default, dtype=np.float64)
    try:
        values = [float(token) for token in text.split()]
    except ValueError:
        values = None
    wanted = " or ".join(str(c) for c in counts)
    if values is None or len(values) not in counts:
        raise AssetError(f'{where}: expected {wanted} numbers in {attribute}=, got "{text}"')
    if not all(math.isfinite(v) for v in values):
        raise AssetError(f'{where}: expected finite numbers in {attribute}=, got "{text}"')
    return np.array(values, dtype=np.float64)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll), (3, 3)."""
    cr, cp, cy = np.cos(rpy)
    sr, sp, sy = np.sin(rpy)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _origin(parent: etree._Element, file: Path, owner: etree._Element) -> np.ndarray:
    """(4, 4) transform of ``parent``'s ``<origin xyz rpy>`` (identity when absent)."""
    element = parent.find("origin")
    if element is None:
        return np.eye(4)
    inner = (parent, element) if parent is not owner else (element,)
    where = _at(file, owner, *inner)
    matrix = np.eye(4)
    matrix[:3, :3] = _rpy_matrix(_floats(element, "rpy", 3, (0.0, 0.0, 0.0), where))
    matrix[:3, 3] = _floats(element, "xyz", 3, (0.0, 0.0, 0.0), where)
    return matrix


def _axis_motion(joint: _UrdfJoint, value: float) -> np.ndarray:
    """(4, 4) motion of ``joint`` at ``value`` in its own joint frame."""
    motion = np.eye(4)
    if value == 0.0 or joint.type == "fixed":
        return motion
    if joint.type == "prismatic":
        motion[:3, 3] = value * joint.axis
    else:
        motion[:3, :3] = rotation_matrix(joint.axis, value)
    return motion


# --------------------------------------------------------------------------- links
@dataclass
class _UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) child joint frame in the parent link frame
    axis: np.ndarray  # (3,) unit vector, joint frame
    lower: float
    upper: float
    index: int  # position in the document
    element: etree._Element = field(repr=False)


def _file_kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "folder"), (stat.S_ISFIFO, "FIFO (named pipe)"), (stat.S_ISSOCK, "socket"),
                       (stat.S_ISCHR, "character device"), (stat.S_ISBLK, "block device")):
        if test(mode):
            return name
    return "special file"


def _parse_links(root: etree._Element, file: Path) -> dict[str, etree._Element]:
    limits = LoadLimits.from_environment()
    elements = root.findall("link")
    if len(elements) > limits.links:
        raise AssetError(f"{file}: {len(elements)} links exceed the limit of {limits.links} "
                         "(raise it with DATAGEN_LIMITS=links=N)")
    visuals = len(root.findall("link/visual"))
    if visuals > limits.visuals:
        raise AssetError(f"{file}: {visuals} <visual> elements exceed the limit of {limits.visuals} "
                         "(raise it with DATAGEN_LIMITS=visuals=N)")
    links: dict[str, etree._Element] = {}
    for element in elements:
        name = element.get("name")
        if not name:
            raise AssetError(f"{_at(file, element)}: needs name=, got none")
        if name in links:
            raise AssetError(
                f"{_at(file, element)}: duplicate link name (first defined on line {links[name].sourceline})"
            )
        links[name] = element
    if not links:
        raise AssetError(f"{_at(file, root)}: expected at least one <link>, got none")
    return links


def _link_geometry(
    link: etree._Element, file: Path, frame: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices (N, 3) float64 object frame, faces (M, 3) int64) for each visual of ``link``."""
    chunks = []
    for visual in link.findall("visual"):
        local = np.eye(4)  # mesh scale, applied in the mesh file's frame
        geometry = visual.find("geometry")
        shapes = [] if geometry is None else list(geometry)
        if len(shapes) != 1:
            got = "no <geometry>" if geometry is None else f"{len(shapes)} elements in <geometry>"
            raise AssetError(
                f"{_at(file, link, visual)}: expected a <geometry> holding one of "
                f"{', '.join(GEOMETRY_TAGS)}, got {got}"
            )
        shape = shapes[0]
        where = _at(file, link, visual, shape)
        if shape.tag == "mesh":
            scale = _floats(shape, "scale", (1, 3), (1.0, 1.0, 1.0), where)
            if np.any(scale == 0) or np.any(np.abs(scale) > MAX_SCALE) or np.any(np.abs(scale) < 1 / MAX_SCALE):
                raise AssetError(f"{where}: expected scale= factors of magnitude within [{1 / MAX_SCALE:g}, "
                                 f'{MAX_SCALE:g}], got "{shape.get("scale")}"')
            vertices, faces = _mesh_file(shape, file, where)
            local[:3, :3] = np.diag(np.broadcast_to(scale, 3))
        elif shape.tag == "box":
            size = _floats(shape, "size", 3, None, where)
            _positive(size, "size", shape, where)
            primitive = trimesh.creation.box(extents=size)
            vertices, faces = primitive.vertices, primitive.faces
        elif shape.tag == "cylinder":
            radius = _floats(shape, "radius", 1, None, where)
            length = _floats(shape, "length", 1, None, where)
            _positive(radius, "radius", shape, where)
            _positive(length, "length", shape, where)
            primitive = trimesh.creation.cylinder(
                radius=radius[0], height=length[0], sections=CYLINDER_SECTIONS
            )
            vertices, faces = primitive.vertices, primitive.faces
        elif shape.tag == "sphere":
            radius = _floats(shape, "radius", 1, None, where)
            _positive(radius, "radius", shape, where)
            primitive = trimesh.creation.icosphere(
                subdivisions=SPHERE_SUBDIVISIONS, radius=radius[0]
            )
            vertices, faces = primitive.vertices, primitive.faces
        else:
            raise AssetError(
                f"{where}: unsupported geometry <{shape.tag}>; supported: {', '.join(GEOMETRY_TAGS)}"
            )
        chunks.append(_transformed(frame @ _origin(visual, file, link) @ local, vertices, faces))
    return chunks


def _positive(values: np.ndarray, attribute: str, element: etree._Element, where: str) -> None:
    if np.any(values <= 0):
        raise AssetError(f'{where}: expected positive {attribute}=, got "{element.get(attribute)}"')


def _transformed(matrix: np.ndarray, vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    """Apply a (4, 4) affine map; a reflection flips the winding so normals stay outward."""
    vertices = np.asarray(vertices, dtype=np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    faces = np.asarray(faces, dtype=np.int64)
    if np.linalg.det(matrix[:3, :3]) < 0:
        faces = faces[:, ::-1]
    return vertices, faces


def _resolve_mesh_path(filename: str, file: Path, where: str) -> Path:
    """Resolve a URDF mesh ``filename`` to a file inside the asset's folder."""
    folder = file.parent
    if filename.startswith("package://"):
        _, _, rest = filename[len("package://") :].partition("/")
        if not rest:
            raise AssetError(f'{where}: expected filename="package://NAME/path", got "{filename}"')
        candidates = [(folder, rest), (folder.parent, rest)]
    elif filename.startswith("file://"):
        candidates = [(folder, filename[len("file://") :])]
    elif "://" in filename:
        raise AssetError(
            f'{where}: expected a relative, file:// or package:// mesh path, got "{filename}"'
        )
    else:
        candidates = [(folder, filename)]
    tried = []
    for base, relative in candidates:
        base = base.resolve()
        resolved = (base / relative).resolve()
        if not resolved.is_relative_to(base):
            raise AssetError(
                f'{where}: mesh path "{filename}" resolves to {resolved}, outside the asset folder {base}'
            )
        if resolved.exists():
            return resolved
        tried.append(str(resolved))
    raise AssetError(f'{where}: mesh file "{filename}" not found (looked for {", ".join(tried)})')


#: Parsed mesh files kept per process, keyed by (resolved path, size, mtime_ns): PartNet-Mobility
#: assets reference hundreds of files and one asset is loaded several times per instance (planning,
#: the posed volume, rendering). Least recently used files beyond this many are dropped.
MESH_CACHE_FILES = 4096
_MESH_CACHE: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray]] = {}


def _mesh_file(shape: etree._Element, file: Path, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and faces (M, 3) of a mesh file, every scene node merged, file frame.

    Read-only arrays, shared by every load of the same unchanged file: copy before mutating.
    """
    filename = shape.get("filename")
    if not filename:
        raise AssetError(f"{where}: needs filename=, got none")
    path = _resolve_mesh_path(filename, file, where)
    suffix = path.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise AssetError(
            f'{where}: unsupported mesh format "{path.suffix}" ({path}); supported: {", ".join(MESH_FORMATS)}'
        )
    try:
        info = path.stat()
    except OSError:  # gone since it was resolved: the read below reports it
        return _read_mesh_file(path, suffix, where)
    key = (str(path), info.st_size, info.st_mtime_ns)
    cached = _MESH_CACHE.pop(key, None)
    if cached is None:
        cached = _read_mesh_file(path, suffix, where)
        for array in cached:
            array.flags.writeable = False
        while len(_MESH_CACHE) >= MESH_CACHE_FILES:
            del _MESH_CACHE[next(iter(_MESH_CACHE))]  # dicts keep insertion order: the oldest use
    _MESH_CACHE[key] = cached  # (re)inserted last = most recently used
    return cached


def _read_mesh_file(path: Path, suffix: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Parse mesh file ``path`` (a supported ``suffix``): vertices (N, 3) float64, faces (M, 3) int64."""
    data = _read_bytes(path, "mesh", where)
    if suffix == ".dae":  # pycollada parses with entities on: screen the XML first
        _parse_xml(data, f"{where}: {path}")
    try:
        # From bytes with no resolver: nothing the file references (materials,
        # textures, other files) is ever opened.
        scene = trimesh.load_scene(
            io.BytesIO(data), file_type=suffix[1:], process=False, skip_materials=True
        )
    except Exception as exc:  # any loader failure means a bad mesh file; re-raised, not swallowed
        raise AssetError(
            f"{where}: cannot parse mesh file {path}: {type(exc).__name__}: {exc}"
        ) from exc
    chunks = []
    for node in scene.graph.nodes_geometry:
        matrix, name = scene.graph[node]
        geometry = scene.geometry.get(name)
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
            chunks.append(_transformed(matrix, geometry.vertices, geometry.faces))
    if not chunks:
        raise AssetError(f"{where}: mesh file {path} is empty: expected triangles, got none")
    vertices, faces = _concatenate(chunks)
    if not np.all(np.isfinite(vertices)):
        raise AssetError(f"{where}: mesh file {path} has NaN or infinite vertex coordinates")
    return vertices, faces


def _concatenate(chunks) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.cumsum([0] + [len(v) for v, _ in chunks[:-1]])
    vertices = np.concatenate([v for v, _ in chunks])
    faces = np.concatenate([f + o for (_, f), o in zip(chunks, offsets, strict=True)])
    return vertices, faces


def _merge(chunks) -> trimesh.Trimesh:
    """One part mesh from (vertices, faces) chunks; an empty mesh when there are none."""
    if not chunks:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    vertices, faces = _concatenate(chunks)
    return trimesh.Trimesh(vertices, faces, process=True)


# --------------------------------------------------------------------------- joints
def _parse_joints(
    root: etree._Element, file: Path, links: Mapping[str, etree._Element]
) -> dict[str, _UrdfJoint]:
    joints: dict[str, _UrdfJoint] = {}
    for index, element in enumerate(root.findall("joint")):
        name = element.get("name")
        where = _at(file, element)
        if not name:
            raise AssetError(f"{where}: needs name=, got none")
        if name in joints:
            raise AssetError(
                f"{where}: duplicate joint name (first defined on line {joints[name].element.sourceline})"
            )
        kind = element.get("type")
        if kind not in JOINT_TYPE_MAP:
            raise AssetError(
                f'{where}: unsupported joint type "{kind}"; supported: {", ".join(JOINT_TYPE_MAP)}'
            )
        if element.find("mimic") is not None:
            raise AssetError(
                f"{_at(file, element, element.find('mimic'))}: mimic joints are not supported "
                "(each part needs its own independent joint value)"
            )
        ends = {}
        for end in ("parent", "child"):
            link_element = element.find(end)
            link = None if link_element is None else link_element.get("link")
            if not link:
                raise AssetError(f"{where}: needs <{end} link=...>, got none")
            if link not in links:
                raise AssetError(
                    f'{_at(file, element, link_element)}: {end} link "{link}" is not defined; '
                    f"links are {_names(links)}"
                )
            ends[end] = link
        if ends["parent"] == ends["child"]:
            raise AssetError(f'{where}: parent and child are the same link "{ends["parent"]}"')

        axis_element = element.find("axis")
        axis_where = _at(file, element, axis_element) if axis_element is not None else where
        axis = _floats(axis_element, "xyz", 3, (1.0, 0.0, 0.0), axis_where)
        if kind != "fixed" and np.any(axis != 0):
            axis = axis / np.abs(axis).max()  # an axis of 1e308 would overflow its norm
        norm = float(np.linalg.norm(axis))
        if kind != "fixed":
            if norm == 0.0:
                raise AssetError(
                    f'{axis_where}: expected a nonzero axis, got xyz="{axis_element.get("xyz")}"'
                )
            axis = axis / norm

        lower, upper = -math.inf, math.inf
        if kind in LIMITED_TYPES:
            limit = element.find("limit")
            if limit is None or limit.get("lower") is None or limit.get("upper") is None:
                got = (
                    "none"
                    if limit is None
                    else etree.tostring(limit, encoding="unicode", with_tail=False)
                )
                raise AssetError(f"{where}: {kind} joint needs <limit lower= upper=>, got {got}")
            limit_where = _at(file, element, limit)
            lower = float(_floats(limit, "lower", 1, None, limit_where)[0])
            upper = float(_floats(limit, "upper", 1, None, limit_where)[0])
            if lower > upper:
                raise AssetError(
                    f"{limit_where}: expected lower <= upper, got lower={lower} > upper={upper}"
                )
            if max(abs(lower), abs(upper)) > MAX_LIMIT:
                raise AssetError(
                    f"{limit_where}: expected limits within +-{MAX_LIMIT:g}, got lower={lower}, upper={upper}"
                )

        joints[name] = _UrdfJoint(
            name=name,
            type=kind,
            parent=ends["parent"],
            child=ends["child"],
            origin=_origin(element, file, element),
            axis=axis,
            lower=lower,
            upper=upper,
            index=index,
            element=element,
        )
    return joints


def _joint_tree(
    links: Mapping[str, etree._Element], joints: Mapping[str, _UrdfJoint], file: Path
) -> tuple[str, list[_UrdfJoint]]:
    """The root link and all joints in topological order (parents first, ties in document order)."""
    parent_joint: dict[str, _UrdfJoint] = {}
    children: dict[str, list[_UrdfJoint]] = {name: [] for name in links}
    for joint in joints.values():
        if joint.child in parent_joint:
            first = parent_joint[joint.child]
            raise AssetError(
                f'{_at(file, joint.element)}: link "{joint.child}" already has parent joint "{first.name}" '
                f"(line {first.element.sourceline}); kinematic loops are not supported, expected a tree"
            )
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        got = (
            "none (every link has a parent: kinematic loop)"
            if not roots
            else f"{len(roots)}: {_names(roots)}"
        )
        raise AssetError(
            f"{file}: expected exactly one root link (a link no joint has as child), got {got}"
        )
    root = roots[0]
    order: list[_UrdfJoint] = []
    ready = [(j.index, j.name) for j in children[root]]
    heapq.heapify(ready)
    while ready:
        joint = joints[heapq.heappop(ready)[1]]
        order.append(joint)
        for child in children[joint.child]:
            heapq.heappush(ready, (child.index, child.name))
    if len(order) != len(joints):
        reached = {root} | {j.child for j in order}
        stray = [name for name in links if name not in reached]
        raise AssetError(
            f'{file}: links {_names(stray)} are not connected to root link "{root}" '
            "(kinematic loop); expected a tree"
        )
    return root, order


def _zero_frames(
    root: str, order: list[_UrdfJoint], frozen: Mapping[str, float]
) -> dict[str, np.ndarray]:
    """(4, 4) pose of every link in the root frame at the zero configuration."""
    frames = {root: np.eye(4)}
    for joint in order:
        motion = _axis_motion(joint, frozen.get(joint.name, 0.0))
        frames[joint.child] = frames[joint.parent] @ joint.origin @ motion
    return frames


# --------------------------------------------------------------------------- parts
@dataclass
class _PartPlan:
    parts: list[tuple[str, list[str]]]  # (part name, links), base first
    joints: list[tuple[str, str, int, int]]  # (category name, URDF joint, parent id, child id)
    frozen: dict[str, float]  # unmapped movable URDF joint -> frozen value


def _auto_parts(root: str, order: list[_UrdfJoint]) -> _PartPlan:
    parts = [(BASE_PART_NAME, [root])]
    part_of = {root: 0}
    plan_joints = []
    for joint in order:
        if joint.type == "fixed":
            part_of[joint.child] = part_of[joint.parent]
            parts[part_of[joint.child]][1].append(joint.child)
            continue
        parts.append((joint.child, [joint.child]))
        part_of[joint.child] = len(parts) - 1
        plan_joints.append(
            (
                joint.name,
                joint.name,
                BASE_PART_ID + part_of[joint.parent],
                BASE_PART_ID + len(parts) - 1,
            )
        )
    return _PartPlan(parts, plan_joints, {})


def _load_mapping(mapping, urdf_path: Path, dict_label: str | None = None) -> tuple[dict | None, str | None]:
    """The mapping dict and a label naming where it came from (for messages and metadata)."""
    if mapping is None:
        beside = urdf_path.with_suffix(".json")
        if not beside.is_file():
            return None, None
        data = _read_json(beside)
        if not (isinstance(data, dict) and "parts" in data and "joints" in data):
            return None, None
        mapping, label = data, str(beside)
    elif isinstance(mapping, str | Path):
        label = str(mapping)
        mapping = _read_json(Path(mapping))
    elif isinstance(mapping, Mapping):
        label = dict_label or f"mapping dict for {urdf_path}"
    else:
        raise AssetError(
            f"mapping: expected a dict or a JSON file path, got {type(mapping).__name__}"
        )
    if not isinstance(mapping, Mapping):
        raise AssetError(f"{label}: expected a JSON object, got {type(mapping).__name__}")
    parts = mapping.get("parts")
    if not isinstance(parts, Mapping) or not parts:
        raise AssetError(
            f'{label}: "parts": expected a non-empty {{part: [link, ...]}} object, got {parts!r}'
        )
    for name, part_links in parts.items():
        if (
            not isinstance(part_links, list | tuple)
            or not part_links
            or not all(isinstance(link, str) for link in part_links)
        ):
            raise AssetError(
                f'{label}: parts["{name}"]: expected a non-empty list of link names, got {part_links!r}'
            )
    joints = mapping.get("joints", {})
    if not isinstance(joints, Mapping):
        raise AssetError(
            f'{label}: "joints": expected a {{category_joint: urdf_joint}} object, got {joints!r}'
        )
    names = {}
    for name, entry in joints.items():
        urdf_name = entry.get("joint") if isinstance(entry, Mapping) else entry
        if not isinstance(urdf_name, str):
            raise AssetError(
                f'{label}: joints["{name}"]: expected a URDF joint name or '
                f'{{"joint": name, "closed": "lower" | "upper" | value, "opens": +1 | -1}}, got {entry!r}'
            )
        names[name] = urdf_name
    try:
        convention = parse_convention(mapping, label)
    except ValueError as error:
        raise AssetError(str(error)) from error
    return {**mapping, "joints": names, "convention": convention}, label


def _mapped_parts(
    mapping: Mapping,
    label: str,
    root: str,
    order: list[_UrdfJoint],
    links: Mapping[str, etree._Element],
    joints: Mapping[str, _UrdfJoint],
) -> _PartPlan:
    part_names = list(mapping["parts"])
    listed: dict[str, int] = {}
    for index, name in enumerate(part_names):
        for link in mapping["parts"][name]:
            if link not in links:
                raise AssetError(
                    f'{label}: parts["{name}"]: link "{link}" is not in the URDF; links are {_names(links)}'
                )
            if link in listed:
                raise AssetError(
                    f'{label}: parts["{name}"]: link "{link}" is already listed in part "{part_names[listed[link]]}"'
                )
            listed[link] = index
    if listed.get(root, 0) != 0:
        raise AssetError(
            f'{label}: parts["{part_names[listed[root]]}"]: lists the root link "{root}", which always belongs '
            f'to the first (base) part "{part_names[0]}"'
        )
    listed[root] = 0  # the root link (and what is fixed to it) is the base without being listed

    mapped: dict[str, str] = {}  # URDF joint -> category joint
    joint_of_part: dict[int, str] = {}
    for category_name, urdf_name in mapping["joints"].items():
        key = f'{label}: joints["{category_name}"]'
        joint = joints.get(urdf_name)
        if joint is None:
            movable = [j.name for j in order if j.type != "fixed"]
            raise AssetError(
                f'{key}: joint "{urdf_name}" is not in the URDF; movable joints are {_names(movable)}'
            )
        if joint.type == "fixed":
            raise AssetError(
                f'{key}: joint "{urdf_name}" is fixed; expected a revolute, continuous or prismatic joint'
            )
        if urdf_name in mapped:
            raise AssetError(
                f'{key}: joint "{urdf_name}" is already mapped as "{mapped[urdf_name]}"'
            )
        part = listed.get(joint.child)
        if part is None or part == 0:
            where = "the base part" if part == 0 else "no part"
            raise AssetError(
                f'{key}: child link "{joint.child}" of joint "{urdf_name}" is in {where}; '
                "expected it listed in the moving part the joint moves"
            )
        if part in joint_of_part:
            raise AssetError(
                f'{key}: part "{part_names[part]}" already moves with joint "{joint_of_part[part]}"; '
                "expected exactly one mapped joint per moving part"
            )
        mapped[urdf_name] = category_name
        joint_of_part[part] = urdf_name
    for index, name in enumerate(part_names[1:], start=1):
        if index not in joint_of_part:
            raise AssetError(
                f'{label}: parts["{name}"]: expected exactly one mapped joint whose child link is in this part, got none'
            )

    part_of = {root: 0}
    members: list[list[str]] = [[root]] + [[] for _ in part_names[1:]]
    parent_part: dict[int, int] = {}
    frozen: dict[str, float] = {}
    for joint in order:
        if joint.name in mapped:
            part = listed[joint.child]
            parent_part[part] = part_of[joint.parent]
            if parent_part[part] >= part:
                raise AssetError(
                    f'{label}: parts["{part_names[part]}"]: must come after its parent part '
                    f'"{part_names[parent_part[part]]}" in the mapping\'s order'
                )
        else:
            part = part_of[joint.parent]
            if joint.child in listed and listed[joint.child] != part:
                how = "fixed joint" if joint.type == "fixed" else "unmapped (frozen) joint"
                raise AssetError(
                    f'{label}: parts["{part_names[listed[joint.child]]}"]: link "{joint.child}" is attached by '
                    f'{how} "{joint.name}" to part "{part_names[part]}"; expected it in that part, '
                    "or map the joint"
                )
            if joint.type != "fixed":
                frozen[joint.name] = min(max(0.0, joint.lower), joint.upper)
        part_of[joint.child] = part
        members[part].append(joint.child)

    plan_joints = [
        (
            mapped[joint_of_part[p]],
            joint_of_part[p],
            BASE_PART_ID + parent_part[p],
            BASE_PART_ID + p,
        )
        for p in range(1, len(part_names))
    ]
    return _PartPlan(list(zip(part_names, members, strict=True)), plan_joints, frozen)
