"""Procedural storage boxes: an open-top box and a lid hinged at its back top edge.

Object frame (shared by every generator): +y up, +z front, x to the right,
metres; the box rests on y = 0 and is centred in x and z. At the zero
configuration the lid is closed; a positive angle lifts its front edge (the hinge
axis is -x, at the back top edge).

Parts (manifest order): ``box`` (walls of sampled thickness around a real cavity,
optionally tapered, rounded in plan, with side handles and feet) and ``lid``
(a slab with a skirt that overhangs the walls, a rim that fits inside them, or
neither; optional knob/bar/tab and hinge knuckles).

Why the lid never touches the box (checked by the tests): in hinge coordinates
(v up, w forward from the hinge line) every lid point above the hinge (v >= 0,
w >= 0) turns to w' < 0, behind the box, before it can drop below v = 0; the box
itself lies in w >= ``hinge_offset`` and v <= -gap. The skirt hangs outside the
box walls and only rises and moves outwards while it turns; side handles stay
below the skirt. The inset rim moves towards the front wall while it rises, so
its front is placed where its arc clears that wall (:func:`_rim_front`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from manifold3d import CrossSection, Manifold

from datagen.procedural import register_generator
from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec
from datagen.procedural.shapes import (
    CIRCLE_SEGMENTS,
    box,
    cylinder,
    difference,
    round_offset,
    rounded_rect_prism,
    to_trimesh,
    union,
)

#: Gap between the box top and the closed lid, metres.
LID_GAP = 0.002
#: Clearance between the lid's skirt or rim and the box walls, metres.
SKIRT_CLEARANCE = 0.0025
#: Clearance kept between the hinge knuckles (or the lid's back edge) and the box, metres.
HINGE_CLEARANCE = 0.002
#: Draws tried per instance: a rare near-degenerate combination (two faces a float32
#: ulp apart) makes coincident vertices, and the part is no longer watertight once
#: its vertices are merged; such a build is drawn again.
MAX_ATTEMPTS = 8
#: Components of one part overlap by this much so that their union is one connected solid.
OVERLAP = 0.001
#: Cutters poke this far past the faces they open.
CUT_MARGIN = 0.02
#: Faces of one part's components are kept at least this far from being coplanar
#: (coplanar or touching faces give coincident vertices, which break watertightness
#: once the mesh's vertices are merged).
SETBACK = 0.001
#: Shortest side handle worth building, metres (a hand is ~0.08 m wide).
MIN_HANDLE_LENGTH = 0.05

COLORS = {
    "red": (0.75, 0.16, 0.14),
    "blue": (0.18, 0.36, 0.70),
    "green": (0.25, 0.55, 0.30),
    "yellow": (0.90, 0.75, 0.20),
    "white": (0.92, 0.92, 0.90),
    "grey": (0.55, 0.56, 0.58),
    "black": (0.12, 0.12, 0.13),
    "pine": (0.80, 0.65, 0.45),
    "walnut": (0.42, 0.29, 0.20),
}

LID_STYLES = ("overhang", "inset", "flat")
TOP_HANDLES = ("none", "knob", "bar", "tab")
SIDE_HANDLES = ("none", "cutout", "bar", "lug")
FEET = ("none", "pads", "runners")


@dataclass(frozen=True)
class StorageBoxParams:
    """Every sampled parameter of one box; lengths in metres, angles in radians.

    Ranges are those :func:`sample_params` draws from. Style-specific fields are sampled for
    every instance and only used by their style.
    """

    width: float  # box top x extent, [0.20, 0.70]
    depth: float  # box top z extent, width * [0.45, 1.0], >= 0.15
    height: float  # box y extent (feet excluded), width * [0.35, 0.9], in [0.10, 0.50]
    wall: float  # wall thickness (horizontal), [0.004, min(0.018, 0.06 * width)]
    bottom: float  # bottom thickness, [wall, 1.5 * wall]
    corner_radius: float  # plan corner radius, 0 (p = 0.35) or [0.01, min(0.08, 0.25 * min(width, depth))]
    taper: float  # inward slope of the walls towards the bottom, 0 (p = 0.4) or [0.02, 0.12]
    foot_style: str  # one of FEET
    foot_height: float  # [0.005, 0.02]; 0 for "none"
    foot_size: float  # pad radius / runner width, [0.008, 0.02]
    side_handles: str  # one of SIDE_HANDLES ("none" where the walls are too low)
    handle_length: float  # handle z extent, [0.06, min(0.15, 0.5 * depth)]
    handle_height: float  # cutout/lug y extent, [0.02, 0.035]
    handle_reach: float  # bar/lug distance out from the wall, [0.012, 0.03]
    handle_radius: float  # bar radius, [0.004, 0.007]
    lid_style: str  # one of LID_STYLES
    lid_thickness: float  # slab, [0.006, 0.025]
    lid_overhang: float  # overhang: [0.005, 0.02] (skirt outside the walls), flat: [0, 0.01], inset: 0
    lid_edge_radius: float  # slab edge rounding when the plan is sharp, [0, 0.45 * lid_thickness]
    skirt_height: float  # overhang skirt, [0.01, min(0.035, 0.25 * height)]
    rim_height: float  # inset rim depth into the box, [0.006, min(0.02, 0.2 * height)]
    rim_thickness: float  # inset rim band, [0.003, 0.008]
    knuckles: int  # 1: two hinge knuckles on the lid's back edge, 0: none
    knuckle_radius: float  # [0.004, 0.008]
    knuckle_length: float  # [0.03, 0.06]
    top_handle: str  # one of TOP_HANDLES
    top_handle_size: float  # knob radius [0.01, 0.02] / bar length fraction [0.25, 0.5] / tab width [0.04, 0.10]
    top_handle_height: float  # knob/bar height above the slab, tab reach, [0.012, 0.03]
    top_handle_position: float  # knob/bar position from the hinge (0) to the front (1), [0.4, 0.8]
    lid_limit: float  # lid joint upper limit, [2.10, 2.20]
    box_color: str  # key of COLORS
    lid_color: str  # key of COLORS (same as box_color with p = 0.6)


def sample_params(rng: np.random.Generator) -> StorageBoxParams:
    """Draw one box's parameters (all randomness from ``rng``, in a fixed order)."""

    def u(low: float, high: float) -> float:
        return float(rng.uniform(low, max(low, high)))

    def pick(options):
        return options[int(rng.integers(len(options)))]

    v: dict = {}
    w = v["width"] = u(0.20, 0.70)
    d = v["depth"] = max(0.15, w * u(0.45, 1.0))
    h = v["height"] = float(np.clip(w * u(0.35, 0.9), 0.10, 0.50))
    t = v["wall"] = u(0.004, min(0.018, 0.06 * w))
    v["bottom"] = u(t, 1.5 * t)
    v["corner_radius"] = 0.0 if rng.random() < 0.35 else u(0.01, min(0.08, 0.25 * min(w, d)))
    v["taper"] = 0.0 if rng.random() < 0.4 else u(0.02, 0.12)
    v["foot_style"] = pick(FEET)
    v["foot_height"] = 0.0 if v["foot_style"] == "none" else u(0.005, 0.02)
    v["foot_size"] = u(0.008, 0.02)
    v["side_handles"] = pick(SIDE_HANDLES)
    v["handle_length"] = u(0.06, min(0.15, 0.5 * d))
    v["handle_height"] = u(0.02, 0.035)
    v["handle_reach"] = u(0.012, 0.03)
    v["handle_radius"] = u(0.004, 0.007)
    v["lid_style"] = pick(LID_STYLES)
    lt = v["lid_thickness"] = u(0.006, 0.025)
    v["lid_overhang"] = {"overhang": u(0.005, 0.02), "flat": u(0.0, 0.01), "inset": 0.0}[v["lid_style"]]
    v["lid_edge_radius"] = u(0.0, 0.45 * lt)
    v["skirt_height"] = u(0.01, min(0.035, 0.25 * h))
    v["rim_height"] = u(0.006, min(0.02, 0.2 * h))
    v["rim_thickness"] = u(0.003, 0.008)
    v["knuckles"] = int(rng.random() < 0.5)
    v["knuckle_radius"] = u(0.004, 0.008)
    v["knuckle_length"] = u(0.03, 0.06)
    v["top_handle"] = pick(TOP_HANDLES)
    size_range = {"none": (0.0, 0.0), "knob": (0.01, 0.02), "bar": (0.25, 0.5), "tab": (0.04, 0.10)}
    v["top_handle_size"] = u(*size_range[v["top_handle"]])
    v["top_handle_height"] = u(0.012, 0.03)
    v["top_handle_position"] = u(0.4, 0.8)
    v["lid_limit"] = u(2.10, 2.20)
    names = tuple(COLORS)
    v["box_color"] = pick(names)
    v["lid_color"] = v["box_color"] if rng.random() < 0.6 else pick(names)
    if _handle_y(StorageBoxParams(**v)) is None:
        v["side_handles"] = "none"
    return StorageBoxParams(**v)


