"""Procedural front-loading washing machines: body, round door, detergent drawer.

Object frame (shared by every generator): +y up, +z front, x to the right,
metres; the machine rests on y = 0 and its body is centred in x and z. At the
zero configuration the door and the drawer are closed; positive values open them.

Parts (manifest order): ``body`` (cabinet with a porthole and a hollow drum, the
control panel strip with dial/buttons/display, a slot for the drawer, hinge
brackets, top, feet), ``door`` (bevelled ring + glass disc or glass bowl + handle +
hinge arm, one solid) on a vertical hinge at its left or right side, and
``detergent_drawer`` (a compartmented open tray with a front plate) sliding out
of the panel along +z.

Why nothing collides (checked by the tests, argued here so the numbers can be
changed safely): the door and drawer occupy disjoint heights, and a part that
only slides along z or turns about a vertical axis never changes height. The door
turns about its hinge line, so any door point at distance rho from the line
stays at rho: the body's hinge brackets lie inside a radius ``hinge_offset`` that
no door point comes within, and every door point except the glass bowl starts
in front of the hinge's back clearance and only moves forward. The bowl sits in
the porthole; while a bowl point is still behind the front face its distance
from the hinge side grows to at most ``sqrt(rho^2 - v_f^2)`` (``v_f``: the face's
offset from the hinge line), so the bowl radius is chosen to keep that inside the
porthole (:func:`_bowl_radius`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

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

#: Draws tried per instance: a rare near-degenerate combination (two faces a float32
#: ulp apart) makes coincident vertices, and the part is no longer watertight once
#: its vertices are merged; such a build is drawn again.
MAX_ATTEMPTS = 8
#: Components of one part overlap by this much so that their union is one connected solid.
OVERLAP = 0.001
#: Cutters poke this far past the faces they open, so no zero-thickness skin is left.
CUT_MARGIN = 0.02
#: Play between the drawer tray and its slot (each side), metres.
SLOT_CLEARANCE = 0.003
#: Gap between an inset drawer plate and the slot edge, metres.
PLATE_GAP = 0.002
#: Radial clearance kept between the swinging glass bowl and the porthole edge, metres.
#: Larger than the 1 mm parts keep apart because both circles are inscribed polygons.
BOWL_CLEARANCE = 0.004
#: Clearance between the door hinge arm and the body brackets (in y) and around the hinge line.
HINGE_CLEARANCE = 0.003
#: Vertical gap between the door's top and the control panel strip, metres.
DOOR_PANEL_GAP = 0.012
#: Segments for the large round features (door, porthole, drum): 0.2 % radius sag.
DOOR_SEGMENTS = 48

COLORS = {
    "white": (0.93, 0.93, 0.92),
    "silver": (0.70, 0.71, 0.73),
    "graphite": (0.25, 0.26, 0.28),
    "black": (0.08, 0.08, 0.09),
    "chrome": (0.80, 0.81, 0.83),
    "dark_grey": (0.35, 0.36, 0.38),
}
BODY_COLORS = ("white", "white", "silver", "graphite", "black")
DOOR_COLORS = ("chrome", "white", "dark_grey", "black", "silver")

PANEL_STYLES = ("flush", "raised", "recessed")
GLASS_STYLES = ("flat", "bowl")
HANDLE_STYLES = ("bump", "bar")
PLATE_STYLES = ("overlay", "inset")
GRIP_STYLES = ("recess", "lip")
SIDES = ("left", "right")


@dataclass(frozen=True)
class WashingMachineParams:
    """Every sampled parameter of one machine; lengths in metres, angles in radians.

    Ranges are those :func:`sample_params` draws from ("<=" bounds keep parts apart). Style-specific fields are sampled for
    every instance and only used by their style.
    """

    width: float  # body x extent, [0.56, 0.64]
    height: float  # total y extent (feet and top included), [0.82, 0.90]
    depth: float  # body z extent, [0.48, 0.66]
    body_radius: float  # body edge rounding, 0 (p = 0.35) or [0.004, 0.03]
    foot_height: float  # 0 (no feet, p = 0.3) or [0.01, 0.03]
    foot_radius: float  # [0.015, 0.025]
    top_style: str  # "flush" (the body's own top) or "slab" (a separate worktop)
    top_thickness: float  # slab thickness [0.015, 0.03]; 0 for "flush"
    top_overhang: float  # slab overhang front/sides [0.002, 0.015]; 0 for "flush"
    kick_height: float  # recessed kick strip at the bottom front, 0 (p = 0.5) or [0.03, 0.07]
    kick_depth: float  # its depth, [0.005, 0.02]
    panel_height: float  # control strip height, [0.10, 0.16]
    panel_style: str  # one of PANEL_STYLES
    panel_offset: float  # raised/recessed amount, [0.004, 0.015]
    drawer_side: str  # "left" or "right" end of the panel
    drawer_margin: float  # panel edge to drawer slot, [0.015, 0.05]
    drawer_width: float  # tray x extent, [0.15, 0.24]
    drawer_height: float  # tray y extent, [0.05, panel_height - 0.035]
    drawer_depth: float  # tray z extent, [0.25, min(0.40, depth - 0.16)]
    drawer_wall: float  # tray wall thickness, [0.003, 0.006]
    drawer_compartments: int  # 1, 2 or 3 (split along x)
    plate_style: str  # one of PLATE_STYLES
    plate_thickness: float  # drawer front plate, [0.008, 0.015]
    plate_overlay: float  # overlay plate margin beyond the slot, [0.004, <= 0.012]
    plate_gap: float  # overlay plate to panel face, [0.002, 0.004]
    grip_style: str  # one of GRIP_STYLES
    slide_fraction: float  # slide length / tray depth, [0.60, 0.85]
    dial_radius: float  # [0.022, <= 0.04]
    dial_length: float  # dial protrusion, [0.012, 0.025]
    dial_taper: float  # dial front radius / back radius, [0.85, 1.0]
    dial_at_end: int  # 1: dial at the far end of the panel, 0: dial between drawer and buttons
    button_count: int  # [0, 5] (fewer if they do not fit)
    button_size: float  # [0.008, 0.014]
    button_round: int  # 1: round buttons, 0: square
    display: int  # 1: a small display window, 0: none
    display_width: float  # [0.05, 0.10]
    hinge_side: str  # "left" or "right" side of the door
    hinge_offset: float  # door ring edge to hinge line, [clearance bound, +0.02]
    hinge_radius: float  # knuckle radius, [0.006, 0.01]
    hinge_arm_height: float  # door hinge arm y extent, [0.04, 0.08]
    bracket_height: float  # each body bracket's y extent, [0.02, 0.04]
    door_radius: float  # [0.17, <= 0.25]
    door_center_x: float  # within the body so hinge and handle fit
    door_bottom_space: float  # body bottom to door bottom, [max(0.05, kick_height + 0.01), <= 0.16]
    door_thickness: float  # ring z extent, [0.03, 0.06]
    door_gap: float  # body face to door back, [0.003, 0.008]
    ring_width: float  # ring band, [0.03, min(0.07, 0.3 * door_radius)]
    ring_bevel: float  # front face inset of the ring's outer edge, [0, 0.4 * ring_width]
    porthole_cover: float  # ring band fraction covering the porthole edge, [0.25, 0.7]
    glass_style: str  # one of GLASS_STYLES
    glass_thickness: float  # flat glass disc, [0.006, 0.012]
    glass_recess: float  # glass front behind the ring front, [0.003, <= door_thickness - glass - 0.003]
    bowl_depth: float  # glass bowl depth behind the door, [0.02, 0.07]
    bowl_taper: float  # bowl back radius / front radius, [0.6, 0.85]
    handle_style: str  # one of HANDLE_STYLES
    handle_length: float  # handle y extent, [0.06, 0.14]
    handle_reach: float  # handle extent beyond the ring, [0, 0.015] bump, [0.02, 0.03] bar
    handle_protrusion: float  # bump/bar extent in front of the ring, [0.012, 0.028]
    front_wall: float  # body front wall at the porthole, [0.015, 0.04]
    drum_radius_fraction: float  # drum radius between porthole and the largest that fits, [0, 1]
    drum_depth_fraction: float  # drum depth / available depth, [0.55, 0.85]
    lifters: int  # 3 drum lifters (ribs) or 0
    lifter_phase: float  # lifter angle offset, [0, 2 pi / 3)
    door_limit: float  # door joint upper limit, [1.95, 2.10]
    body_color: str  # key of COLORS
    door_color: str  # key of COLORS
    drawer_color: str  # key of COLORS


def sample_params(rng: np.random.Generator) -> WashingMachineParams:
    """Draw one machine's parameters (all randomness from ``rng``, in a fixed order)."""

    def u(low: float, high: float) -> float:
        return float(rng.uniform(low, max(low, high)))

    def pick(options):
        return options[int(rng.integers(len(options)))]

    v: dict = {}
    w = v["width"] = u(0.56, 0.64)
    h = v["height"] = u(0.82, 0.90)
    d = v["depth"] = u(0.48, 0.66)
    v["body_radius"] = 0.0 if rng.random() < 0.35 else u(0.004, 0.03)
    v["foot_height"] = 0.0 if rng.random() < 0.3 else u(0.01, 0.03)
    v["foot_radius"] = u(0.015, 0.025)
    v["top_style"] = pick(("flush", "slab"))
    slab = v["top_style"] == "slab"
    v["top_thickness"] = u(0.015, 0.03) if slab else 0.0
    v["top_overhang"] = u(0.002, 0.015) if slab else 0.0
    v["kick_height"] = 0.0 if rng.random() < 0.5 else u(0.03, 0.07)
    v["kick_depth"] = u(0.005, 0.02)
    ph = v["panel_height"] = u(0.10, 0.16)
    v["panel_style"] = pick(PANEL_STYLES)
    v["panel_offset"] = u(0.004, 0.015)
    v["drawer_side"] = pick(SIDES)
    v["drawer_margin"] = u(0.015, 0.05)
    v["drawer_width"] = u(0.15, 0.24)
    v["drawer_height"] = u(0.05, ph - 0.035)
    v["drawer_depth"] = u(0.25, min(0.40, d - 0.16))
    v["drawer_wall"] = u(0.003, 0.006)
    v["drawer_compartments"] = int(rng.integers(1, 4))
    v["plate_style"] = pick(PLATE_STYLES)
    v["plate_thickness"] = u(0.008, 0.015)
    slot_h = v["drawer_height"] + 2 * SLOT_CLEARANCE
    v["plate_overlay"] = u(0.004, min(0.012, (ph - slot_h) / 2 - 0.004))
    v["plate_gap"] = u(0.002, 0.004)
    v["grip_style"] = pick(GRIP_STYLES)
    v["slide_fraction"] = u(0.60, 0.85)
    v["dial_radius"] = u(0.022, min(0.04, ph / 2 - 0.012))
    v["dial_length"] = u(0.012, 0.025)
    v["dial_taper"] = u(0.85, 1.0)
    v["dial_at_end"] = int(rng.random() < 0.6)
    v["button_count"] = int(rng.integers(0, 6))
    v["button_size"] = u(0.008, 0.014)
    v["button_round"] = int(rng.random() < 0.5)
    v["display"] = int(rng.random() < 0.5)
    v["display_width"] = u(0.05, 0.10)
    v["hinge_side"] = pick(SIDES)
    rk = v["hinge_radius"] = u(0.006, 0.01)
    v["hinge_arm_height"] = u(0.04, 0.08)
    v["bracket_height"] = u(0.02, 0.04)
    tz = v["door_thickness"] = u(0.03, 0.06)
    v["door_gap"] = u(0.003, 0.008)
    # The brackets reach from the body face to the hinge line; no door point may come that close.
    reach = math.hypot(rk, v["door_gap"] + tz / 2 + OVERLAP) + HINGE_CLEARANCE
    v["hinge_offset"] = u(reach, reach + 0.02)
    v["handle_style"] = pick(HANDLE_STYLES)
    v["handle_length"] = u(0.06, 0.14)
    v["handle_reach"] = u(0.0, 0.015) if v["handle_style"] == "bump" else u(0.02, 0.03)
    v["handle_protrusion"] = u(0.012, 0.028)
    edge = _edge(v["body_radius"])
    hinge_room = edge + rk + v["hinge_offset"]
    far_room = 0.005 + v["handle_reach"]
    body_top = h - v["top_thickness"]
    panel_bottom = body_top - edge - ph
    bottom = max(0.05, v["kick_height"] + 0.01)
    r_max = min(0.25, (w - hinge_room - far_room) / 2,
                (panel_bottom - DOOR_PANEL_GAP - v["foot_height"] - bottom) / 2)
    r = v["door_radius"] = u(0.17, r_max)
    # Door centre: hinge side (s = -1 left) keeps hinge_room, the far side far_room.
    s = -1.0 if v["hinge_side"] == "left" else 1.0
    lo, hi = sorted((s * (w / 2 - hinge_room - r), -s * (w / 2 - far_room - r)))
    v["door_center_x"] = u(lo, hi)
    v["door_bottom_space"] = u(bottom, min(0.16, panel_bottom - DOOR_PANEL_GAP - v["foot_height"] - 2 * r))
    v["ring_width"] = u(0.03, min(0.07, 0.3 * r))
    v["ring_bevel"] = u(0.0, 0.4 * v["ring_width"])
    v["porthole_cover"] = u(0.25, 0.7)
    v["glass_style"] = pick(GLASS_STYLES)
    v["glass_thickness"] = u(0.006, 0.012)
    v["glass_recess"] = u(0.003, tz - v["glass_thickness"] - 0.003)
    v["bowl_depth"] = u(0.02, 0.07)
    v["bowl_taper"] = u(0.6, 0.85)
    v["front_wall"] = u(0.015, 0.04)
    v["drum_radius_fraction"] = u(0.0, 1.0)
    v["drum_depth_fraction"] = u(0.55, 0.85)
    v["lifters"] = 3 if rng.random() < 0.6 else 0
    v["lifter_phase"] = u(0.0, 2 * math.pi / 3)
    v["door_limit"] = u(1.95, 2.10)
    v["body_color"] = pick(BODY_COLORS)
    v["door_color"] = pick(DOOR_COLORS)
    v["drawer_color"] = v["body_color"] if rng.random() < 0.7 else "white"
    return WashingMachineParams(**v)


