"""Procedural laptops: a base with a keyboard and a lid with a screen on one hinge.

Object frame (see ``manifests/categories/laptop.toml``): +y up, +z towards the
user, x to the right, metres, resting on y = 0. At the zero configuration the lid
lies closed on the base; a positive ``lid`` value opens it about the back edge.

The hinge axis runs through the middle of the lid's thickness at the back edge,
and the lid's back end is a half cylinder about that axis, so for any opening
angle in [0, pi] the lid stays above the plane LID_GAP over the base top. An
optional hinge barrel (part of the lid) turns in a groove cut into the base.
"""

from __future__ import annotations

import numpy as np

from datagen.procedural import register_generator
from datagen.procedural import shapes as S
from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec

#: Gap between the base top and the closed lid, metres: real lids rest on bumpers
#: about a millimetre above the keys.
LID_GAP = 0.0015
#: Radial clearance between a hinge barrel and its groove in the base, metres.
BARREL_CLEARANCE = 0.001
#: Upper lid limit, radians (~172 deg): past the manifest's 160 deg and short of
#: flat (pi), like the hinge stops of most real laptops.
LID_UPPER = 3.0
#: Overlap of fused features into their host solid, metres (keeps unions connected).
EMBED = 0.0003

#: Named finishes: (red, green, blue) in [0, 1].
COLORS = {
    "silver": (0.76, 0.77, 0.79),
    "space_grey": (0.36, 0.37, 0.39),
    "black": (0.10, 0.10, 0.11),
    "white": (0.92, 0.92, 0.90),
    "gold": (0.86, 0.77, 0.64),
    "navy": (0.16, 0.20, 0.32),
}


def _jitter(rng: np.random.Generator, color: tuple[float, float, float]) -> list[float]:
    """``color`` moved by up to 0.03 per channel (no two instances share an exact shade)."""
    return [float(c) for c in np.clip(np.asarray(color) + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)]


def sample_laptop_params(rng: np.random.Generator) -> dict:
    """Every random choice of one laptop (metres, radians, counts, style names)."""
    p: dict = {}
    p["width"] = float(rng.uniform(0.28, 0.42))
    p["depth"] = float(p["width"] * rng.uniform(0.62, 0.74))
    p["base_thickness"] = float(rng.uniform(0.009, 0.024))
    p["lid_thickness"] = float(rng.uniform(0.004, 0.011))
    p["corner_radius"] = 0.0 if rng.random() < 0.15 else float(rng.uniform(0.002, 0.02))
    p["base_edge_radius"] = 0.0 if rng.random() < 0.3 else float(rng.uniform(0.3, 0.45) * p["base_thickness"])
    p["lid_edge_radius"] = 0.0 if rng.random() < 0.3 else float(rng.uniform(0.2, 0.45) * p["lid_thickness"])
    p["lid_inset"] = float(rng.uniform(0.0, 0.003))
    # Keyboard.
    p["key_style"] = str(rng.choice(["chiclet", "pockets"]))
    p["key_columns"] = int(rng.integers(12, 16))
    p["key_rows"] = int(rng.integers(5, 7))
    p["function_row"] = bool(rng.random() < 0.6)
    p["key_gap"] = float(rng.uniform(0.0012, 0.004))
    p["keyboard_width_fraction"] = float(rng.uniform(0.78, 0.92))
    p["keyboard_depth_fraction"] = float(rng.uniform(0.30, 0.42))
    p["keyboard_back_margin"] = float(rng.uniform(0.012, 0.03))
    p["key_recess"] = float(rng.uniform(0.0006, min(0.002, 0.25 * p["base_thickness"])))
    # Trackpad.
    p["trackpad"] = bool(rng.random() < 0.9)
    p["trackpad_width_fraction"] = float(rng.uniform(0.25, 0.48))
    p["trackpad_depth_fraction"] = float(rng.uniform(0.5, 0.78))
    p["trackpad_recess"] = float(rng.uniform(0.0003, 0.0009))
    p["trackpad_corner"] = float(rng.uniform(0.001, 0.008))
    # Screen bezel recess in the lid's inner face.
    p["bezel_side"] = float(rng.uniform(0.004, 0.02))
    p["bezel_top"] = float(rng.uniform(0.005, 0.022))
    p["bezel_bottom"] = float(rng.uniform(0.008, 0.03))
    p["screen_recess"] = float(rng.uniform(0.0003, min(0.0015, 0.3 * p["lid_thickness"])))
    p["screen_corner"] = float(rng.uniform(0.0, 0.004))
    # Hinge, feet, logo.
    p["hinge_style"] = str(rng.choice(["none", "barrel", "twin_barrels"], p=[0.4, 0.3, 0.3]))
    p["barrel_extra_radius"] = float(rng.uniform(0.0008, 0.004))
    p["barrel_length_fraction"] = float(rng.uniform(0.5, 0.85))
    p["twin_barrel_length"] = float(rng.uniform(0.03, 0.06))
    p["twin_barrel_inset"] = float(rng.uniform(0.03, 0.07))
    p["feet_style"] = str(rng.choice(["none", "round", "strips"], p=[0.35, 0.4, 0.25]))
    p["feet_height"] = float(rng.uniform(0.001, 0.003))
    p["foot_radius"] = float(rng.uniform(0.004, 0.009))
    p["logo"] = bool(rng.random() < 0.5)
    p["logo_size"] = float(rng.uniform(0.02, 0.05))
    # Finish.
    names = sorted(COLORS)
    p["base_color"] = str(rng.choice(names))
    p["lid_color"] = p["base_color"] if rng.random() < 0.8 else str(rng.choice(names))
    p["base_rgb"] = _jitter(rng, COLORS[p["base_color"]])
    p["lid_rgb"] = _jitter(rng, COLORS[p["lid_color"]])
    return p


