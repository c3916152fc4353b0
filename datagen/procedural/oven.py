"""Procedural ovens: a hollow body with controls and a door hinged at its bottom front edge.

Object frame (see ``manifests/categories/oven.toml``): +y up, +z out of the door,
x to the right, metres, resting on y = 0. At the zero configuration the door is
closed; a positive ``door`` value swings its top edge forwards and down about an
x-parallel axis at the door's bottom back edge.

Two styles: a free-standing ``range`` (cooktop on top, storage plinth below the
door, controls on a front strip or a back guard) and a built-in ``wall`` oven (a
front fascia wider than the box behind it, controls on a strip above the door).
Clearance argument: every door point lies at z >= the hinge (in front of the
body's front face) and never above the closed door's top for angles in
[0, pi/2]; the body has nothing in front of its face below the door top, so the
door cannot touch it. The plinth is tall enough that the open door and its
handle stay above the floor (y >= FLOOR_CLEARANCE).
"""

from __future__ import annotations

import math

import numpy as np

from datagen.procedural import register_generator
from datagen.procedural import shapes as S
from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec

#: Gap between the body's front face and the closed door's back, metres.
DOOR_GAP = 0.002
#: Gap between the closed door's top and the control strip above it, metres.
TOP_GAP = 0.003
#: Lowest height any door point may reach while opening, metres (clears the floor).
FLOOR_CLEARANCE = 0.005
#: Door limit, radians: fully open is horizontal.
DOOR_UPPER = math.pi / 2
#: Overlap of fused features into their host solid, metres (keeps unions connected).
EMBED = 0.002

#: Named finishes: (red, green, blue) in [0, 1].
COLORS = {
    "stainless": (0.72, 0.73, 0.75),
    "black": (0.11, 0.11, 0.12),
    "white": (0.91, 0.91, 0.90),
    "cream": (0.90, 0.86, 0.74),
    "graphite": (0.30, 0.31, 0.33),
    "red": (0.62, 0.12, 0.11),
}


def _jitter(rng: np.random.Generator, color: tuple[float, float, float]) -> list[float]:
    """``color`` moved by up to 0.03 per channel (no two instances share an exact shade)."""
    return [float(c) for c in np.clip(np.asarray(color) + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)]