def _edge(body_radius: float) -> float:
    """Inset from the body's side edges that keeps features on the flat front face.

    Kept clear of where the edge rounding starts: a feature edge on that line would
    give coincident vertices, which break watertightness once vertices are merged.
    """
    return body_radius + 0.006


@dataclass(frozen=True)
class _Layout:
    """Derived positions shared by the parts (metres, object frame)."""

    body_y0: float  # body bottom (on the feet)
    body_top: float  # body top (below the slab)
    front: float  # body front face z
    panel_y0: float
    panel_y1: float
    panel_face: float  # z of the control panel face
    slot: tuple[float, float, float, float]  # x0, x1, y0, y1 of the drawer slot
    door_center: tuple[float, float]  # x, y
    hinge_sign: float  # -1: hinge on the door's left, +1: right
    hinge_x: float
    hinge_z: float
    porthole_radius: float


def _layout(p: WashingMachineParams) -> _Layout:
    edge = _edge(p.body_radius)
    body_top = p.height - p.top_thickness
    panel_y1 = body_top - edge
    panel_y0 = panel_y1 - p.panel_height
    front = p.depth / 2
    face = {"flush": front, "raised": front + p.panel_offset, "recessed": front - p.panel_offset}[p.panel_style]
    slot_w = p.drawer_width + 2 * SLOT_CLEARANCE
    slot_h = p.drawer_height + 2 * SLOT_CLEARANCE
    x_in = p.width / 2 - edge - p.drawer_margin
    x0, x1 = (-x_in, -x_in + slot_w) if p.drawer_side == "left" else (x_in - slot_w, x_in)
    cy_panel = (panel_y0 + panel_y1) / 2
    slot = (x0, x1, cy_panel - slot_h / 2, cy_panel + slot_h / 2)
    cx = p.door_center_x
    cy = p.foot_height + p.door_bottom_space + p.door_radius
    s = -1.0 if p.hinge_side == "left" else 1.0
    hinge_x = cx + s * (p.door_radius + p.hinge_offset)
    hinge_z = front + p.door_gap + p.door_thickness / 2
    porthole = p.door_radius - p.porthole_cover * p.ring_width
    return _Layout(p.foot_height, body_top, front, panel_y0, panel_y1, face, slot, (cx, cy), s,
                   hinge_x, hinge_z, porthole)