def _keyboard(p: dict, top: float, z_back: float) -> tuple[list, list]:
    """(cutters, keycaps) of the keyboard, object frame; ``top`` is the base top y."""
    width = p["width"] * p["keyboard_width_fraction"]
    depth = p["depth"] * p["keyboard_depth_fraction"]
    rows = p["key_rows"] + (1 if p["function_row"] else 0)
    row_units = [0.6] * int(p["function_row"]) + [1.0] * p["key_rows"]
    pitch_z = depth / sum(row_units)
    cols = p["key_columns"]
    pitch_x = width / cols
    gap = min(p["key_gap"], 0.4 * min(pitch_x, 0.6 * pitch_z))
    recess = p["key_recess"]
    keys = []  # (x0, x1, z0, z1) key outlines, back row first
    z = z_back
    for row in range(rows):
        z1 = z + row_units[row] * pitch_z
        if row == rows - 1:  # front row: a space bar over the middle columns
            spans = [(0, 1), (1, 2), (2, 3), (3, cols - 4), (cols - 4, cols - 3), (cols - 3, cols - 2),
                     (cols - 2, cols - 1), (cols - 1, cols)]
        else:
            spans = [(c, c + 1) for c in range(cols)]
        for c0, c1 in spans:
            x0 = -width / 2 + c0 * pitch_x + gap / 2
            x1 = -width / 2 + c1 * pitch_x - gap / 2
            keys.append((x0, x1, z + gap / 2, z1 - gap / 2))
        z = z1
    cutters, caps = [], []
    if p["key_style"] == "pockets":
        for x0, x1, z0, z1 in keys:
            cutters.append(S.box((x1 - x0, 2 * recess, z1 - z0), ((x0 + x1) / 2, top, (z0 + z1) / 2)))
    else:  # chiclet: one well, keycaps standing in it just below the top surface
        margin = 0.6 * gap + 0.001
        well = S.rounded_rect_prism(width + 2 * margin, depth + 2 * margin, 2 * recess, 0.002,
                                    (0.0, top, z_back + depth / 2), axis="y")
        cutters.append(well)
        cap_top = top - min(0.0004, 0.4 * recess)
        cap_bottom = top - recess - EMBED
        for x0, x1, z0, z1 in keys:
            caps.append(S.box((x1 - x0, cap_top - cap_bottom, z1 - z0),
                              ((x0 + x1) / 2, (cap_top + cap_bottom) / 2, (z0 + z1) / 2)))
    return cutters, caps