def sample_oven_params(rng: np.random.Generator) -> dict:
    """Every random choice of one oven (metres, counts, style names).

    Style-specific values (fascia for wall ovens, back guard and burners for ranges)
    are drawn for every oven so that the random stream, and thus every other value,
    does not depend on the style; the builder ignores the ones that do not apply.
    """
    p: dict = {}
    p["style"] = str(rng.choice(["range", "wall"], p=[0.55, 0.45]))
    if p["style"] == "range":
        p["width"] = float(rng.uniform(0.5, 0.9))
        p["height"] = float(rng.uniform(0.85, 0.95))
        p["depth"] = float(rng.uniform(0.55, 0.68))
        p["panel_style"] = str(rng.choice(["front", "backguard"]))
        p["cooktop"] = str(rng.choice(["burners", "glass", "none"], p=[0.5, 0.35, 0.15]))
        p["feet_height"] = 0.0 if rng.random() < 0.5 else float(rng.uniform(0.01, 0.03))
        p["plinth_extra"] = float(rng.uniform(0.0, 0.1))
    else:
        p["width"] = float(rng.uniform(0.55, 0.76))
        p["height"] = float(rng.uniform(0.55, 0.65))
        p["depth"] = float(rng.uniform(0.5, 0.58))
        p["panel_style"] = "front"
        p["cooktop"] = "none"
        p["feet_height"] = 0.0
        p["plinth_extra"] = float(rng.uniform(0.0, 0.03))
    p["fascia_thickness"] = float(rng.uniform(0.015, 0.03))
    p["fascia_overhang"] = float(rng.uniform(0.01, 0.03))
    p["body_edge_radius"] = 0.0 if rng.random() < 0.4 else float(rng.uniform(0.001, 0.012))
    p["side_wall"] = float(rng.uniform(0.03, 0.06))
    p["top_wall"] = float(rng.uniform(0.025, 0.05))
    p["bottom_wall"] = float(rng.uniform(0.025, 0.05))
    p["back_wall"] = float(rng.uniform(0.03, 0.08))
    p["rack_levels"] = int(rng.integers(0, 5))
    p["rail_size"] = float(rng.uniform(0.006, 0.012))
    p["fan_cover"] = bool(rng.random() < 0.5)
    # Controls.
    p["panel_height"] = float(rng.uniform(0.06, min(0.14, 0.2 * p["height"])))
    p["backguard_height"] = float(rng.uniform(0.07, 0.18))
    p["backguard_depth"] = float(rng.uniform(0.04, 0.09))
    p["front_strip"] = float(rng.uniform(0.015, 0.04))
    p["knobs"] = int(rng.integers(2, 7))
    p["knob_radius"] = float(rng.uniform(0.012, 0.024))
    p["knob_length"] = float(rng.uniform(0.015, 0.035))
    p["knob_style"] = str(rng.choice(["cylinder", "tapered", "ridged"]))
    p["display"] = bool(rng.random() < 0.5)
    p["display_width"] = float(rng.uniform(0.08, 0.16))
    p["burner_radius"] = float(rng.uniform(0.035, 0.07))
    p["burner_height"] = float(rng.uniform(0.006, 0.02))
    # Door.
    p["door_thickness"] = float(rng.uniform(0.03, 0.06))
    p["door_side_margin"] = float(rng.uniform(0.0, 0.015))
    p["door_corner"] = 0.0 if rng.random() < 0.4 else float(rng.uniform(0.002, 0.02))
    p["door_edge_radius"] = 0.0 if rng.random() < 0.4 else float(rng.uniform(0.001, 0.008))
    p["window_style"] = str(rng.choice(["recess", "pane", "framed"]))
    p["window_width_fraction"] = float(rng.uniform(0.55, 0.82))
    p["window_height_fraction"] = float(rng.uniform(0.35, 0.62))
    p["window_corner"] = float(rng.uniform(0.0, 0.04))
    p["window_recess"] = float(rng.uniform(0.004, 0.012))
    p["pane_thickness"] = float(rng.uniform(0.004, 0.008))
    p["window_frame_width"] = float(rng.uniform(0.01, 0.03))
    p["window_frame_height"] = float(rng.uniform(0.003, 0.008))
    p["handle_style"] = str(rng.choice(["bar", "flat", "recess"], p=[0.5, 0.3, 0.2]))
    p["handle_length_fraction"] = float(rng.uniform(0.55, 0.9))
    p["handle_radius"] = float(rng.uniform(0.007, 0.013))
    p["handle_standoff"] = float(rng.uniform(0.02, 0.045))
    p["handle_drop"] = float(rng.uniform(0.025, 0.06))
    p["drawer_groove"] = bool(rng.random() < 0.6)
    # Finish.
    names = sorted(COLORS)
    p["body_color"] = str(rng.choice(names))
    dark = ["black", "graphite", "stainless"]
    p["door_color"] = p["body_color"] if rng.random() < 0.6 else str(rng.choice(dark))
    p["body_rgb"] = _jitter(rng, COLORS[p["body_color"]])
    p["door_rgb"] = _jitter(rng, COLORS[p["door_color"]])
    return p


def _door_protrusion(p: dict) -> float:
    """How far the handle or window frame stands out of the door's front face, metres."""
    frame = p["window_frame_height"] if p["window_style"] == "framed" else 0.0
    if p["handle_style"] == "bar":
        return max(frame, p["handle_standoff"] + p["handle_radius"])
    if p["handle_style"] == "flat":
        return max(frame, p["handle_standoff"] + 0.5 * p["handle_radius"])
    return frame