def _frustum(width: float, depth: float, corner: float, y0: float, y1: float, inset: float) -> Manifold:
    """A rounded-rectangle prism from y0 to y1: ``width`` x ``depth`` at y1, each side ``inset`` smaller at y0."""
    corner = min(corner, 0.49 * min(width, depth))
    section = CrossSection.square((width - 2 * corner, depth - 2 * corner), center=True)
    if corner > 1e-6:
        section = round_offset(section, corner)
    scale = ((width - 2 * inset) / width, (depth - 2 * inset) / depth)
    # Extruded along +z with the scaled end at z = y1 - y0; rotating +90 deg about x
    # sends z to -y (the scaled end to the bottom) and the section's y to z.
    solid = Manifold.extrude(section, y1 - y0, scale_top=scale).rotate((90.0, 0.0, 0.0))
    return solid.translate((0.0, y1, 0.0))


@dataclass(frozen=True)
class _Layout:
    y0: float  # box bottom (on the feet)
    top: float  # box top
    hinge_y: float
    hinge_z: float
    slope: float  # horizontal inset of the walls per metre down


def _layout(p: StorageBoxParams) -> _Layout:
    top = p.foot_height + p.height
    offset = (p.knuckle_radius if p.knuckles else 0.0) + HINGE_CLEARANCE
    return _Layout(p.foot_height, top, top + LID_GAP, -p.depth / 2 - offset, p.taper)


