"""Procedural eyeglasses: a front frame (rims, lenses, bridge, end pieces) and two temples.

Object frame (see ``manifests/categories/eyeglasses.toml``): +y up, +z out of the
lenses' front, x to the right as seen from the front, metres, resting on y = 0.
``left_temple`` is the one at -x (on the left in a front view). At the zero
configuration both temples are open, running towards -z; a positive joint value
folds a temple inwards behind the lenses (left about -y, right about +y), and at
pi/2 it lies parallel to x.

Clearances, by construction:

* Each hinge axis lies on or inboard of its temple's inner face and in front of
  the temple's front end, so a temple turning by [0, pi/2] never comes forward of
  the axis plane ``z_a``; every frame part lies at z >= z_a + HINGE_GAP.
* The left axis sits ``fold_offset`` inboard of the left temple, the right one a
  temple width plus FOLD_GAP further, so fully folded temples lie in two slabs of
  z (left in front, right behind) and never touch; with the left one folded flat
  the right one swings behind it freely.
* A fully folded temple either ends short of the other (open) temple or reaches
  it only with its ear bend, low enough to pass under it; temple lengths are
  shortened where needed.

Not possible for glasses of real proportions (temples longer than half the
frame width): both temples part-way folded at once, e.g. both at 45 deg, cross
behind the lenses as real ones would. Sampling the two joints independently and
uniformly over [0, 90] deg hits such a pose in about a third of draws (10-60%
per instance).
"""

from __future__ import annotations

import math

import numpy as np
from manifold3d import Manifold

from datagen.procedural import register_generator
from datagen.procedural import shapes as S
from datagen.procedural.asset import AssetSpec, JointSpec, PartSpec

#: Gap between the end piece's back and the hinge axis plane, metres.
HINGE_GAP = 0.0008
#: Gap between the hinge axis plane and the temple's front end, metres.
TEMPLE_GAP = 0.0005
#: Gap in z between the two fully folded temples, metres.
FOLD_GAP = 0.001
#: Clearance kept between a folded temple and the other, open temple, metres.
TEMPLE_CLEARANCE = 0.0015
#: Step by which a temple is shortened until it clears the other one, metres.
SHORTEN_STEP = 0.001
#: Lens widths allowed when solving for the frame width, metres (real lenses: 40-62 mm).
LENS_WIDTH_RANGE = (0.040, 0.062)
#: End piece lengths (rim to temple, along x) allowed, metres.
END_PIECE_RANGE = (0.002, 0.012)
#: Radius of the wires carrying the nose pads, metres.
PAD_ARM_RADIUS = 0.0005
#: Overlap of fused features into their host solid, metres (keeps unions connected).
EMBED = 0.0003

#: Named finishes per frame material: (red, green, blue) in [0, 1].
COLORS = {
    "metal": {"gold": (0.83, 0.69, 0.38), "silver": (0.78, 0.79, 0.80), "gunmetal": (0.33, 0.34, 0.36),
              "black": (0.08, 0.08, 0.09)},
    "acetate": {"black": (0.06, 0.06, 0.07), "tortoise": (0.36, 0.22, 0.12), "navy": (0.14, 0.18, 0.35),
                "burgundy": (0.45, 0.10, 0.15), "crystal": (0.60, 0.62, 0.64), "havana": (0.55, 0.35, 0.20)},
}


def _jitter(rng: np.random.Generator, color: tuple[float, float, float]) -> list[float]:
    """``color`` moved by up to 0.03 per channel (no two instances share an exact shade)."""
    return [float(c) for c in np.clip(np.asarray(color) + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)]


def _half_width(p: dict, y: float) -> float:
    """Half width of a rim's outer outline at height ``y`` above the lens centre, metres."""
    a, h = p["lens_width"] / 2, p["lens_height"] / 2
    y = min(abs(y), h)
    if p["lens_shape"] == "rect":
        corner = p["lens_corner"]
        if y <= h - corner:
            return a
        return a - corner + math.sqrt(max(corner**2 - (y - (h - corner)) ** 2, 0.0))
    return a * math.sqrt(max(1.0 - (y / h) ** 2, 0.0))


