"""The losses of ``shared/METHOD.md`` (weights live in :class:`strobenet.config.StrobeNetConfig`).

Shapes: B items, Q views, H x W pixels, J joints, P parts, N query points. "fg" is the
ground-truth foreground mask (B, Q, H, W) in {0, 1}. Every per-pixel term is a mean over
foreground pixels of the batch; an empty foreground gives 0, not NaN.
"""

from __future__ import annotations

import itertools

import torch
from torch.nn import functional as F

#: Added under square roots so the gradient of a Euclidean distance is finite at 0.
DIST_EPS = 1e-12


def distance(a: torch.Tensor, b: torch.Tensor, dim: int) -> torch.Tensor:
    """Euclidean distance along ``dim`` (differentiable at 0)."""
    return ((a - b) ** 2).sum(dim).add(DIST_EPS).sqrt()


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``values`` where ``mask`` (broadcastable, {0, 1}) is 1; 0 when empty."""
    mask = mask.expand_as(values).to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp_min(1.0)


def nocs_loss(pred: torch.Tensor, target: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
    """L1: L2 distance between predicted and true NOCS (B, Q, 3, H, W) on foreground pixels."""
    return masked_mean(distance(pred, target, dim=2), fg)


def mask_loss(logits: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
    """L2: binary cross-entropy of the mask logits (B, Q, H, W) over all pixels."""
    return F.binary_cross_entropy_with_logits(logits, fg.to(logits.dtype))


def vote_loss(votes: torch.Tensor, target: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
    """L3/L4: per-pixel L2 distance of dense joint votes (B, Q, J, 3, H, W) to their per-view
    targets (B, Q, J, 3), on foreground pixels, mean over joints."""
    if votes.shape[2] == 0:
        return votes.new_zeros(())
    return masked_mean(distance(votes, target[..., None, None], dim=3), fg[:, :, None])


def consistency_loss(pivot: torch.Tensor, motion: torch.Tensor, pose_index: torch.Tensor) -> torch.Tensor:
    """L5: pairwise distance between the per-view aggregated joints (B, Q, J, 3) of one item.

    Pivots (the same axis line in every view of a joint on the base) are compared for every
    pair of views; the motion votes only between views showing the same articulation
    (``pose_index`` (B, Q) equal), since in the stroboscope setting each view has its own.
    0 for Q = 1 or no joints.
    """
    b, q, j, _ = pivot.shape
    if q < 2 or j == 0:
        return pivot.new_zeros(())
    terms, weights = [], []
    for a, c in itertools.combinations(range(q), 2):
        terms.append(distance(pivot[:, a], pivot[:, c], dim=-1).mean(-1))  # (B,)
        weights.append(torch.ones(b, dtype=pivot.dtype, device=pivot.device))
        same = (pose_index[:, a] == pose_index[:, c]).to(pivot.dtype)
        terms.append(distance(motion[:, a], motion[:, c], dim=-1).mean(-1) * same)
        weights.append(same)
    return torch.stack(terms).sum() / torch.stack(weights).sum().clamp_min(1.0)


def part_loss(logits: torch.Tensor, part_ids: torch.Tensor, pixels: str = "image") -> torch.Tensor:
    """L6: cross-entropy of part logits (B, Q, P + 1, H, W) against ids (B, Q, H, W, 0 = background)
    over every pixel (``pixels="image"``), over the object's pixels among its P parts only
    (``"object"``; 0 when no pixel is the object's), or the sum of the two (``"both"``)."""
    logits, ids = logits.flatten(0, 1), part_ids.flatten(0, 1).long()
    total = F.cross_entropy(logits, ids) if pixels in ("image", "both") else logits.new_zeros(())
    if pixels in ("object", "both"):
        inside = ids > 0
        per_pixel = F.cross_entropy(logits[:, 1:], (ids - 1).clamp_min(0), reduction="none")
        total = total + (per_pixel * inside).sum() / inside.sum().clamp_min(1)
    return total


def canonical_loss(points: torch.Tensor, naocs: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
    """L7: L2 distance between canonicalised points (B, Q, 3, H, W) and true NAOCS, foreground."""
    return masked_mean(distance(points, naocs, dim=2), fg)


def occupancy_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """L8: binary cross-entropy of occupancy logits (B, N) against labels (B, N) in {0, 1}."""
    return F.binary_cross_entropy_with_logits(logits, labels.to(logits.dtype))