def _bowl_radius(p: WashingMachineParams, lay: _Layout) -> float:
    """Largest glass-bowl radius that swings out of the porthole with BOWL_CLEARANCE to spare.

    In hinge coordinates (u: distance across from the hinge line, v: along z) a bowl
    point at (u, v) behind the face v_f reaches at most u' = sqrt(u^2 + v^2 - v_f^2)
    before it clears the face. Requiring u' < a + r_p - c for the farthest bowl
    point (a: hinge to door centre) is tightest at the door's mid-height.
    """
    a = p.door_radius + p.hinge_offset
    v_face = lay.front - lay.hinge_z
    v_back = -p.door_thickness / 2 - p.bowl_depth
    reach = math.sqrt((a + lay.porthole_radius - BOWL_CLEARANCE) ** 2 - (v_back**2 - v_face**2))
    inner = p.door_radius - p.ring_width
    return min(reach - a, inner - 0.002)


def _body(p: WashingMachineParams, lay: _Layout):
    w, d = p.width, p.depth
    edge = _edge(p.body_radius)
    y0, y1 = lay.body_y0, lay.body_top
    shell = box((w, y1 - y0, d), (0, (y0 + y1) / 2, 0), p.body_radius)
    cx, cy = lay.door_center
    rp = lay.porthole_radius
    fw = p.front_wall
    # The drum: as large as fits inside the walls and below the drawer slot.
    rd_max = min(w / 2 - 0.02 - abs(cx), cy - y0 - p.kick_height - 0.015, lay.slot[2] - 0.015 - cy)
    # At least 5 mm wider than the porthole: equal radii would make coincident cutter faces.
    rd = rp + 0.005 + p.drum_radius_fraction * max(0.0, rd_max - rp - 0.005)
    available = d - fw - 0.03
    drum_depth = p.drum_depth_fraction * available
    drum_z1 = lay.front - fw
    drum_z0 = drum_z1 - drum_depth
    cuts = [
        cylinder(rp, fw + 2 * CUT_MARGIN, (cx, cy, lay.front - fw / 2), segments=DOOR_SEGMENTS),
        cylinder(rd, drum_depth + OVERLAP, (cx, cy, (drum_z0 + drum_z1 + OVERLAP) / 2), segments=DOOR_SEGMENTS),
    ]
    band = (lay.panel_y0 + lay.panel_y1) / 2
    if p.panel_style == "recessed":
        cuts.append(box((w - 2 * edge, p.panel_height, 2 * p.panel_offset), (0, band, lay.front)))
    elif p.panel_style == "flush":
        cuts.append(box((w + CUT_MARGIN, 0.003, 0.004), (0, lay.panel_y0, lay.front)))
    if p.kick_height > 0:
        ky = y0 + p.kick_height / 2
        cuts.append(box((w - 2 * edge, p.kick_height + OVERLAP, 2 * p.kick_depth), (0, ky - OVERLAP / 2, lay.front)))
    x0, x1, sy0, sy1 = lay.slot
    slot_back = _drawer_z(p, lay)[0] - 0.01
    cuts.append(box((x1 - x0, sy1 - sy0, lay.panel_face + CUT_MARGIN - slot_back),
                    ((x0 + x1) / 2, (sy0 + sy1) / 2, (lay.panel_face + CUT_MARGIN + slot_back) / 2)))
    pieces = []
    if p.panel_style == "raised":
        depth = p.panel_offset + OVERLAP
        pieces.append(box((w - 2 * edge, p.panel_height, depth),
                          (0, band, lay.front + p.panel_offset - depth / 2), 0.002))
    solid = difference(union(shell, *pieces), *cuts)
    extras = _controls(p, lay) + _brackets(p, lay) + _lifters(p, lay, rd, drum_z0, drum_z1 - 0.01 - p.bowl_depth)
    if p.top_style == "slab":
        sw = w + 2 * p.top_overhang
        z0, z1 = -d / 2 + 0.002, d / 2 + p.top_overhang  # just short of the back: no coplanar faces
        th = p.top_thickness + OVERLAP
        extras.append(box((sw, th, z1 - z0), (0, p.height - th / 2, (z0 + z1) / 2), 0.3 * p.top_thickness))
    if p.foot_height > 0:
        fr, fh = p.foot_radius, p.foot_height + OVERLAP
        inset = max(p.body_radius, 0.01) + fr + 0.01
        extras += [cylinder(fr, fh, (sx * (w / 2 - inset), fh / 2, sz * (d / 2 - inset)), axis="y",
                            radius_end=0.8 * fr)
                   for sx in (-1, 1) for sz in (-1, 1)]
    return union(solid, *extras)


