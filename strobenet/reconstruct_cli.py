"""``strobenet reconstruct``: photos -> canonical mesh, parts, joints, animatable URDF, re-posed meshes, sheet.

Output folder (everything in the NOCS frame of the reconstruction; 1 unit = the object's
bounding-box diagonal at rest, which the URDF treats as metres)::

    mesh_canonical.obj / .glb     the mesh at the canonical articulation (GLB coloured by part)
    points_canonical.ply          canonical points of every view's foreground, coloured by part
    joints.json                   joints: type, parts, canonical pivot and axis, limits, per-view values
    urdf/<category>.urdf          one mesh per part (rigid skinning), joints with axes, pivots, limits
    reposed/<joint=value>.obj     each --articulation by rigid skinning (same topology as the canonical mesh)
    reposed/<joint=value>_network.obj   ... and by network re-posing (stage 2 on the moved points)
    sheet.png                     inputs, predicted NOCS maps, the object at three articulations
    reconstruction.json           inputs, checkpoint, config, framing, timings

Framing: the network was trained on renders that centre the object and show it at one typical
size (the median share of the frame its box fills, recorded at training as ``object_fill``).
``--framing centre`` (default) only centre-crops a photo to the network's aspect, right for
renders framed as the training ones; ``--framing object`` cuts each photo to the window that
centres its object at that fill (the object's box from ``--mask``, or else from the foreground
the network predicts on the centre-cropped photo), so a small or off-centre object in a real
photo meets the network at the scale it learned.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Sequence
from pathlib import Path

import click
import numpy as np
import torch

from datagen.cli_common import user_errors

#: ``joint=value[unit]`` of ``--articulation``.
ARTICULATION_PATTERN = re.compile(r"^\s*([A-Za-z0-9_.\-]+)\s*=\s*([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*"
                                  r"(deg|rad|m|fraction)?\s*$")
#: Slack when checking a value against its limits (manifest values are rounded decimals).
LIMIT_TOLERANCE = 1e-9
#: Values of ``--framing``.
FRAMINGS = ("centre", "object")
#: Foreground predictions that locate the object for ``--framing object`` without masks.
LOCATE_ROUNDS = 2


def read_image(path: str | Path) -> torch.Tensor:
    """(3, H, W) float32 in [0, 1] from any image file Pillow reads (alpha dropped, grey expanded)."""
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as image:
            image.load()
            rgb = np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0
    except FileNotFoundError:
        raise ValueError(f"image {path} does not exist") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as error:
        raise ValueError(f"cannot read image {path}: {error}") from error
    if rgb.size == 0 or min(rgb.shape[:2]) < 1:
        raise ValueError(f"image {path} is empty ({rgb.shape[1]}x{rgb.shape[0]} pixels)")
    return torch.from_numpy(rgb).permute(2, 0, 1).contiguous()


def read_mask(path: str | Path) -> torch.Tensor:
    """(H, W) float {0, 1}: pixels brighter than half (or alpha > half when there is alpha)."""
    rgb = read_image(path)
    from PIL import Image

    with Image.open(path) as image:
        if "A" in image.getbands():
            alpha = np.asarray(image.getchannel("A"), dtype=np.float32) / 255.0
            return torch.from_numpy((alpha > 0.5).astype(np.float32))
    return (rgb.mean(0) > 0.5).to(torch.float32)


def parse_articulation(text: str, category, unit_scale: Sequence[float]) -> tuple[str, list[float]]:
    """``"lid=45deg"`` or ``"a=10deg,b=0.5"`` -> (label, joint values relative to canonical, radians /
    NOCS units, in joint order; unnamed joints stay canonical).

    Values are in the category's convention (``datagen categories``: e.g. the laptop lid's
    opening angle, 0 = closed); a bare number is in the manifest's unit; revolute joints also
    take ``deg`` / ``rad``. Values outside the category's range are refused.
    """
    values = [0.0] * category.num_joints
    names = list(category.joint_names)
    seen = set()
    for piece in text.split(","):
        match = ARTICULATION_PATTERN.match(piece)
        if not match:
            raise ValueError(f"--articulation {text!r}: expected joint=value[deg|rad|m|fraction], e.g. "
                             f"{names[0] if names else 'lid'}=45deg")
        name, number, unit = match.group(1), float(match.group(2)), match.group(3)
        if name not in names:
            raise ValueError(f"--articulation {text!r}: Unknown joint {name!r}. Valid values are: "
                             f"{', '.join(names) or '(this category has no joints)'}")
        if name in seen:
            raise ValueError(f"--articulation {text!r}: joint {name!r} given twice")
        seen.add(name)
        k = names.index(name)
        spec = category.joints[k]
        value = _to_manifest_unit(number, unit, spec, text)
        low, high = spec.range
        if not low - LIMIT_TOLERANCE <= value <= high + LIMIT_TOLERANCE:
            raise ValueError(f"--articulation {text!r}: {name} = {value:g} {spec.unit} is outside its limits "
                             f"[{low:g}, {high:g}] {spec.unit}")
        values[k] = (value - spec.canonical) * float(unit_scale[k])
    label = ",".join(p.strip().replace(" ", "") for p in text.split(","))
    return label, values


def _to_manifest_unit(number: float, unit: str | None, spec, text: str) -> float:
    if unit is None or unit == spec.unit:
        return number
    if spec.type == "revolute" and {unit, spec.unit} <= {"deg", "rad"}:
        return math.degrees(number) if unit == "rad" else math.radians(number)
    raise ValueError(f"--articulation {text!r}: joint {spec.name!r} takes {spec.unit}"
                     + (" (or deg/rad)" if spec.type == "revolute" and spec.unit in ("deg", "rad") else "")
                     + f", got {unit}")


def limits_relative(category, unit_scale: Sequence[float]) -> list[tuple[float, float]]:
    """Each joint's (lower, upper) relative to canonical in radians / NOCS units."""
    return [((spec.range[0] - spec.canonical) * float(s), (spec.range[1] - spec.canonical) * float(s))
            for spec, s in zip(category.joints, unit_scale, strict=True)]


