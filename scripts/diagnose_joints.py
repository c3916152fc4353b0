"""Whether a StrobeNet's stage 1 sees each moving part and its joint state.

    .venv/bin/python scripts/diagnose_joints.py --model eyeglasses --data data/benchmark/<cpu eyeglasses dataset>

For evenly spaced test items of the category (2 views each, as the benchmark's Table 1), printed:
how much of the image the object and each part cover (pixels at the model's input size), the
predicted part masks' IoU per part (the argmax over background and parts; and on the object's
true pixels among its parts only, the choice canonicalisation makes), and per joint the mean
joint-state error of the aggregated votes against a constant at the truth's mean (what a model
that cannot see the joint does) with their correlation, and the error of the per-pixel votes on
the moving part's pixels and on the rest of the object; and, for joints on the base, the state
read off the geometry instead of the votes: the one rotation (slide) about the true axis that best
moves the part's true canonical (NAOCS) points onto their predicted NOCS (`fit_joint_value`), which
says whether the NOCS head carries the state the vote head misses; with a NAOCS head (``naocs_head``)
also the same fit between the two heads' predictions on the part's predicted pixels (a state with
no true canonical part: only the hinge is given). Per part, last: how far the
canonical points stage 2 is given lie from their true canonical (NAOCS) place on the part's true
pixels (the model's parts and joints, or its NAOCS head), beside one constant point per part (the
mean of the part's true NAOCS points over the items shown). A diagnostic behind the benchmark
README's eyeglasses notes, not a benchmark metric.
"""

from __future__ import annotations

import math

import click
import numpy as np


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--model", "model_path", required=True,
              help="A strobenet run folder or model.pt, or a published model's name (models/index.toml).")