def _lifters(p: WashingMachineParams, lay: _Layout, rd: float, z0: float, z1: float) -> list:
    """Ribs on the drum wall, behind the deepest point the glass bowl ever reaches."""
    if not p.lifters or z1 - z0 < 0.05:
        return []
    cx, cy = lay.door_center
    rib = 0.15 * rd
    pieces = []
    for k in range(p.lifters):
        angle = p.lifter_phase + 2 * math.pi * k / p.lifters
        length = z1 - z0 + OVERLAP
        rib_box = box((0.025, rib + 0.005, length), (0, rd - rib / 2 + 0.0025, z1 - length / 2), 0.004)
        degrees = math.degrees(angle)
        pieces.append(rib_box.rotate((0.0, 0.0, degrees)).translate((cx, cy, 0.0)))
    return pieces


def _brackets(p: WashingMachineParams, lay: _Layout) -> list:
    """Body hinge brackets above and below the door's hinge arm, within ``hinge_offset`` of the line."""
    rk = p.hinge_radius
    cy = lay.door_center[1]
    half = p.hinge_arm_height / 2 + HINGE_CLEARANCE + 0.05 * p.bracket_height
    depth = lay.hinge_z - lay.front + OVERLAP
    pieces = []
    for sign in (-1, 1):
        yc = cy + sign * (half + p.bracket_height / 2)
        # Narrower than the knuckle so the box's faces never touch the cylinder's vertices.
        pieces.append(box((1.8 * rk, p.bracket_height, depth), (lay.hinge_x, yc, lay.hinge_z - depth / 2)))
        pieces.append(cylinder(rk, 1.1 * p.bracket_height, (lay.hinge_x, yc, lay.hinge_z), axis="y"))
    return pieces