def joints_json(rec, category, unit_scale, limits) -> dict:
    joints = []
    for k, (joint, spec) in enumerate(zip(rec.joints, category.joints, strict=True)):
        scale = float(unit_scale[k])
        joints.append({
            "name": joint.name, "type": joint.type, "parent": category.parts[joint.parent - 1],
            "child": category.parts[joint.child - 1],
            "pivot": joint.pivot.round(6).tolist(), "axis": joint.axis.round(6).tolist(),
            "limits_relative": list(limits[k]), "limits": list(spec.range), "unit": spec.unit,
            "canonical": spec.canonical,
            "view_values_relative": rec.view_values[:, k].round(6).tolist(),
            "view_values": [round(spec.canonical + v / scale, 4) for v in rec.view_values[:, k].tolist()],
        })
    return {"frame": "NOCS of the reconstruction (bounding-box diagonal = 1)",
            "relative_units": "radians (revolute) / NOCS units (prismatic), relative to the canonical articulation",
            "joints": joints}


def training_fill(model, fill: float | None = None) -> float:
    """The object fill to frame photos at: ``fill`` if given, else the one the model's training
    recorded (``run.statistics.object_fill``); a one-line error when neither is there."""
    if fill is None:
        fill = ((getattr(model, "run_info", None) or {}).get("statistics") or {}).get("object_fill")
    if fill is None:
        raise ValueError("--framing object: the model records no training object_fill (trained before it was "
                         "recorded); give --fill, the share of the frame the object's box fills in its training "
                         "renders (e.g. 0.56 for the cpu laptop set)")
    if not 0 < float(fill) <= 1:
        raise ValueError(f"--fill must be in (0, 1], got {fill}")
    return float(fill)


