"""Procedural drawer cabinets: a hollow carcass with two stacked drawers on slides.

Object frame (shared by every generator): +y up, +z front (the drawer side), x to
the right, metres; the cabinet rests on y = 0 and is centred in x and z. At the
zero configuration both drawers are closed; a joint value is the slide distance
along +z in metres, limits ``[0, slide_fraction * drawer box depth]``.

Parts (manifest order): ``body`` (carcass with its top, plinth/feet/legs),
``top_drawer``, ``bottom_drawer``. Each drawer is an open-top box with a real
cavity, a front panel (overlay or inset) and a handle (bar, knob or recessed grip).

Why nothing collides (checked by the tests): a drawer only slides along +z; its
tray lies inside its opening with clearance on every side and its front and
handle lie in front of the carcass, within the front's x-y footprint, and the
fronts are ``front_gap`` apart. So no sliding drawer meets the body or the other
drawer, open or closed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from manifold3d import Manifold

from datagen.procedural import register_generator
from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec
from datagen.procedural.shapes import (
    box,
    cylinder,
    difference,
    rounded_rect_prism,
    to_trimesh,
    union,
)

#: Gap between the drawer box and the compartment floor, metres: the runners' play,
#: above the 1 mm the parts must keep apart.
DRAWER_BOTTOM_GAP = 0.003
#: Draws tried per instance: a rare near-degenerate combination (two faces a float32
#: ulp apart) makes coincident vertices, and the part is no longer watertight once
#: its vertices are merged; such a build is drawn again.
MAX_ATTEMPTS = 8
#: Components of one part overlap by this much so that their union is one connected solid.
OVERLAP = 0.001
#: Cutters poke this far past the faces they open, so no zero-thickness skin is left.
CUT_MARGIN = 0.02
#: Faces of one part's components are kept at least this far from being coplanar
#: (coplanar or touching faces give coincident vertices, which break watertightness
#: once the mesh's vertices are merged).
SETBACK = 0.002
#: Smallest drawer opening height, metres: below it a drawer is no longer a drawer.
MIN_OPENING = 0.1

#: Carcass/front colours (linear RGB), in a fixed order so sampling is deterministic.
COLORS = {
    "oak": (0.72, 0.55, 0.36),
    "walnut": (0.42, 0.29, 0.20),
    "birch": (0.86, 0.77, 0.62),
    "white": (0.92, 0.92, 0.90),
    "grey": (0.55, 0.56, 0.58),
    "graphite": (0.22, 0.23, 0.25),
    "sage": (0.58, 0.67, 0.56),
    "navy": (0.20, 0.26, 0.40),
}

BASE_STYLES = ("none", "plinth", "feet", "legs")
FRONT_STYLES = ("overlay", "inset")
HANDLE_STYLES = ("bar", "knob", "recess")


@dataclass(frozen=True)
class DrawerCabinetParams:
    """Every sampled parameter of one cabinet; lengths in metres.

    Ranges are those :func:`sample_params` draws from. Style-specific fields are
    sampled for every instance and only used by their style.
    """

    width: float  # carcass x extent, [0.40, 0.90]
    height: float  # total y extent including top and base, [0.50, 1.10]
    depth: float  # carcass z extent, [0.35, 0.60]
    panel_thickness: float  # sides, top, bottom and dividers, [0.012, 0.025]
    back_thickness: float  # back panel, [0.006, 0.015]
    edge_radius: float  # carcass edge rounding, 0 (sharp, p = 0.4) or [0.002, 0.8 * panel_thickness]
    top_style: str  # "flush" (the carcass top) or "slab" (a separate top board)
    top_thickness: float  # slab thickness, [0.018, 0.040]; 0 for "flush"
    top_overhang_side: float  # slab overhang left/right, [0.003, 0.03]; 0 for "flush"
    top_overhang_front: float  # slab overhang at the front, [0.003, 0.03]; 0 for "flush"
    top_edge_radius: float  # slab edge rounding, [0, 0.45 * top_thickness]
    base_style: str  # one of BASE_STYLES
    base_height: float  # plinth [0.04, 0.10], feet [0.015, 0.05], legs [0.10, 0.25] (<= 0.25 height); 0 for "none"
    plinth_setback: float  # plinth set back from the front, [0.004, 0.06]
    foot_radius: float  # feet and legs (top) radius, [0.012, 0.03]
    foot_square: int  # 1: square feet/legs, 0: round
    leg_taper: float  # leg bottom radius / top radius, [0.5, 1.0]
    foot_inset: float  # feet/legs inset from the carcass corners, [0.005, 0.04]
    niche: int  # 1: an open niche below the drawers (tall cabinets only), else 0
    niche_fraction: float  # niche share of the interior height, [0.25, 0.45]
    top_drawer_fraction: float  # top drawer share of the drawer zone, chosen in [0.35, 0.60]
    front_style: str  # one of FRONT_STYLES
    front_thickness: float  # drawer front panel, [0.015, 0.025]
    front_gap: float  # reveal around/between fronts, [0.002, 0.005]
    front_overlay: float  # overlay fronts cover this fraction of the panel edges, [0.4, 0.95]
    front_radius: float  # front panel edge rounding, 0 (p = 0.4) or [0.002, 0.45 * front_thickness]
    drawer_wall: float  # drawer box wall, [0.008, 0.015]
    drawer_bottom: float  # drawer box bottom, [0.006, 0.012]
    drawer_side_gap: float  # drawer box to carcass side (runners), [0.004, 0.014]
    drawer_top_gap: float  # drawer box top to compartment ceiling, [0.010, 0.030]
    drawer_back_gap: float  # drawer box back to back panel, [0.010, 0.040]
    slide_fraction: float  # slide length / drawer box depth, [0.60, 0.85]
    handle_style: str  # one of HANDLE_STYLES
    handle_height_fraction: float  # handle height on the front (0 bottom, 1 top), [0.45, 0.80]
    bar_length_fraction: float  # bar length / front width, [0.25, 0.65]
    bar_radius: float  # bar half thickness, [0.005, 0.009]
    bar_standoff: float  # bar axis distance from the front face, [0.020, 0.040]
    bar_square: int  # 1: square bar, 0: round
    knob_radius: float  # knob cap radius, [0.012, 0.025]
    knob_length: float  # knob protrusion, [0.020, 0.035]
    knob_taper: float  # knob cap front radius / back radius, [0.7, 1.0]
    two_knobs: int  # 1: two knobs per wide (> 0.5 m) front, else one
    recess_width_fraction: float  # grip pocket width / front width, [0.25, 0.50]
    recess_height: float  # grip pocket height, [0.020, 0.040]
    recess_depth_fraction: float  # grip pocket depth / front thickness, [0.35, 0.60]
    body_color: str  # key of COLORS
    drawer_color: str  # key of COLORS (same as body_color with p = 0.5)


def sample_params(rng: np.random.Generator) -> DrawerCabinetParams:
    """Draw one cabinet's parameters (all randomness from ``rng``, in a fixed order)."""

    def u(low: float, high: float) -> float:
        return float(rng.uniform(low, high))

    def pick(options):
        return options[int(rng.integers(len(options)))]

    v: dict = {}
    v["width"], v["height"], v["depth"] = u(0.40, 0.90), u(0.50, 1.10), u(0.35, 0.60)
    t = v["panel_thickness"] = u(0.012, 0.025)
    v["back_thickness"] = u(0.006, 0.015)
    v["edge_radius"] = 0.0 if rng.random() < 0.4 else u(0.002, 0.8 * t)
    v["top_style"] = pick(("flush", "slab"))
    slab = v["top_style"] == "slab"
    v["top_thickness"] = u(0.018, 0.040) if slab else 0.0
    v["top_overhang_side"] = u(0.003, 0.03) if slab else 0.0
    v["top_overhang_front"] = u(0.003, 0.03) if slab else 0.0
    v["top_edge_radius"] = u(0.0, 0.45 * v["top_thickness"]) if slab else 0.0
    v["base_style"] = pick(BASE_STYLES)
    low, high = {"none": (0.0, 0.0), "plinth": (0.04, 0.10), "feet": (0.015, 0.05),
                 "legs": (0.10, 0.25)}[v["base_style"]]
    v["base_height"] = u(low, min(high, 0.25 * v["height"])) if high > 0 else 0.0
    v["plinth_setback"] = u(0.004, 0.06)
    v["foot_radius"] = u(0.012, 0.03)
    v["foot_square"] = int(rng.random() < 0.4)
    v["leg_taper"] = u(0.5, 1.0)
    v["foot_inset"] = u(0.005, 0.04)
    interior = v["height"] - v["base_height"] - v["top_thickness"] - 2 * t
    v["niche"] = int(interior > 0.6 and rng.random() < 0.4)
    v["niche_fraction"] = u(0.25, 0.45)
    niche_h = v["niche_fraction"] * (interior - 2 * t) + t if v["niche"] else 0.0
    zone = interior - t - niche_h
    # Both openings at least MIN_OPENING tall (the height range guarantees a zone of >= 0.26 m).
    low = max(0.35, MIN_OPENING / zone)
    v["top_drawer_fraction"] = u(low, max(low, min(0.60, 1.0 - MIN_OPENING / zone)))
    v["front_style"] = pick(FRONT_STYLES)
    v["front_thickness"] = u(0.015, 0.025)
    v["front_gap"] = u(0.002, 0.005)
    v["front_overlay"] = u(0.4, 0.95)
    v["front_radius"] = 0.0 if rng.random() < 0.4 else u(0.002, 0.45 * v["front_thickness"])
    v["drawer_wall"], v["drawer_bottom"] = u(0.008, 0.015), u(0.006, 0.012)
    v["drawer_side_gap"], v["drawer_top_gap"] = u(0.004, 0.014), u(0.010, 0.030)
    v["drawer_back_gap"] = u(0.010, 0.040)
    v["slide_fraction"] = u(0.60, 0.85)
    v["handle_style"] = pick(HANDLE_STYLES)
    v["handle_height_fraction"] = u(0.45, 0.80)
    v["bar_length_fraction"], v["bar_radius"] = u(0.25, 0.65), u(0.005, 0.009)
    v["bar_standoff"], v["bar_square"] = u(0.020, 0.040), int(rng.random() < 0.4)
    v["knob_radius"], v["knob_length"], v["knob_taper"] = u(0.012, 0.025), u(0.020, 0.035), u(0.7, 1.0)
    v["two_knobs"] = int(rng.random() < 0.5)
    v["recess_width_fraction"], v["recess_height"] = u(0.25, 0.50), u(0.020, 0.040)
    v["recess_depth_fraction"] = u(0.35, 0.60)
    names = tuple(COLORS)
    v["body_color"] = pick(names)
    v["drawer_color"] = v["body_color"] if rng.random() < 0.5 else pick(names)
    return DrawerCabinetParams(**v)