def _controls(p: WashingMachineParams, lay: _Layout) -> list:
    """Dial, buttons and display on the panel face, beside the drawer plate (never in front of it)."""
    edge = _edge(p.body_radius)
    x0, x1 = _plate_rect(p, lay)[:2]
    if p.drawer_side == "left":
        lo, hi, direction = x1 + 0.02, p.width / 2 - edge - 0.015, 1.0
    else:
        lo, hi, direction = -p.width / 2 + edge + 0.015, x0 - 0.02, -1.0
    gap = 0.015
    dial_w = 2 * p.dial_radius
    display_w = p.display_width if p.display else 0.0
    count = p.button_count
    while count > 0 and dial_w + display_w + count * (p.button_size + gap) + 3 * gap > hi - lo:
        count -= 1
    if display_w and dial_w + display_w + count * (p.button_size + gap) + 3 * gap > hi - lo:
        display_w = 0.0
    items = ([("display", display_w)] if display_w else []) + [("button", p.button_size)] * count
    items = items + [("dial", dial_w)] if p.dial_at_end else [("dial", dial_w)] + items
    # Spread the items over the region with equal gaps, starting from the drawer side.
    spare = (hi - lo) - sum(width for _, width in items)
    step = max(spare, 0.0) / (len(items) + 1)
    start = lo if direction > 0 else hi
    y = (lay.panel_y0 + lay.panel_y1) / 2
    face = lay.panel_face
    pieces, cursor = [], step
    for kind, width in items:
        x = start + direction * (cursor + width / 2)
        cursor += width + step
        if kind == "dial":
            length = p.dial_length + OVERLAP
            z = face + p.dial_length / 2 - OVERLAP / 2
            pieces.append(cylinder(p.dial_radius, length, (x, y, z), radius_end=p.dial_taper * p.dial_radius))
            pieces.append(box((0.004, 0.8 * p.dial_radius, 0.006), (x, y + 0.35 * p.dial_radius, face + p.dial_length)))
        elif kind == "button":
            size, z = p.button_size, face + 0.0025
            if p.button_round:
                pieces.append(cylinder(size / 2, 0.006, (x, y, z)))
            else:
                pieces.append(box((size, size, 0.006), (x, y, z), 0.0015))
        else:
            pieces.append(box((width, 0.5 * p.panel_height, 0.004), (x, y, face + 0.001), 0.001))
    return pieces