def frame_objects(model, rgb: Sequence[torch.Tensor], masks: Sequence[torch.Tensor], fill: float,
                  rounds: int = LOCATE_ROUNDS) -> tuple[list[torch.Tensor], list[torch.Tensor], list[list[int]]]:
    """Cut every photo (3, H_i, W_i) to the window (top, left, height, width, in its pixels) that
    centres its object at ``fill`` of the frame, at the network's size. The object's box comes
    from its mask (H_i, W_i) when ``masks`` are given; else from the foreground the network
    predicts, first on the centre-cropped photo, then ``rounds - 1`` times more on the window the
    last prediction framed (a small object is found roughly at first and sharply once framed).
    Returns the cut photos, the cut masks (empty without masks) and the windows."""
    from strobenet.data import crop_to_aspect, crop_windows, object_windows, resize_labels

    size = model.config.image_size
    device = next(model.parameters()).device

    def cut(images, windows, labels=False):
        return [crop_windows(x[None], w[None], size, labels)[0] for x, w in zip(images, windows, strict=True)]

    if masks:
        windows = [object_windows(m[None].float(), size, fill)[0] for m in masks]
    else:
        windows = []
        for x in rgb:  # the centre crop to the network's aspect
            height, width = x.shape[1:]
            crop_h, crop_w = crop_to_aspect(x[:1], size).shape[1:]
            windows.append(torch.tensor([(height - crop_h) // 2, (width - crop_w) // 2, crop_h, crop_w]))
        for _ in range(rounds):
            with torch.no_grad():
                seen = model.infer(torch.stack(cut(rgb, windows)).to(device), None).foreground.cpu().float()
            located = []
            for x, (top, left, h, w), fg in zip(rgb, (window.tolist() for window in windows), seen, strict=True):
                height, width = x.shape[1:]  # the window's foreground, back in the photo's pixels
                full = torch.zeros(height + 2 * h, width + 2 * w)  # room for a window past the photo
                full[top + h:top + 2 * h, left + w:left + 2 * w] = resize_labels(fg[None, None], (h, w))[0, 0]
                located.append(full[h:h + height, w:w + width])
            windows = [object_windows(m[None], size, fill)[0] for m in located]
    cut_masks = cut([m[None].float() for m in masks], windows, labels=True) if masks else []
    return cut(rgb, windows), [m[0] for m in cut_masks], [w.tolist() for w in windows]


def reconstruct_files(checkpoint: str | Path, images: Sequence[str | Path], out: str | Path, *,
                      articulations: Sequence[str] = (), masks: Sequence[str | Path] = (), category: str | None = None,
                      mesh_resolution: int | None = None, sheet: bool = True, framing: str = "centre",
                      fill: float | None = None) -> dict:
    """Run a trained model on ``images`` and write the files of the module docstring into ``out``;
    returns the summary written to ``reconstruction.json``."""
    from strobenet.api import load_model, resolve_checkpoint
    from strobenet.mesh import coloured, write_ply_points, write_urdf

    began = time.perf_counter()
    if not images:
        raise ValueError("give at least one image")
    if masks and len(masks) != len(images):
        raise ValueError(f"--mask: give one mask per image ({len(images)} images, {len(masks)} masks)")
    rgb = [read_image(p) for p in images]
    mask_tensors = [read_mask(p) for p in masks]
    for i, (m, x) in enumerate(zip(mask_tensors, rgb, strict=False)):
        if tuple(m.shape) != tuple(x.shape[1:]):
            raise ValueError(f"--mask {masks[i]} is {m.shape[1]}x{m.shape[0]} pixels, image {images[i]} is "
                             f"{x.shape[2]}x{x.shape[1]}")
        if m.sum() == 0:
            raise ValueError(f"--mask {masks[i]} is empty (no foreground pixel)")
    model = load_model(checkpoint)
    spec = model.config.category
    if category is not None and category != spec.name:
        raise ValueError(f"checkpoint {checkpoint} is a {spec.name!r} model, not {category!r}; "
                         f"use a checkpoint trained on {category}")
    unit_scale = model.unit_scale.tolist()
    parsed = [parse_articulation(a, spec, unit_scale) for a in articulations]
    if framing not in FRAMINGS:
        raise ValueError(f"Unknown framing {framing!r}. Valid values are: {', '.join(FRAMINGS)}")
    windows = None
    if framing == "object":
        fill = training_fill(model, fill)
        rgb, mask_tensors, windows = frame_objects(model, rgb, mask_tensors, fill)
    loaded = time.perf_counter()

    views = [{"rgb": x, **({"mask": mask_tensors[i]} if mask_tensors else {})} for i, x in enumerate(rgb)]
    rec = model.reconstruct(views, mesh_resolution=mesh_resolution)
    inferred = time.perf_counter()
    if len(rec.points) == 0:
        raise ValueError("no foreground found in any image (nothing to reconstruct); is the object visible? "
                         "try --mask")

    out = Path(out)
    (out / "reposed").mkdir(parents=True, exist_ok=True)
    mesh = rec.mesh_canonical
    mesh.export(out / "mesh_canonical.obj")
    coloured(mesh, rec.vertex_parts).export(out / "mesh_canonical.glb")
    write_ply_points(out / "points_canonical.ply", rec.points, rec.part_ids)
    limits = limits_relative(spec, unit_scale)
    (out / "joints.json").write_text(json.dumps(joints_json(rec, spec, unit_scale, limits), indent=2) + "\n")
    urdf = write_urdf(out / "urdf", spec.name, spec.parts, rec.part_meshes(), rec.joints, limits)
    reposed = {}
    for label, values in parsed:
        safe = re.sub(r"[^A-Za-z0-9_.=\-,]", "_", label)
        rec.repose(values).export(out / "reposed" / f"{safe}.obj")
        rec.repose(values, method="network").export(out / "reposed" / f"{safe}_network.obj")
        reposed[label] = {"values_relative": values, "skinning": f"reposed/{safe}.obj",
                          "network": f"reposed/{safe}_network.obj"}
    if sheet:
        from strobenet.sheet import write_sheet

        lows = [lo for lo, _ in limits]
        highs = [hi for _, hi in limits]
        names = ", ".join(spec.joint_names)
        write_sheet(out / "sheet.png", rec, [
            (f"{names} at lower limit" if names else "canonical", lows),
            ("canonical articulation", [0.0] * spec.num_joints),
            (f"{names} at upper limit" if names else "canonical", highs)])
    done = time.perf_counter()
    summary = {
        "images": [str(p) for p in images], "masks": [str(p) for p in masks],
        "checkpoint": str(resolve_checkpoint(checkpoint)), "category": spec.name,
        "model": model.config.to_dict(), "run": getattr(model, "run_info", {}),
        "mesh": {"vertices": len(mesh.vertices), "faces": len(mesh.faces), "watertight": bool(mesh.is_watertight)},
        "points": len(rec.points), "urdf": str(urdf.relative_to(out)), "reposed": reposed,
        "framing": {"mode": framing, **({"fill": fill, "windows_top_left_height_width": windows}
                                        if framing == "object" else {})},
        "seconds": {"load": round(loaded - began, 3), "reconstruct": round(inferred - loaded, 3),
                    "write": round(done - inferred, 3)},
    }
    (out / "reconstruction.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


@click.command("reconstruct")
@click.argument("images", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--checkpoint", default=None, type=click.Path(path_type=Path),
              help="model.pt of `strobenet train` (or its run folder).")
@click.option("--model", "published", default=None, metavar="NAME",
              help="A published model instead of --checkpoint: models/index.toml (e.g. laptop).")
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option("--articulation", "articulations", multiple=True, metavar="JOINT=VALUE[,JOINT=VALUE]",
              help="Also write the object re-posed to these joint values (category convention, e.g. "
                   "lid=45deg); repeatable.")
@click.option("--mask", "masks", multiple=True, type=click.Path(dir_okay=False, path_type=Path),
              help="Foreground mask per image (in image order; white or alpha = object), used instead of "
                   "the predicted one.")
@click.option("--category", default=None, help="Refuse a checkpoint of another category.")
@click.option("--mesh-resolution", type=click.IntRange(8, 512), default=None,
              help="Marching-cubes samples per axis [default: the model's].")
@click.option("--framing", type=click.Choice(FRAMINGS), default="centre", show_default=True,
              help="centre: centre-crop each photo to the network's aspect (renders framed as the training "
                   "ones); object: cut it around the object (from --mask or the predicted foreground) so the "
                   "object fills the frame as in the training renders (real photos).")
@click.option("--fill", type=click.FloatRange(0, 1, min_open=True), default=None,
              help="With --framing object: the share of the frame the object's box fills [default: the "
                   "model's training renders' median, recorded at training].")
@click.option("--sheet/--no-sheet", default=True, show_default=True, help="Write sheet.png.")
@user_errors
def reconstruct_command(images, checkpoint, published, out, articulations, masks, category, mesh_resolution,
                        framing, fill, sheet):
    """Reconstruct an articulated object from one or more unposed photos.

    Photos of any size and format (centre-cropped to the model's aspect and resized, or with
    --framing object cut around the object as the training renders frame it), each possibly
    showing another articulation. Writes the canonical mesh (OBJ, GLB), the
    part-coloured canonical points (PLY), joints.json, an animatable URDF, re-posed meshes
    and sheet.png into --out.

    \b
    Examples:
      strobenet reconstruct --model laptop view1.png view2.jpg --out rec   # the published laptop model
      strobenet reconstruct --checkpoint runs/laptop/model.pt view1.png view2.jpg --out rec
      strobenet reconstruct --checkpoint runs/laptop view1.png --out rec --articulation lid=45deg \\
          --articulation lid=150deg
      strobenet reconstruct --checkpoint runs/laptop/model.pt a.png b.png --mask a_mask.png --mask b_mask.png --out rec
      strobenet reconstruct --model laptop photo1.jpg photo2.jpg --framing object --out rec   # real photos
    """
    if (checkpoint is None) == (published is None):
        raise click.UsageError("give exactly one of --checkpoint and --model")
    if published is not None:
        from strobenet.published import published_model, published_models

        checkpoint = published_model(published)
        if fill is None and framing == "object":  # published before fits recorded it: the index has it
            fill = published_models()[published].get("object_fill")
    summary = reconstruct_files(checkpoint, images, out, articulations=articulations, masks=masks, category=category,
                                mesh_resolution=mesh_resolution, sheet=sheet, framing=framing, fill=fill)
    m = summary["mesh"]
    click.echo(f"{out}: mesh {m['vertices']} vertices / {m['faces']} faces from {summary['points']} points; "
               f"reconstruct {summary['seconds']['reconstruct']:.2f} s")