def _outer_half(p: StorageBoxParams, lay: _Layout, y: float) -> tuple[float, float]:
    """Outer half width and half depth of the walls at height ``y``."""
    inset = lay.slope * (lay.top - y)
    return p.width / 2 - inset, p.depth / 2 - inset


def _handle_y(p: StorageBoxParams) -> float | None:
    """Centre height of the side handles, or None where the walls are too low or short for them."""
    if p.side_handles == "none":
        return 0.0
    lay = _layout(p)
    below_lid = p.skirt_height + 0.01 if p.lid_style == "overhang" else 0.015
    size = p.handle_height if p.side_handles != "bar" else 3.2 * p.handle_radius
    y = lay.top - below_lid - size / 2
    floor = lay.y0 + p.bottom + 0.015
    return y if y - size / 2 >= floor and _handle_length(p, lay, y) >= MIN_HANDLE_LENGTH else None


def _handle_length(p: StorageBoxParams, lay: _Layout, y: float) -> float:
    """Side handle z extent: as sampled, but on the straight part of the (tapered) side wall."""
    half_d = _outer_half(p, lay, y - p.handle_height)[1]
    return min(p.handle_length, 2 * (half_d - p.corner_radius - 0.01))


def _box(p: StorageBoxParams, lay: _Layout) -> Manifold:
    t, rc = p.wall, p.corner_radius
    outer = _frustum(p.width, p.depth, rc, lay.y0, lay.top, lay.slope * p.height)
    floor = lay.y0 + p.bottom
    grow = lay.slope * CUT_MARGIN
    cavity = _frustum(p.width - 2 * t + 2 * grow, p.depth - 2 * t + 2 * grow, max(rc - t, 0.0),
                      floor, lay.top + CUT_MARGIN, lay.slope * (lay.top + CUT_MARGIN - floor))
    cuts = [cavity]
    pieces = []
    y = _handle_y(p)
    if p.side_handles == "cutout":
        length = _handle_length(p, lay, y)
        cuts.append(rounded_rect_prism(length, p.handle_height, p.width + CUT_MARGIN, 0.5 * p.handle_height,
                                       (0.0, y, 0.0), axis="x"))
    elif p.side_handles in ("bar", "lug"):
        pieces += _side_handles(p, lay, y)
    pieces += _feet(p, lay)
    return union(difference(outer, *cuts), *pieces)


def _side_handles(p: StorageBoxParams, lay: _Layout, y: float) -> list:
    """Bars on two bosses, or lugs, on both side walls at height ``y``."""
    t = p.wall
    half = (3.2 * p.handle_radius if p.side_handles == "bar" else p.handle_height) / 2
    # The mounting face must stay inside the (slanted) wall over the handle's height.
    x_low = _outer_half(p, lay, y - half)[0]
    x_high = _outer_half(p, lay, y + half)[0]
    x_in = (x_low + x_high - t) / 2
    reach = p.handle_reach
    length = _handle_length(p, lay, y)
    pieces = []
    for sx in (-1.0, 1.0):
        if p.side_handles == "lug":
            size = (x_high + reach - x_in, p.handle_height, length)
            pieces.append(box(size, (sx * (x_in + size[0] / 2), y, 0.0), 0.3 * p.handle_height))
            continue
        r = p.handle_radius
        bar_x = x_high + reach
        for sz in (-1.0, 1.0):
            z = sz * (length / 2 - 1.6 * r)
            size = (bar_x + 0.5 * r - x_in, 3.2 * r, 3.2 * r)
            pieces.append(box(size, (sx * (x_in + size[0] / 2), y, z), r))
        pieces.append(cylinder(r, length - 3.2 * r, (sx * bar_x, y, 0.0)))
    return pieces