def _drawer_z(p: WashingMachineParams, lay: _Layout) -> tuple[float, float, float, float]:
    """(tray back, tray front, plate back, plate front) z of the closed drawer."""
    if p.plate_style == "overlay":
        plate0 = lay.panel_face + p.plate_gap
        plate1 = plate0 + p.plate_thickness
    else:
        plate1 = lay.panel_face
        plate0 = plate1 - p.plate_thickness
    front = plate0 + OVERLAP
    return front - p.drawer_depth, front, plate0, plate1


def _plate_rect(p: WashingMachineParams, lay: _Layout) -> tuple[float, float, float, float]:
    x0, x1, y0, y1 = lay.slot
    m = p.plate_overlay if p.plate_style == "overlay" else -PLATE_GAP
    return x0 - m, x1 + m, y0 - m, y1 + m


def _drawer(p: WashingMachineParams, lay: _Layout):
    x0, x1, y0, y1 = lay.slot
    tz0, tz1, pz0, pz1 = _drawer_z(p, lay)
    c = SLOT_CLEARANCE
    tray = box((x1 - x0 - 2 * c, y1 - y0 - 2 * c, tz1 - tz0), ((x0 + x1) / 2, (y0 + y1) / 2, (tz0 + tz1) / 2))
    wall = p.drawer_wall
    n = p.drawer_compartments
    inner_w = (x1 - x0 - 2 * c - (n + 1) * wall) / n
    cavities = []
    for k in range(n):
        cx = x0 + c + wall + inner_w / 2 + k * (inner_w + wall)
        cy0 = y0 + c + wall
        cavities.append(box((inner_w, y1 - cy0 + CUT_MARGIN, tz1 - tz0 - 2 * wall),
                            (cx, (cy0 + y1 + CUT_MARGIN) / 2, (tz0 + tz1) / 2)))
    px0, px1, py0, py1 = _plate_rect(p, lay)
    plate = box((px1 - px0, py1 - py0, pz1 - pz0), ((px0 + px1) / 2, (py0 + py1) / 2, (pz0 + pz1) / 2), 0.002)
    solid = union(difference(tray, *cavities), plate)
    pw, ph = px1 - px0, py1 - py0
    mx = (px0 + px1) / 2
    if p.grip_style == "recess" and p.plate_thickness >= 0.009:
        pocket = rounded_rect_prism(0.5 * pw, 0.4 * ph, p.plate_thickness, 0.1 * ph, (mx, (py0 + py1) / 2, pz1))
        solid = difference(solid, pocket)
    else:
        lip = box((0.6 * pw, 0.008, 0.012 + OVERLAP), (mx, py0 + 0.006, pz1 + 0.006 - OVERLAP / 2), 0.002)
        solid = union(solid, lip)
    slide = p.slide_fraction * p.drawer_depth
    return solid, slide, (mx, (py0 + py1) / 2, pz1)