@dataclass(frozen=True)
class _Opening:
    """A compartment of the carcass: y range (metres) and what fills it."""

    y0: float
    y1: float
    kind: str  # "niche", "bottom_drawer" or "top_drawer"


def _openings(p: DrawerCabinetParams) -> list[_Opening]:
    """Compartments from the bottom up, separated by dividers of panel thickness."""
    t = p.panel_thickness
    y = p.base_height + t
    interior = p.height - p.base_height - p.top_thickness - 2 * t
    openings = []
    if p.niche:
        niche_h = p.niche_fraction * (interior - 2 * t)
        openings.append(_Opening(y, y + niche_h, "niche"))
        y += niche_h + t
    zone = p.height - p.top_thickness - t - y - t
    bottom_h = (1.0 - p.top_drawer_fraction) * zone
    openings.append(_Opening(y, y + bottom_h, "bottom_drawer"))
    y += bottom_h + t
    openings.append(_Opening(y, p.height - p.top_thickness - t, "top_drawer"))
    return openings


def _body(p: DrawerCabinetParams, openings: list[_Opening]):
    w, d, t = p.width, p.depth, p.panel_thickness
    y0, y1 = p.base_height, p.height - p.top_thickness
    carcass = box((w, y1 - y0, d), (0, (y0 + y1) / 2, 0), p.edge_radius)
    back = -d / 2 + p.back_thickness
    front = d / 2 + CUT_MARGIN
    cavities = [box((w - 2 * t, o.y1 - o.y0, front - back), (0, (o.y0 + o.y1) / 2, (front + back) / 2))
                for o in openings]
    pieces = [difference(carcass, *cavities)]
    if p.top_style == "slab":
        sw = w + 2 * p.top_overhang_side
        z0, z1 = -d / 2 + SETBACK, d / 2 + p.top_overhang_front
        h = p.top_thickness + OVERLAP
        pieces.append(box((sw, h, z1 - z0), (0, p.height - h / 2, (z0 + z1) / 2), p.top_edge_radius))
    pieces += _base(p)
    return union(*pieces)