def sample_eyeglasses_params(rng: np.random.Generator) -> dict:
    """Every random choice of one pair of glasses (metres, radians, style names)."""
    p: dict = {}
    metal = rng.random() < 0.5
    p["material"] = "metal" if metal else "acetate"
    p["lens_shape"] = str(rng.choice(["round", "oval", "rect"]))
    ratio = {"round": (0.88, 1.0), "oval": (0.55, 0.8), "rect": (0.5, 0.9)}[p["lens_shape"]]
    p["lens_aspect"] = float(rng.uniform(*ratio))
    p["corner_fraction"] = float(rng.uniform(0.12, 0.45))
    p["rim_style"] = "full" if rng.random() < 0.8 else "half"
    p["half_rim_cut"] = float(rng.uniform(-0.2, 0.1))  # fraction of the half height
    p["frame_width"] = float(rng.uniform(0.122, 0.148))
    p["bridge_width"] = float(rng.uniform(0.014, 0.022))
    p["end_piece_length"] = float(rng.uniform(0.003, 0.009))
    p["rim_band"] = float(rng.uniform(0.0012, 0.0025) if metal else rng.uniform(0.003, 0.007))
    p["rim_depth"] = float(rng.uniform(0.0018, 0.003) if metal else rng.uniform(0.0035, 0.006))
    p["lens_thickness"] = float(min(rng.uniform(0.001, 0.0018), p["rim_depth"] - 0.0004))
    p["hinge_height_fraction"] = float(rng.uniform(0.1, 0.45))
    p["end_piece_height"] = float(rng.uniform(0.003, 0.005) if metal else rng.uniform(0.005, 0.009))
    p["end_piece_depth"] = float(rng.uniform(0.007, 0.013))
    # Bridge.
    p["bridge_height_fraction"] = float(rng.uniform(0.05, 0.4))
    p["bridge_arch"] = float(rng.uniform(0.0, 0.006))
    # Metal: radius of the bridge wire; acetate: height of the flat bridge band.
    p["bridge_size"] = float(rng.uniform(0.0009, 0.0015) if metal else rng.uniform(0.0025, 0.005))
    p["brow_bar"] = bool(metal and rng.random() < 0.35)
    # Nose pads.
    p["nose_pads"] = bool(metal and rng.random() < 0.9)
    p["pad_height_fraction"] = float(rng.uniform(0.1, 0.5))
    p["pad_size"] = float(rng.uniform(0.008, 0.011))
    p["pad_depth"] = float(rng.uniform(0.004, 0.006))
    p["pad_setback"] = float(rng.uniform(0.0025, 0.006))
    # Temples.
    p["temple_length"] = float(rng.uniform(0.13, 0.15))
    p["ear_length"] = float(rng.uniform(0.03, 0.05))
    p["ear_bend"] = float(math.radians(rng.uniform(25.0, 50.0)))
    p["fold_offset"] = float(rng.uniform(0.001, 0.002))
    if metal:
        p["wire_radius"] = float(rng.uniform(0.0007, 0.0012))
        p["sock_radius"] = float(rng.uniform(0.0012, 0.002))
        p["knuckle_height"] = float(rng.uniform(0.0025, 0.004))
        p["knuckle_length"] = float(rng.uniform(0.006, 0.01))
        p["temple_width"] = 2 * p["sock_radius"]
    else:
        p["temple_width"] = float(rng.uniform(0.0022, 0.0038))
        p["temple_height"] = float(rng.uniform(0.004, min(0.008, p["end_piece_height"] - 0.0005)))
        p["temple_taper"] = float(rng.uniform(0.6, 0.9))
        p["tip_scale"] = float(rng.uniform(0.8, 1.1))
    # Finish.
    palette = COLORS[p["material"]]
    names = sorted(palette)
    p["frame_color"] = str(rng.choice(names))
    p["temple_color"] = p["frame_color"] if rng.random() < 0.75 else str(rng.choice(names))
    p["frame_rgb"] = _jitter(rng, palette[p["frame_color"]])
    p["temple_rgb"] = _jitter(rng, palette[p["temple_color"]])
    return p


def _size_lenses(p: dict) -> None:
    """Solve the lens width for the sampled frame width.

    frame width = bridge + lens width * (1 + k) + 2 * end piece, where k * lens width / 2
    is the rim's outer half width at hinge height. Where the lens width would leave
    [LENS_WIDTH_RANGE], the end pieces (and then the frame width) give way; the
    values used are recorded in ``p``.
    """
    aspect = p["lens_aspect"]
    unit = dict(p, lens_width=1.0, lens_height=aspect, lens_corner=p["corner_fraction"] * aspect)
    k = 2.0 * _half_width(unit, p["hinge_height_fraction"] * aspect / 2)
    width = (p["frame_width"] - p["bridge_width"] - 2 * p["end_piece_length"]) / (1 + k)
    width = min(max(width, LENS_WIDTH_RANGE[0]), LENS_WIDTH_RANGE[1])
    end = (p["frame_width"] - p["bridge_width"] - width * (1 + k)) / 2
    p["end_piece_length"] = float(min(max(end, END_PIECE_RANGE[0]), END_PIECE_RANGE[1]))
    p["frame_width"] = float(p["bridge_width"] + width * (1 + k) + 2 * p["end_piece_length"])
    p["lens_width"] = float(width)
    p["lens_height"] = float(width * p["lens_aspect"])
    p["lens_corner"] = float(p["corner_fraction"] * p["lens_height"])