def _knob(p: dict, x: float, y: float, z_face: float) -> list:
    """One knob on a face at ``z_face`` (normal +z), embedded EMBED into it."""
    r, length = p["knob_radius"], p["knob_length"]
    center = (x, y, z_face + (length - EMBED) / 2)
    if p["knob_style"] == "tapered":
        return [S.cylinder(r, length + EMBED, center, axis="z", radius_end=0.75 * r)]
    solids = [S.cylinder(r, length + EMBED, center, axis="z")]
    if p["knob_style"] == "ridged":
        fin = 0.4 * length  # a grip fin across the knob's face
        solids.append(S.box((0.35 * r, 1.8 * r, fin + EMBED), (x, y, z_face + length + (fin - EMBED) / 2)))
    return solids


def _knob_row(p: dict, y: float, z_face: float, half_width: float, max_radius: float) -> list:
    """Knobs spread over [-half_width, half_width], leaving the middle to a display if any.

    Shrinks ``p["knob_radius"]`` (recorded) so that knobs fit the strip and never touch.
    """
    n = p["knobs"]
    if p["display"]:
        inner = p["display_width"] / 2 + 0.02
        spans = [(-half_width, -inner, n // 2), (inner, half_width, n - n // 2)]
    else:
        spans = [(-half_width, half_width, n)]
    pitch = min((x1 - x0) / count for x0, x1, count in spans if count)
    p["knob_radius"] = min(p["knob_radius"], max_radius, 0.4 * pitch)
    solids = []
    for x0, x1, count in spans:
        for i in range(count):
            solids += _knob(p, x0 + (i + 0.5) * (x1 - x0) / count, y, z_face)
    return solids


@register_generator("oven")
def build_oven(rng: np.random.Generator, name: str) -> AssetSpec:
    """One procedural oven; parts ``body``, ``door``; joint ``door`` (+ opens)."""
    p = sample_oven_params(rng)
    width, height, depth = p["width"], p["height"], p["depth"]
    td = p["door_thickness"]
    feet = p["feet_height"]
    z_front, z_back = depth / 2, -depth / 2

    # Vertical layout, bottom to top: feet, plinth, door, control strip.
    hinge_y = max(feet + 0.03, td + _door_protrusion(p) + FLOOR_CLEARANCE) + p["plinth_extra"]
    if p["panel_style"] == "backguard":
        strip = p["front_strip"]
    else:
        strip = p["panel_height"]
    door_top = height - strip - TOP_GAP
    door_h = door_top - hinge_y
    door_w = width - 2 * p["door_side_margin"]

    # Body: outer shell (wall ovens: fascia plus a narrower box behind it).
    edge = p["body_edge_radius"]
    if p["style"] == "wall":
        fascia = p["fascia_thickness"]
        inset = p["fascia_overhang"]
        shell = S.union(
            S.box((width, height, fascia), (0.0, height / 2, z_front - fascia / 2), radius=min(edge, 0.004)),
            S.box((width - 2 * inset, height - 2 * inset, depth - fascia + EMBED),
                  (0.0, height / 2, z_back + (depth - fascia + EMBED) / 2)),
        )
        side = width / 2 - inset - p["side_wall"]
    else:
        shell = S.box((width, height - feet, depth), (0.0, feet + (height - feet) / 2, 0.0), radius=edge)
        side = width / 2 - p["side_wall"]
    cav_y0, cav_y1 = hinge_y + p["bottom_wall"], door_top - p["top_wall"]
    cav_z0 = z_back + p["back_wall"]
    cavity = S.box((2 * side, cav_y1 - cav_y0, z_front + 0.01 - cav_z0),
                   (0.0, (cav_y0 + cav_y1) / 2, (cav_z0 + z_front + 0.01) / 2))
    cutters = [cavity]
    if p["style"] == "range" and p["drawer_groove"]:
        # A drawer outline in the plinth: a 3 mm groove ring.
        margin = 0.02
        dw, dh = width - 2 * margin, hinge_y - feet - 2 * margin
        if dh > 0.03:
            outer = S.box((dw, dh, 0.006), (0.0, feet + margin + dh / 2, z_front))
            inner = S.box((dw - 0.006, dh - 0.006, 0.02), (0.0, feet + margin + dh / 2, z_front))
            cutters.append(outer - inner)
    body = S.difference(shell, *cutters)

    extras = []
    # Inside the cavity: rack rails on both side walls, a fan cover on the back wall.
    rail = p["rail_size"]
    for level in range(p["rack_levels"]):
        y = cav_y0 + (level + 1) * (cav_y1 - cav_y0) / (p["rack_levels"] + 1)
        length = z_front - 0.03 - (cav_z0 + 0.02)
        for sx in (-1, 1):
            extras.append(S.box((rail + EMBED, rail, length),
                                (sx * (side - (rail - EMBED) / 2), y, cav_z0 + 0.02 + length / 2)))
    fan_r = 0.3 * min(2 * side, cav_y1 - cav_y0)
    if p["fan_cover"]:
        fan_center = (0.0, (cav_y0 + cav_y1) / 2, cav_z0 + (0.01 - EMBED) / 2)
        extras.append(S.cylinder(fan_r, 0.01 + EMBED, fan_center, axis="z"))
    # Controls.
    if p["panel_style"] == "front":
        extras += _knob_row(p, height - strip / 2, z_front, width / 2 - 0.07, (strip - 0.02) / 2)
        if p["display"]:
            extras.append(S.box((p["display_width"], 0.5 * strip, 0.004 + EMBED),
                                (0.0, height - strip / 2, z_front + (0.004 - EMBED) / 2)))
        top_back = z_back
    else:
        bg_h, bg_d = p["backguard_height"], p["backguard_depth"]
        bg_center = (0.0, height + (bg_h - EMBED) / 2, z_back + bg_d / 2)
        extras.append(S.box((width, bg_h + EMBED, bg_d), bg_center, radius=min(edge, 0.004)))
        extras += _knob_row(p, height + bg_h / 2, z_back + bg_d, width / 2 - 0.07, (bg_h - 0.02) / 2)
        if p["display"]:
            extras.append(S.box((p["display_width"], 0.5 * bg_h, 0.004 + EMBED),
                                (0.0, height + bg_h / 2, z_back + bg_d + (0.004 - EMBED) / 2)))
        top_back = z_back + bg_d
    # Cooktop on the top surface.
    if p["cooktop"] == "glass":
        glass_d = z_front - top_back - 0.04
        extras.append(S.box((width - 0.04, 0.006 + EMBED, glass_d),
                            (0.0, height + (0.006 - EMBED) / 2, top_back + 0.02 + glass_d / 2), radius=0.002))
    elif p["cooktop"] == "burners":
        cols = 3 if width > 0.75 else 2
        cell_w, cell_d = (width - 0.04) / cols, (z_front - top_back - 0.04) / 2
        radius = min(p["burner_radius"], 0.4 * cell_w, 0.4 * cell_d)
        p["burner_radius"] = radius
        bh = p["burner_height"]
        for i in range(cols):
            for k in range(2):
                x = -width / 2 + 0.02 + (i + 0.5) * cell_w
                z = top_back + 0.02 + (k + 0.5) * cell_d
                rad = radius * (0.8 if (i + k) % 2 else 1.0)
                cap = 0.004  # burner cap height
                extras.append(S.cylinder(rad, bh + EMBED, (x, height + (bh - EMBED) / 2, z), axis="y"))
                extras.append(S.cylinder(0.55 * rad, cap + EMBED, (x, height + bh + (cap - EMBED) / 2, z),
                                         axis="y"))
    if feet > 0:
        fx, fz = width / 2 - 0.05, depth / 2 - 0.05
        extras += [S.cylinder(0.02, feet + EMBED, (sx * fx, (feet + EMBED) / 2, sz * fz), axis="y")
                   for sx in (-1, 1) for sz in (-1, 1)]
    body = S.union(body, *extras)

    # Door: slab in front of the body, hinge along its bottom back edge.
    z_door = z_front + DOOR_GAP  # back face of the closed door
    door_front = z_door + td
    door_cy = hinge_y + door_h / 2
    door = S.rounded_slab(door_w, door_h, td, p["door_corner"], p["door_edge_radius"],
                          (0.0, door_cy, z_door + td / 2), axis="z")
    handle_y = door_top - p["handle_drop"] - p["handle_radius"]
    win_w = door_w * p["window_width_fraction"]
    frame_w = p["window_frame_width"] if p["window_style"] == "framed" else 0.0
    win_top = handle_y - p["handle_radius"] - 0.015 - frame_w
    win_h = min(door_h * p["window_height_fraction"], win_top - (hinge_y + 0.06))
    win_cy = win_top - win_h / 2
    win_corner = p["window_corner"]
    door_cut, door_add = [], []
    if p["window_style"] == "pane":
        pane = p["pane_thickness"]
        front_cut = 0.5 * (td - pane)
        door_cut.append(S.rounded_rect_prism(win_w, win_h, 2 * front_cut, win_corner,
                                             (0.0, win_cy, door_front)))
        door_cut.append(S.rounded_rect_prism(win_w - 0.02, win_h - 0.02, 2 * front_cut, win_corner,
                                             (0.0, win_cy, z_door)))
    else:
        recess = min(p["window_recess"], 0.35 * td)
        door_cut.append(S.rounded_rect_prism(win_w, win_h, 2 * recess, win_corner, (0.0, win_cy, door_front)))
        if p["window_style"] == "framed":
            fw, fh = p["window_frame_width"], p["window_frame_height"]
            ring = S.difference(
                S.rounded_rect_prism(win_w + 2 * fw, win_h + 2 * fw, fh + EMBED, win_corner + fw,
                                     (0.0, win_cy, door_front + (fh - EMBED) / 2)),
                S.rounded_rect_prism(win_w, win_h, fh + 0.01, win_corner, (0.0, win_cy, door_front)),
            )
            door_add.append(ring)
    handle_len = door_w * p["handle_length_fraction"]
    hr, standoff = p["handle_radius"], p["handle_standoff"]
    post_x = handle_len / 2 - min(0.04, 0.15 * handle_len)
    post_z = door_front + (standoff - EMBED) / 2  # centre of a standoff post
    if p["handle_style"] == "bar":
        door_add.append(S.cylinder(hr, handle_len, (0.0, handle_y, door_front + standoff), axis="x"))
        door_add += [S.cylinder(max(0.6 * hr, 0.005), standoff + EMBED, (sx * post_x, handle_y, post_z))
                     for sx in (-1, 1)]
    elif p["handle_style"] == "flat":
        door_add.append(S.box((handle_len, 2.2 * hr, hr), (0.0, handle_y, door_front + standoff),
                              radius=0.3 * hr))
        door_add += [S.box((0.012, 1.4 * hr, standoff + EMBED), (sx * post_x, handle_y, post_z))
                     for sx in (-1, 1)]
    else:  # a pull recess along the door's top front edge
        door_cut.append(S.box((handle_len, 0.03, 0.04), (0.0, door_top, door_front)))
    door = S.union(S.difference(door, *door_cut), *door_add)

    shift = S.resting_offset(body, door)
    body, door = body.translate(tuple(shift)), door.translate(tuple(shift))
    origin = tuple(float(v) for v in np.array([0.0, hinge_y, z_door]) + shift)
    p["door_height"] = float(door_h)
    parts = [
        PartSpec("body", S.to_trimesh(body), tuple(p["body_rgb"])),
        PartSpec("door", S.to_trimesh(door), tuple(p["door_rgb"])),
    ]
    joints = [JointSpec("door", "revolute", "body", "door", origin, (1.0, 0.0, 0.0), 0.0, DOOR_UPPER)]
    return AssetSpec(name, "oven", parts, joints, p)