def _base(p: DrawerCabinetParams) -> list:
    """Plinth, feet or legs under the carcass (each overlapping it by OVERLAP)."""
    if p.base_style == "none":
        return []
    w, d, h = p.width, p.depth, p.base_height + OVERLAP
    if p.base_style == "plinth":
        side = SETBACK + min(p.plinth_setback, 0.02)
        z0, z1 = -d / 2 + side, d / 2 - p.plinth_setback
        return [box((w - 2 * side, h, z1 - z0), (0, h / 2, (z0 + z1) / 2))]
    r = p.foot_radius
    # Keep feet off the rounded carcass edges so their tops sit fully on the bottom.
    inset = max(p.foot_inset, p.edge_radius) + r
    xs, zs = w / 2 - inset, d / 2 - inset
    pieces = []
    for sx in (-1, 1):
        for sz in (-1, 1):
            center = (sx * xs, h / 2, sz * zs)
            bottom = r * p.leg_taper if p.base_style == "legs" else r
            if p.foot_square:
                # A square leg tapers by hulling its top and bottom squares.
                top = box((2 * r, OVERLAP, 2 * r), (center[0], h - OVERLAP / 2, center[2]))
                foot = box((2 * bottom, OVERLAP, 2 * bottom), (center[0], OVERLAP / 2, center[2]))
                pieces.append(Manifold.batch_hull([top, foot]))
            else:
                pieces.append(cylinder(r, h, center, axis="y", radius_end=bottom))
    return pieces