@click.option("--data", required=True, type=click.Path(exists=True, file_okay=False), help="The dataset it was fitted on.")
@click.option("--category", default=None, help="Default: the model's.")
@click.option("--samples", default=40, show_default=True, type=click.IntRange(1))
def main(model_path, data, category, samples):
    from pathlib import Path

    import torch

    from datagen.reader import open_dataset
    from strobenet.api import load_model
    from strobenet.canonicalize import aggregate_votes, fit_joint_value, part_weights_from_ids
    from strobenet.data import StrobeNetDataset
    from strobenet.published import published_model

    torch.set_num_threads(1)
    model = load_model(model_path if Path(model_path).exists() else published_model(model_path))
    model.eval()
    spec = model.config.category
    category = category or spec.name
    items = StrobeNetDataset(open_dataset(data), category, "test", 2, model.config.image_size, occupancy_points=None,
                             mode="stroboscope", seed=0, deterministic=True)
    parts = len(spec.parts)
    cover, part_iou, object_iou = [], [[] for _ in range(parts)], [[] for _ in range(parts)]
    values, truths, pixel_errors = [], [], {j.name: ([], []) for j in spec.joints}
    canonical_errors, true_canonical = [[] for _ in range(parts)], [[] for _ in range(parts)]
    geometric = {j.name: ([], []) for j in spec.joints if j.parent == 1}  # (read off the NOCS, truth)
    both_heads = {name: ([], []) for name in geometric}  # (read off the NAOCS and NOCS heads, truth)
    for index in sorted({int(i * items.num_items / samples) for i in range(samples)}):
        item = items[index]
        rgb = torch.from_numpy(item["rgb"])
        with torch.no_grad():
            out = model.lift(rgb[None]).reshape(rgb.shape[0])
        truth_parts = torch.from_numpy(item["part_ids"]).long()  # (Q, H, W), 0 = background
        predicted_parts = out.part_logits.argmax(1)
        on_object = torch.where(truth_parts > 0, out.part_logits[:, 1:].argmax(1) + 1, 0)
        cover.append([float((truth_parts == p).float().mean()) for p in range(1, parts + 1)])
        for p in range(1, parts + 1):
            if (truth_parts == p).any():
                for ious, predicted in ((part_iou, predicted_parts), (object_iou, on_object)):
                    both = ((predicted == p) & (truth_parts == p)).sum()
                    ious[p - 1].append(float(both / ((predicted == p) | (truth_parts == p)).sum()))
        axis = torch.from_numpy(item["joint_axis"])  # (Q, J, 3)
        value = torch.from_numpy(item["joint_value"])  # (Q, J) relative to canonical
        foreground = (torch.sigmoid(out.mask_logit) > 0.5).float()
        pivot, motion = aggregate_votes(out.pivot, out.motion, out.confidence, foreground)
        weights = part_weights_from_ids(out.part_logits[:, 1:].argmax(1).flatten(-2) + 1, parts, torch.float32)
        canonical = model.canonical_points(out, weights, pivot, motion)  # (Q, HW, 3), what stage 2 is given
        naocs_map = torch.from_numpy(item["naocs"]).float().flatten(-2).transpose(-1, -2)
        for p in range(1, parts + 1):
            on = truth_parts.flatten(-2) == p
            canonical_errors[p - 1].append((canonical[on] - naocs_map[on]).norm(dim=-1))
            true_canonical[p - 1].append(naocs_map[on])
        values.append((motion * axis).sum(-1).numpy())  # each view's state along the true axis
        truths.append(value.numpy())
        for k, joint in enumerate(spec.joints):
            error = ((out.motion[:, k] * axis[:, k, :, None, None]).sum(1) - value[:, k, None, None]).abs()
            on_part = truth_parts == joint.child
            pixel_errors[joint.name][0].append(float(error[on_part].mean()) if on_part.any() else math.nan)
            pixel_errors[joint.name][1].append(float(error[(truth_parts > 0) & ~on_part].mean()))
            if joint.name not in geometric:
                continue
            for q in range(rgb.shape[0]):
                if on_part[q].sum() < 2:
                    continue
                naocs = torch.from_numpy(item["naocs"][q]).float()[:, on_part[q]].T
                state = fit_joint_value(joint.type, naocs, out.nocs[q][:, on_part[q]].T, axis[q, k].float(),
                                        torch.from_numpy(item["joint_pivot"][q, k]).float())
                geometric[joint.name][0].append(float(state))
                geometric[joint.name][1].append(float(value[q, k]))
                predicted = on_object[q] == joint.child
                if out.naocs is not None and predicted.sum() >= 2:
                    state = fit_joint_value(joint.type, out.naocs[q][:, predicted].T, out.nocs[q][:, predicted].T,
                                            axis[q, k].float(), torch.from_numpy(item["joint_pivot"][q, k]).float())
                    both_heads[joint.name][0].append(float(state))
                    both_heads[joint.name][1].append(float(value[q, k]))
    share = np.mean(cover, axis=0)
    height, width = model.config.image_size
    click.echo(f"{category}: {len(cover)} items x 2 views at {width}x{height}; the object covers "
               f"{100 * share.sum():.1f}% of the image")
    for p, name in enumerate(spec.parts):
        click.echo(f"  part {name}: {100 * share[p]:.2f}% of the image ({share[p] * width * height:.0f} px), "
                   f"predicted part mask IoU {np.mean(part_iou[p]):.3f} ({np.mean(object_iou[p]):.3f} on the "
                   "object's pixels among its parts)")
    values, truths = np.concatenate(values), np.concatenate(truths)
    for k, joint in enumerate(spec.joints):
        scale, unit = (180 / math.pi, "deg") if joint.type == "revolute" else (1.0, "NOCS")
        error = np.abs(values[:, k] - truths[:, k]).mean() * scale
        constant = np.abs(truths[:, k] - truths[:, k].mean()).mean() * scale
        correlation = np.corrcoef(values[:, k], truths[:, k])[0, 1]
        on_part, elsewhere = (np.nanmean(v) * scale for v in pixel_errors[joint.name])
        click.echo(f"  joint {joint.name}: state error {error:.2f} {unit} (a constant at the truth's mean: "
                   f"{constant:.2f}), correlation with the truth {correlation:.3f}; per-pixel votes "
                   f"{on_part:.2f} {unit} on the moving part, {elsewhere:.2f} elsewhere on the object")
        if joint.name in geometric:
            read, truth = (np.array(v) for v in geometric[joint.name])
            click.echo(f"    read off the predicted NOCS (against the true canonical part, {len(read)} views): "
                       f"state error {np.abs(read - truth).mean() * scale:.2f} {unit}, correlation with the "
                       f"truth {np.corrcoef(read, truth)[0, 1]:.3f}")
        if model.config.naocs_head and joint.name in both_heads:
            read, truth = (np.array(v) for v in both_heads[joint.name])
            click.echo(f"    read off the NAOCS and NOCS heads (on the part's predicted pixels among the object's, "
                       f"the true hinge, {len(read)} views): state error {np.abs(read - truth).mean() * scale:.2f} "
                       f"{unit}, correlation with the truth {np.corrcoef(read, truth)[0, 1]:.3f}")
    source = "its NAOCS head" if model.config.naocs_head else "its NOCS moved by its parts and joints"
    for p, name in enumerate(spec.parts):
        truth = torch.cat(true_canonical[p])
        constant = (truth - truth.mean(0)).norm(dim=-1).mean()
        click.echo(f"  canonical points of part {name} ({source}): {float(torch.cat(canonical_errors[p]).mean()):.4f} "
                   f"NOCS units from their true place (one constant point per part: {float(constant):.4f})")


if __name__ == "__main__":
    main()