def _feet(p: StorageBoxParams, lay: _Layout) -> list:
    if p.foot_style == "none":
        return []
    bw, bd = _outer_half(p, lay, lay.y0)
    s, h = p.foot_size, p.foot_height + OVERLAP
    inset = s + 0.004 + 0.3 * p.corner_radius
    if p.foot_style == "pads":
        return [cylinder(s, h, (sx * (bw - inset), h / 2, sz * (bd - inset)), axis="y", radius_end=0.85 * s)
                for sx in (-1, 1) for sz in (-1, 1)]
    length = 2 * (bd - inset) + 2 * s
    return [box((2 * s, h, length), (sx * (bw - inset), h / 2, 0.0), 0.3 * min(s, h)) for sx in (-1, 1)]


def _rim_front(p: StorageBoxParams, lay: _Layout) -> float:
    """Largest z of the inset rim's front face whose swing clears the front wall.

    A rim point at hinge coordinates (v, w), v < 0, rises along its circle towards
    the front wall; at height v' its w' is sqrt(w^2 + v^2 - v'^2). It must stay
    SKIRT_CLEARANCE behind the wall's inner face all the way up to the box top.
    """
    drop = p.rim_height  # rim bottom below the hinge line
    best = math.inf
    for v_up in np.linspace(-drop, -LID_GAP, 9):
        y = lay.hinge_y + v_up
        inner = _outer_half(p, lay, y)[1] - p.wall - SKIRT_CLEARANCE - lay.hinge_z
        best = min(best, math.sqrt(max(inner**2 - drop**2 + v_up**2, 0.0)))
    return lay.hinge_z + best


def _lid(p: StorageBoxParams, lay: _Layout) -> Manifold:
    w, d, lt, rc = p.width, p.depth, p.lid_thickness, p.corner_radius
    ov = p.lid_overhang
    y0 = lay.hinge_y
    z0, z1 = lay.hinge_z, d / 2 + ov
    slab_w = w + 2 * ov
    if p.lid_style == "overhang":
        # Slab and skirt in one prism, hollowed from below: the box top plus clearance, and
        # everything behind the straight part of the side walls (it would swing into the back wall).
        sh, c = p.skirt_height, SKIRT_CLEARANCE
        corner = rc + ov if rc > 0 else 0.0
        cap = rounded_rect_prism(slab_w, z1 - z0, lt + sh, corner, (0.0, y0 + (lt - sh) / 2, (z0 + z1) / 2),
                                 axis="y")
        y_cut = y0 - (sh + CUT_MARGIN) / 2
        inner = rounded_rect_prism(w + 2 * c, d + 2 * c, sh + CUT_MARGIN, rc + c if rc > 0 else 0.0,
                                   (0.0, y_cut, 0.0), axis="y")
        zb0, zb1 = z0 - CUT_MARGIN, -d / 2 + rc + 0.005
        back = box((slab_w + CUT_MARGIN, sh + CUT_MARGIN, zb1 - zb0), (0.0, y_cut, (zb0 + zb1) / 2))
        pieces = [difference(cap, inner, back)]
    elif rc > 0:
        pieces = [rounded_rect_prism(slab_w, z1 - z0, lt, rc + ov, (0.0, y0 + lt / 2, (z0 + z1) / 2), axis="y")]
    else:
        pieces = [box((slab_w, lt, z1 - z0), (0.0, y0 + lt / 2, (z0 + z1) / 2), p.lid_edge_radius)]
    if p.lid_style == "inset":
        pieces.append(_rim(p, lay))
    pieces += _top_handle(p, lay, z0, z1)
    if p.knuckles:
        r, length = p.knuckle_radius, p.knuckle_length
        for sx in (-1.0, 1.0):
            x = sx * (w / 2 - rc - 0.01 - length / 2)
            # Turned half a segment so that no vertex lands on the slab's faces through the hinge line.
            knuckle = cylinder(r, length, axis="x").rotate((180.0 / CIRCLE_SEGMENTS, 0.0, 0.0))
            pieces.append(knuckle.translate((x, lay.hinge_y, lay.hinge_z)))
            # A leaf ties the knuckle into the slab past the slab's rounded back edge.
            ly0, ly1 = lay.hinge_y + 0.3 * r, lay.hinge_y + 0.8 * lt
            lz0, lz1 = lay.hinge_z - 0.5 * r, lay.hinge_z + r + p.lid_edge_radius + 0.005
            pieces.append(box((0.8 * length, ly1 - ly0, lz1 - lz0), (x, (ly0 + ly1) / 2, (lz0 + lz1) / 2)))
    return union(*pieces)