def _front_rect(p: DrawerCabinetParams, opening: _Opening, openings: list[_Opening]):
    """(x half width, y0, y1, z back, z face) of a drawer's front panel."""
    w, d, t, g = p.width, p.depth, p.panel_thickness, p.front_gap
    if p.front_style == "inset":
        return w / 2 - t - g, opening.y0 + g, opening.y1 - g, d / 2 - p.front_thickness, d / 2
    cover = p.front_overlay * t
    index = openings.index(opening)
    below_is_drawer = index > 0 and openings[index - 1].kind != "niche"
    y0 = opening.y0 - (t / 2 - g / 2 if below_is_drawer else cover)
    above_is_drawer = index + 1 < len(openings)
    if above_is_drawer:
        y1 = opening.y1 + t / 2 - g / 2
    elif p.top_style == "slab":
        slab_bottom = p.height - p.top_thickness - OVERLAP
        y1 = min(opening.y1 + cover, slab_bottom - g)
    else:
        y1 = opening.y1 + cover
    return w / 2 - t + cover, y0, y1, d / 2 + g, d / 2 + g + p.front_thickness


def _drawer(p: DrawerCabinetParams, opening: _Opening, openings: list[_Opening]):
    """(solid, slide length, joint origin) of the drawer filling ``opening``."""
    t = p.panel_thickness
    half, fy0, fy1, fz0, fz1 = _front_rect(p, opening, openings)
    bx = p.width / 2 - t - p.drawer_side_gap
    by0, by1 = opening.y0 + DRAWER_BOTTOM_GAP, opening.y1 - p.drawer_top_gap
    bz0, bz1 = -p.depth / 2 + p.back_thickness + p.drawer_back_gap, fz0 + OVERLAP
    tray = box((2 * bx, by1 - by0, bz1 - bz0), (0, (by0 + by1) / 2, (bz0 + bz1) / 2))
    wall = p.drawer_wall
    cy0, cy1 = by0 + p.drawer_bottom, by1 + CUT_MARGIN
    cavity = box((2 * (bx - wall), cy1 - cy0, bz1 - bz0 - 2 * wall), (0, (cy0 + cy1) / 2, (bz0 + bz1) / 2))
    front = box((2 * half, fy1 - fy0, fz1 - fz0), (0, (fy0 + fy1) / 2, (fz0 + fz1) / 2), p.front_radius)
    solid = union(difference(tray, cavity), front)
    solid = _handle(p, solid, half, fy0, fy1, fz1)
    depth = bz1 - bz0
    return solid, p.slide_fraction * depth, (0.0, (fy0 + fy1) / 2, fz1)