def _outline(p: dict, width: float, height: float, depth: float, center) -> Manifold:
    if p["lens_shape"] == "rect":
        corner = p["lens_corner"] - (p["lens_width"] - width) / 2
        return S.rounded_rect_prism(width, height, depth, max(corner, 0.0), center)
    return S.ellipse_disc(width, height, depth, center)


def _front(p: dict) -> tuple[Manifold, dict]:
    """The frame part in a local frame (lens centres at y = 0, rim front at z = 0)."""
    lw, lh, band, depth = p["lens_width"], p["lens_height"], p["rim_band"], p["rim_depth"]
    cx = p["bridge_width"] / 2 + lw / 2
    zc = -depth / 2
    pieces = []
    for sx in (-1, 1):
        center = (sx * cx, 0.0, zc)
        rim = S.difference(_outline(p, lw, lh, depth, center),
                           _outline(p, lw - 2 * band, lh - 2 * band, depth + 0.01, center))
        if p["rim_style"] == "half":
            cut = p["half_rim_cut"] * lh / 2
            rim = S.difference(rim, S.box((lw + 0.01, lh, depth + 0.01), (sx * cx, cut - lh / 2, zc)))
        pieces += [rim, _outline(p, lw - band, lh - band, p["lens_thickness"], center)]

    # Bridge: an arch between the nasal sides of the rims.
    yb = p["bridge_height_fraction"] * lh / 2
    x_end = cx - _half_width(p, yb) + 0.5 * band
    u = np.linspace(-1.0, 1.0, 9)
    arch = np.column_stack([u * x_end, yb + p["bridge_arch"] * (1 - u**2), np.full_like(u, zc)])
    if p["material"] == "metal":
        pieces.append(S.tube(arch, p["bridge_size"]))
    else:  # a flat acetate band as deep as the rims
        slabs = [S.box((0.0004, p["bridge_size"], depth), tuple(point)) for point in arch]
        pairs = zip(slabs[:-1], slabs[1:], strict=True)
        pieces.append(S.union(*[Manifold.batch_hull([a, b]) for a, b in pairs]))
    if p["brow_bar"]:
        yt = 0.8 * lh / 2
        x_top = cx - _half_width(p, yt) + 0.5 * band
        pieces.append(S.tube([(-x_top, yt, zc), (x_top, yt, zc)], 0.9 * p["bridge_size"]))

    # End pieces: blocks from the rims' temporal sides back to the hinges.
    yh = p["hinge_height_fraction"] * lh / 2
    x_rim = cx + _half_width(p, yh)
    x_out = x_rim + p["end_piece_length"]
    z_end = -depth - p["end_piece_depth"]
    x_in = x_rim - 0.75 * band
    radius = 0.0005 if p["material"] == "metal" else 0.001
    for sx in (-1, 1):
        pieces.append(S.box((x_out - x_in, p["end_piece_height"], -z_end),
                            (sx * (x_in + x_out) / 2, yh, z_end / 2), radius=radius))

    # Nose pads on arms behind the rims (z stays in front of the hinge plane).
    if p["nose_pads"]:
        yp = -p["pad_height_fraction"] * lh / 2
        setback = min(p["pad_setback"], p["end_piece_depth"] - HINGE_GAP - 0.0005 - p["pad_depth"] / 2)
        p["pad_setback"] = setback
        z_pad = -depth - setback
        x_pad = p["bridge_width"] / 2 + 0.001
        x_arm = cx - _half_width(p, yp + 0.003) + 0.75 * band
        for sx in (-1, 1):
            pad = Manifold.sphere(1.0, 16).scale((0.0008, p["pad_size"] / 2, p["pad_depth"] / 2))
            pieces.append(pad.translate((sx * x_pad, yp, z_pad)))
            arm = [(sx * x_arm, yp + 0.003, zc), (sx * (x_arm + x_pad) / 2, yp + 0.002, z_pad * 0.8),
                   (sx * x_pad, yp, z_pad)]
            pieces.append(S.tube(arm, PAD_ARM_RADIUS))
    layout = {"hinge_y": yh, "end_x": x_out, "end_z": z_end}
    return S.union(*pieces), layout