def _rim(p: StorageBoxParams, lay: _Layout) -> Manifold:
    """The inset lid's rim: a band hanging into the opening with SKIRT_CLEARANCE to the walls."""
    drop = p.rim_height
    y_bottom = lay.hinge_y - drop
    half_w, half_d = _outer_half(p, lay, y_bottom)
    c = SKIRT_CLEARANCE
    x1 = half_w - p.wall - c
    zb = -half_d + p.wall + c
    zf = min(half_d - p.wall - c, _rim_front(p, lay))
    corner = max(p.corner_radius - p.wall - c, 0.0)
    height = drop + OVERLAP
    center = (0.0, y_bottom + height / 2, (zb + zf) / 2)
    band = p.rim_thickness
    outer = rounded_rect_prism(2 * x1, zf - zb, height, corner, center, axis="y")
    inner = rounded_rect_prism(2 * (x1 - band), zf - zb - 2 * band, height + CUT_MARGIN, max(corner - band, 0.0),
                               center, axis="y")
    return difference(outer, inner)


def _top_handle(p: StorageBoxParams, lay: _Layout, z0: float, z1: float) -> list:
    top = lay.hinge_y + p.lid_thickness
    z = z0 + p.top_handle_position * (z1 - z0)
    h = p.top_handle_height
    if p.top_handle == "knob":
        r = p.top_handle_size
        # The stem runs into the cap: solids that only touch stay separate bodies.
        stem = cylinder(0.5 * r, 0.6 * h + 2 * OVERLAP, (0.0, top + 0.3 * h, z), axis="y")
        # Along y a cylinder has ``radius`` at its top end: the cap widens upwards.
        cap = cylinder(r, 0.4 * h, (0.0, top + 0.8 * h, z), axis="y", radius_end=0.85 * r)
        return [stem, cap]
    if p.top_handle == "bar":
        length = p.top_handle_size * p.width
        r = 0.006
        posts = [box((2.4 * r, h + OVERLAP, 2.4 * r), (sx * (length / 2 - 1.2 * r), top + h / 2 - OVERLAP / 2, z), 0.5 * r)
                 for sx in (-1, 1)]
        return [cylinder(r, length, (0.0, top + h - r, z), axis="x"), *posts]
    if p.top_handle == "tab":
        thick = max(0.6 * p.lid_thickness, 0.005)
        # Sunk 3 mm into the lid's front and not flush with its top: coplanar faces (or a rounding's
        # vertex ring on a face) give coincident vertices, which break watertightness.
        size = (p.top_handle_size, thick, h + 0.003)
        y = top - thick / 2 - SETBACK
        return [box(size, (0.0, y, z1 + (h - 0.003) / 2), 0.35 * thick)]
    return []


def build_from_params(p: StorageBoxParams, name: str) -> AssetSpec:
    """The storage box described by ``p`` (as made by :func:`sample_params`)."""
    lay = _layout(p)
    box_part = PartSpec("box", to_trimesh(_box(p, lay)), COLORS[p.box_color])
    lid_part = PartSpec("lid", to_trimesh(_lid(p, lay)), COLORS[p.lid_color])
    # About -x, a positive angle lifts the lid's front (+z) edge.
    joint = JointSpec("lid", "revolute", "box", "lid", (0.0, lay.hinge_y, lay.hinge_z), (-1.0, 0.0, 0.0),
                      0.0, p.lid_limit)
    return AssetSpec(name, "storage_box", [box_part, lid_part], [joint], dataclasses.asdict(p))


@register_generator("storage_box")
def build_storage_box(rng: np.random.Generator, name: str) -> AssetSpec:
    """A random storage box (see :func:`sample_params` for what varies).

    A build whose part meshes are not each one watertight body is drawn again from
    the same ``rng`` (deterministic); ``params["build_attempt"]`` counts the redraws.
    """
    for attempt in range(MAX_ATTEMPTS):
        spec = build_from_params(sample_params(rng), name)
        if all(part.mesh.is_watertight and part.mesh.body_count == 1 for part in spec.parts):
            spec.params["build_attempt"] = attempt
            return spec
    raise RuntimeError(f"{name}: no watertight storage_box in {MAX_ATTEMPTS} draws")