def _handle(p: DrawerCabinetParams, drawer, half: float, fy0: float, fy1: float, face: float):
    """Add the handle inside the front's footprint (so drawers never touch anything while sliding)."""
    fh = fy1 - fy0
    if p.handle_style == "recess":
        ph = min(p.recess_height, 0.4 * fh)
        pw = p.recess_width_fraction * 2 * half
        cy = min(fy0 + p.handle_height_fraction * fh, fy1 - ph / 2 - 0.012)
        depth = p.recess_depth_fraction * p.front_thickness
        pocket = rounded_rect_prism(pw, ph, 2 * depth, ph / 2, (0, cy, face))
        return difference(drawer, pocket)
    if p.handle_style == "bar":
        r = p.bar_radius
        cy = float(np.clip(fy0 + p.handle_height_fraction * fh, fy0 + r + 0.01, fy1 - r - 0.01))
        length = min(p.bar_length_fraction * 2 * half, 2 * half - 0.04)
        z = face + p.bar_standoff
        if p.bar_square:
            bar = box((length, 2 * r, 2 * r), (0, cy, z), 0.3 * r)
        else:
            bar = cylinder(r, length, (0, cy, z), axis="x")
        post = 0.4 * length
        posts = [cylinder(0.7 * r, p.bar_standoff + OVERLAP, (sx * post, cy, face + (p.bar_standoff - OVERLAP) / 2))
                 for sx in (-1, 1)]
        return union(drawer, bar, *posts)
    r = min(p.knob_radius, 0.3 * fh)
    cy = float(np.clip(fy0 + p.handle_height_fraction * fh, fy0 + r + 0.01, fy1 - r - 0.01))
    xs = (-half / 2, half / 2) if p.two_knobs and half > 0.25 else (0.0,)
    knobs = []
    stem_len = 0.55 * p.knob_length
    cap_len = p.knob_length - stem_len
    for x in xs:
        # The stem runs into the cap: solids that only touch stay separate bodies.
        knobs.append(cylinder(0.45 * r, stem_len + 2 * OVERLAP, (x, cy, face + stem_len / 2)))
        # A cylinder along z has ``radius`` at its back (-z) end.
        knobs.append(cylinder(r, cap_len, (x, cy, face + stem_len + cap_len / 2), radius_end=p.knob_taper * r))
    return union(drawer, *knobs)


def build_from_params(p: DrawerCabinetParams, name: str) -> AssetSpec:
    """The cabinet described by ``p`` (as made by :func:`sample_params`)."""
    openings = _openings(p)
    body = PartSpec("body", to_trimesh(_body(p, openings)), COLORS[p.body_color])
    parts, joints = [body], []
    for kind in ("top_drawer", "bottom_drawer"):
        opening = next(o for o in openings if o.kind == kind)
        solid, slide, origin = _drawer(p, opening, openings)
        parts.append(PartSpec(kind, to_trimesh(solid), COLORS[p.drawer_color]))
        joints.append(JointSpec(kind, "prismatic", "body", kind, origin, (0.0, 0.0, 1.0), 0.0, slide))
    return AssetSpec(name, "drawer_cabinet", parts, joints, dataclasses.asdict(p))


@register_generator("drawer_cabinet")
def build_drawer_cabinet(rng: np.random.Generator, name: str) -> AssetSpec:
    """A random drawer cabinet (see :func:`sample_params` for what varies).

    A build whose part meshes are not each one watertight body is drawn again from
    the same ``rng`` (deterministic); ``params["build_attempt"]`` counts the redraws.
    """
    for attempt in range(MAX_ATTEMPTS):
        spec = build_from_params(sample_params(rng), name)
        if all(part.mesh.is_watertight and part.mesh.body_count == 1 for part in spec.parts):
            spec.params["build_attempt"] = attempt
            return spec
    raise RuntimeError(f"{name}: no watertight drawer_cabinet in {MAX_ATTEMPTS} draws")