def _temple_path(p: dict, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre polyline (3, 2) as (s back from the axis plane, t up from the hinge), and heights (3,)."""
    ear, bend = p["ear_length"], p["ear_bend"]
    straight = length - ear
    s0 = TEMPLE_GAP
    tip = (s0 + straight + ear * math.cos(bend), -ear * math.sin(bend))
    path = np.array([[s0, 0.0], [s0 + straight, 0.0], tip])
    if p["material"] == "metal":
        r = p["sock_radius"]
        heights = np.array([max(p["knuckle_height"], 2 * r), 2 * r, 2 * r])
    else:
        h = p["temple_height"]
        heights = np.array([h, h * p["temple_taper"], h * p["temple_taper"] * p["tip_scale"]])
    return path, heights


def _reach_ok(p: dict, length: float, reach: float) -> bool:
    """Whether a temple folded flat stays clear of the other, open temple.

    ``reach`` is how far (along the folded temple, from its axis) the other temple's
    inner face lies, less the clearance. Beyond it the temple must have dropped
    below the other temple's front end.
    """
    path, heights = _temple_path(p, length)
    far = path[2, 0] + heights[2] / 2
    if far <= reach:
        return True
    if reach < path[1, 0]:
        return False
    # Top of the ear at ``reach``: linear between the bend and the tip.
    f = (reach - path[1, 0]) / (path[2, 0] - path[1, 0])
    top = (1 - f) * heights[1] / 2 + f * (path[2, 1] + heights[2] / 2)
    return top <= -heights[0] / 2 - TEMPLE_CLEARANCE


def _temple(p: dict, length: float, x_mid: float, y_hinge: float, z_axis: float) -> Manifold:
    """A temple at the zero configuration (open), centred on x = ``x_mid``."""
    path, heights = _temple_path(p, length)
    w = p["temple_width"]
    pts = [(x_mid, y_hinge + t, z_axis - s) for s, t in path]
    if p["material"] == "metal":
        knuckle = p["knuckle_length"]
        k_center = (x_mid, y_hinge, z_axis - path[0, 0] - knuckle / 2)
        wire_start = (x_mid, y_hinge, z_axis - path[0, 0] - 0.5 * knuckle)
        sock_start = tuple(np.asarray(pts[1]) + 0.35 * (np.asarray(pts[2]) - np.asarray(pts[1])))
        return S.union(
            S.box((min(w, 0.0025), p["knuckle_height"], knuckle), k_center, radius=0.0004),
            S.tube([wire_start, pts[1], pts[2]], p["wire_radius"]),
            S.tube([sock_start, pts[2]], p["sock_radius"]),
        )
    slabs = [S.box((w, h, 0.0004), pt) for pt, h in zip(pts[:2], heights[:2], strict=True)]
    tip = S.cylinder(heights[2] / 2, w, pts[2], axis="x")
    return S.union(Manifold.batch_hull(slabs), Manifold.batch_hull([slabs[1], tip]))


@register_generator("eyeglasses")
def build_eyeglasses(rng: np.random.Generator, name: str) -> AssetSpec:
    """One procedural pair of glasses; parts ``frame``, ``left_temple``, ``right_temple``."""
    p = sample_eyeglasses_params(rng)
    _size_lenses(p)
    frame, layout = _front(p)
    w = p["temple_width"]
    x_t = layout["end_x"] - w  # |x| of each temple's inner face
    y_h = layout["hinge_y"]
    z_axis = layout["end_z"] - HINGE_GAP
    offsets = {"left": p["fold_offset"], "right": p["fold_offset"] + w + FOLD_GAP}
    # Shorten the temples until a folded one clears the other, open one (both share one length).
    length = p["temple_length"]
    reach = 2 * x_t - max(offsets.values()) - TEMPLE_CLEARANCE
    while not _reach_ok(p, length, reach) and length > p["ear_length"] + 0.03:
        length -= SHORTEN_STEP
    p["temple_length"] = float(length)
    left = _temple(p, length, -(x_t + w / 2), y_h, z_axis)
    right = _temple(p, length, x_t + w / 2, y_h, z_axis)
    # Past pi/2 the temple's far end comes forwards; stop before it passes the hinge plane.
    path, heights = _temple_path(p, length)
    far = path[2, 0] + heights[2] / 2 + w  # (over-)estimate of the tip's distance from the axis
    upper = math.pi / 2 + math.asin(min(offsets.values()) * 0.8 / far)

    shift = S.resting_offset(frame, left, right)
    solids = [s.translate(tuple(shift)) for s in (frame, left, right)]
    axes = {"left": (0.0, -1.0, 0.0), "right": (0.0, 1.0, 0.0)}
    origins = {"left": (-(x_t - offsets["left"]), y_h, z_axis),  # axes inboard of the temples
               "right": (x_t - offsets["right"], y_h, z_axis)}
    joints = [
        JointSpec(f"{side}_temple", "revolute", "frame", f"{side}_temple",
                  tuple(float(v) for v in np.asarray(origins[side]) + shift), axes[side], 0.0, float(upper))
        for side in ("left", "right")
    ]
    parts = [
        PartSpec("frame", S.to_trimesh(solids[0]), tuple(p["frame_rgb"])),
        PartSpec("left_temple", S.to_trimesh(solids[1]), tuple(p["temple_rgb"])),
        PartSpec("right_temple", S.to_trimesh(solids[2]), tuple(p["temple_rgb"])),
    ]
    return AssetSpec(name, "eyeglasses", parts, joints, p)