def _door(p: WashingMachineParams, lay: _Layout):
    cx, cy = lay.door_center
    s = lay.hinge_sign
    r, rw, tz = p.door_radius, p.ring_width, p.door_thickness
    z0 = lay.front + p.door_gap
    zc = z0 + tz / 2
    inner = r - rw
    # A cylinder along z has ``radius`` at its back end: the bevel narrows the ring's front.
    ring = difference(
        cylinder(r, tz, (cx, cy, zc), radius_end=r - p.ring_bevel, segments=DOOR_SEGMENTS),
        cylinder(inner, tz + CUT_MARGIN, (cx, cy, zc), segments=DOOR_SEGMENTS),
    )
    glass_front = z0 + tz - p.glass_recess
    glass_t = p.glass_thickness
    pieces = [ring, cylinder(inner + OVERLAP, glass_t, (cx, cy, glass_front - glass_t / 2), segments=DOOR_SEGMENTS)]
    if p.glass_style == "bowl":
        # One frustum from inside the glass disc to the bowl's bottom, widest at the front.
        rb = _bowl_radius(p, lay)
        zb0, zb1 = z0 - p.bowl_depth, glass_front - glass_t + OVERLAP
        pieces.append(cylinder(p.bowl_taper * rb, zb1 - zb0, (cx, cy, (zb0 + zb1) / 2), radius_end=rb,
                               segments=DOOR_SEGMENTS))
    # Handle on the far side (away from the hinge), in front of the ring.
    far = cx - s * r
    ring_front = z0 + tz
    length, reach, out = p.handle_length, p.handle_reach, p.handle_protrusion
    if p.handle_style == "bump":
        # From just outside the ring's inner edge to ``reach`` beyond its outer edge.
        inner_end, outer_end = far + s * (rw - 0.004), far - s * reach
        hx = (inner_end + outer_end) / 2
        pieces.append(box((rw - 0.004 + reach, length, out + OVERLAP), (hx, cy, ring_front + out / 2 - OVERLAP / 2),
                          0.006))
    else:
        bar_r = 0.45 * reach
        bar_x = far - s * (reach - bar_r)
        pieces.append(box((2 * bar_r, length, 2 * bar_r), (bar_x, cy, ring_front + out - bar_r), 0.4 * bar_r))
        for sign in (-1, 1):
            # Arms start on the ring's flat front (inside the bevel) and sink 3 mm into it.
            arm_x0, arm_x1 = sorted((far + s * (rw - 0.004), bar_x))
            ay = cy + sign * (length / 2 - bar_r)
            z0_arm, z1_arm = ring_front - 0.003, ring_front + out
            pieces.append(box((arm_x1 - arm_x0, 1.6 * bar_r, z1_arm - z0_arm),
                              ((arm_x0 + arm_x1) / 2, ay, (z0_arm + z1_arm) / 2)))
    # Hinge arm from the ring to the knuckle on the hinge line.
    rk = p.hinge_radius
    arm_x0, arm_x1 = sorted((lay.hinge_x, cx + s * (r - rw / 2)))
    pieces.append(box((arm_x1 - arm_x0, 0.9 * p.hinge_arm_height, 1.8 * rk), ((arm_x0 + arm_x1) / 2, cy, lay.hinge_z)))
    pieces.append(cylinder(rk, p.hinge_arm_height, (lay.hinge_x, cy, lay.hinge_z), axis="y"))
    return union(*pieces)