@register_generator("laptop")
def build_laptop(rng: np.random.Generator, name: str) -> AssetSpec:
    """One procedural laptop; parts ``base``, ``lid``; joint ``lid`` (+ opens)."""
    p = sample_laptop_params(rng)
    width, depth = p["width"], p["depth"]
    tb, tl = p["base_thickness"], p["lid_thickness"]
    feet = p["feet_height"] if p["feet_style"] != "none" else 0.0
    top = feet + tb
    z_back, z_front = -depth / 2, depth / 2

    # Hinge axis: mid-thickness of the closed lid, at its back edge.
    lid_bottom = top + LID_GAP
    hinge_y, hinge_z = lid_bottom + tl / 2, z_back + tl / 2
    barrel_radius = tl / 2 + p["barrel_extra_radius"]
    # The groove for the barrel must leave at least 40% of the base thickness below it.
    max_barrel = hinge_y - BARREL_CLEARANCE - (feet + 0.4 * tb)
    if p["hinge_style"] != "none" and barrel_radius > max_barrel:
        p["hinge_style"] = "none"
    barrels: list[tuple[float, float]] = []  # (x centre, length)
    if p["hinge_style"] == "barrel":
        barrels = [(0.0, width * p["barrel_length_fraction"])]
    elif p["hinge_style"] == "twin_barrels":
        offset = width / 2 - p["twin_barrel_inset"] - p["twin_barrel_length"] / 2
        barrels = [(-offset, p["twin_barrel_length"]), (offset, p["twin_barrel_length"])]

    # Base: slab, keyboard, trackpad, barrel grooves, feet.
    base = S.rounded_slab(width, depth, tb, p["corner_radius"], p["base_edge_radius"],
                          (0.0, feet + tb / 2, 0.0), axis="y")
    groove_back = hinge_z + (barrel_radius + BARREL_CLEARANCE if barrels else 0.0)
    kb_back = max(z_back + p["keyboard_back_margin"], groove_back + 0.004)
    cutters, caps = _keyboard(p, top, kb_back)
    kb_front = kb_back + depth * p["keyboard_depth_fraction"]
    if p["trackpad"]:
        palm = z_front - kb_front
        pad_w, pad_d = width * p["trackpad_width_fraction"], palm * p["trackpad_depth_fraction"]
        cutters.append(S.rounded_rect_prism(pad_w, pad_d, 2 * p["trackpad_recess"], p["trackpad_corner"],
                                            (0.0, top, kb_front + palm / 2), axis="y"))
    for x, length in barrels:
        cutters.append(S.cylinder(barrel_radius + BARREL_CLEARANCE, length + 2 * BARREL_CLEARANCE,
                                  (x, hinge_y, hinge_z), axis="x"))
    base = S.difference(base, *cutters)
    feet_solids = []
    if p["feet_style"] == "round":
        fx, fz = width / 2 - 0.03, depth / 2 - 0.025
        feet_solids = [
            S.cylinder(p["foot_radius"], feet + EMBED, (sx * fx, (feet + EMBED) / 2, sz * fz), axis="y")
            for sx in (-1, 1) for sz in (-1, 1)
        ]
    elif p["feet_style"] == "strips":
        feet_solids = [S.box((width * 0.7, feet + EMBED, 2 * p["foot_radius"]),
                             (0.0, (feet + EMBED) / 2, sz * (depth / 2 - 0.02)), radius=0.5 * feet)
                       for sz in (-1, 1)]
    base = S.union(base, *caps, *feet_solids)

    # Lid: slab whose back end is a half cylinder about the hinge axis.
    lid_w, lid_d = width - 2 * p["lid_inset"], depth - p["lid_inset"]
    lid_corner = max(p["corner_radius"] - p["lid_inset"], 0.0)
    lid = S.rounded_slab(lid_w, lid_d, tl, lid_corner, p["lid_edge_radius"],
                         (0.0, hinge_y, z_back + lid_d / 2), axis="y")
    keep = S.union(
        S.box((width + 0.1, tl + 0.1, depth), (0.0, hinge_y, hinge_z + depth / 2)),
        S.cylinder(tl / 2, width + 0.1, (0.0, hinge_y, hinge_z), axis="x", segments=2 * S.CIRCLE_SEGMENTS),
    )
    lid = lid ^ keep
    screen_w = lid_w - 2 * p["bezel_side"]
    screen_d = lid_d - p["bezel_top"] - p["bezel_bottom"]
    screen_center = (0.0, lid_bottom, z_back + p["bezel_bottom"] + screen_d / 2)
    lid_cutters = [S.rounded_rect_prism(screen_w, screen_d, 2 * p["screen_recess"], p["screen_corner"],
                                        screen_center, axis="y")]
    if p["logo"]:
        lid_cutters.append(S.ellipse_disc(p["logo_size"], p["logo_size"], 0.0006,
                                          (0.0, lid_bottom + tl, z_back + lid_d / 2), axis="y"))
    lid = S.difference(lid, *lid_cutters)
    lid = S.union(lid, *[S.cylinder(barrel_radius, length, (x, hinge_y, hinge_z), axis="x")
                         for x, length in barrels])

    shift = S.resting_offset(base, lid)
    base, lid = base.translate(tuple(shift)), lid.translate(tuple(shift))
    origin = tuple(float(v) for v in np.array([0.0, hinge_y, hinge_z]) + shift)
    parts = [
        PartSpec("base", S.to_trimesh(base), tuple(p["base_rgb"])),
        PartSpec("lid", S.to_trimesh(lid), tuple(p["lid_rgb"])),
    ]
    joints = [JointSpec("lid", "revolute", "base", "lid", origin, (-1.0, 0.0, 0.0), 0.0, LID_UPPER)]
    return AssetSpec(name, "laptop", parts, joints, p)