def build_from_params(p: WashingMachineParams, name: str) -> AssetSpec:
    """The machine described by ``p`` (as made by :func:`sample_params`)."""
    lay = _layout(p)
    body = PartSpec("body", to_trimesh(_body(p, lay)), COLORS[p.body_color])
    door = PartSpec("door", to_trimesh(_door(p, lay)), COLORS[p.door_color])
    drawer_solid, slide, drawer_origin = _drawer(p, lay)
    drawer = PartSpec("detergent_drawer", to_trimesh(drawer_solid), COLORS[p.drawer_color])
    # Positive rotation swings the far side of the door towards +z (right-hand rule about the axis).
    axis = (0.0, -1.0, 0.0) if p.hinge_side == "left" else (0.0, 1.0, 0.0)
    joints = [
        JointSpec("door", "revolute", "body", "door", (lay.hinge_x, lay.door_center[1], lay.hinge_z), axis,
                  0.0, p.door_limit),
        JointSpec("detergent_drawer", "prismatic", "body", "detergent_drawer", drawer_origin, (0.0, 0.0, 1.0),
                  0.0, slide),
    ]
    return AssetSpec(name, "washing_machine", [body, door, drawer], joints, dataclasses.asdict(p))


@register_generator("washing_machine")
def build_washing_machine(rng: np.random.Generator, name: str) -> AssetSpec:
    """A random front-loading washing machine (see :func:`sample_params` for what varies).

    A build whose part meshes are not each one watertight body is drawn again from
    the same ``rng`` (deterministic); ``params["build_attempt"]`` counts the redraws.
    """
    for attempt in range(MAX_ATTEMPTS):
        spec = build_from_params(sample_params(rng), name)
        if all(part.mesh.is_watertight and part.mesh.body_count == 1 for part in spec.parts):
            spec.params["build_attempt"] = attempt
            return spec
    raise RuntimeError(f"{name}: no watertight washing_machine in {MAX_ATTEMPTS} draws")
