"""StrobeNet: images -> canonical points with parts and joints -> multi-view union -> occupancy.

:class:`StrobeNet` is one ``nn.Module`` holding both stages:

1. :class:`strobenet.network.SegNet` per view (shared weights): NOCS, mask, parts, joint
   votes with confidences, C features.
2. Joint aggregation (:func:`strobenet.canonicalize.aggregate_votes`), then articulation
   canonicalisation of every foreground pixel's NOCS point (:func:`canonicalize`), or a NAOCS
   head's canonical points (``naocs_head``).
3. The union over views (any number, order-free) averaged into a grid
   (:func:`strobenet.ifnet.voxelize`), and :class:`strobenet.ifnet.IFNet` -> occupancy.

``forward(batch)`` returns the loss dict the shared harness (:mod:`training.loop`) needs;
``infer`` / ``reconstruct`` run it on images (see :mod:`strobenet.reconstruction`).
Training has up to three stages (``set_stage``): 1 = stage 1 alone (the 2D losses and the
canonical point loss; stage 2 frozen and not run), 2 = end to end (every loss), 3 = the union
stage (stage 1 frozen and run without gradients; stage 2 learns from unions of as many views as
each item's ``views_used``, so it sees unions of every size it will be given, not only the
training view count).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from strobenet import losses as L
from strobenet.canonicalize import (
    CanonicalJoints,
    Kinematics,
    aggregate_votes,
    apply_part_motions,
    canonical_joints,
    canonicalize,
    joint_motions,
    part_motions,
    part_weights_from_ids,
    rigid_inverse,
)
from strobenet.config import StrobeNetConfig
from strobenet.ifnet import IFNet, voxelize
from strobenet.network import SegNet, Stage1Output


@dataclass
class Inference:
    """Stage-1 results for one object seen in Q views (no batch dimension).

    stage1: per-view maps (Q, ...) at the network's image size; foreground (Q, H, W) bool;
    points (N, 3) canonical (NAOCS) NOCS-frame points of every view's foreground, in view
    order; point_parts (N,) part ids 1..P; point_views (N,) view index; point_features (N, C);
    view_pivot, view_motion (Q, J, 3) aggregated joint votes per view; joints: the object's
    joints at the canonical articulation.
    """

    stage1: Stage1Output
    foreground: torch.Tensor
    points: torch.Tensor
    point_parts: torch.Tensor
    point_views: torch.Tensor
    point_features: torch.Tensor
    view_pivot: torch.Tensor
    view_motion: torch.Tensor
    joints: CanonicalJoints


class StrobeNet(nn.Module):
    """The model; ``config`` fixes every size (see :class:`StrobeNetConfig`)."""

    def __init__(self, config: StrobeNetConfig, channels_last: bool = True):
        super().__init__()
        self.config = config
        self.kinematics = Kinematics.from_category(config.category)
        self.stage1 = SegNet(config)
        self.stage2 = IFNet(config)
        self.channels_last = channels_last
        if channels_last:  # measured 1.2-6x faster on CPU (mkldnn) for 2D and 3D convs and norms
            self.stage1.to(memory_format=torch.channels_last)
            self.stage2.to(memory_format=torch.channels_last_3d)
        j = config.num_joints
        # Category statistics from the training set (set by the trainer, saved in checkpoints):
        # mean unit joint axis (sign reference for the axis-angle votes) and NOCS units per
        # manifest unit of each joint (to turn "lid=45deg" into a relative joint value).
        self.register_buffer("axis_prior", torch.tensor([[1.0, 0.0, 0.0]] * j).reshape(j, 3))
        self.register_buffer("unit_scale", torch.ones(j))
        self.stage = 2

    # ------------------------------------------------------------------ training stage
    def set_stage(self, stage: int) -> None:
        """1: stage 1 alone (stage 2 frozen, not run); 2: end to end; 3: the union stage (stage 1
        frozen, in eval mode: its normalisation statistics stay as stage 2 left them)."""
        if stage not in (1, 2, 3):
            raise ValueError(f"stage must be 1, 2 or 3, got {stage!r}")
        self.stage = stage
        for p in self.stage2.parameters():
            p.requires_grad_(stage >= 2)
        for p in self.stage1.parameters():
            p.requires_grad_(stage <= 2)
        self.train(self.training)

    def train(self, mode: bool = True):
        super().train(mode)
        if self.stage == 3:
            self.stage1.eval()
        return self

    # ------------------------------------------------------------------ building blocks
    def lift(self, rgb: torch.Tensor) -> Stage1Output:
        """rgb (B, Q, 3, H, W) in [0, 1] -> stage-1 maps with leading dims (B, Q)."""
        if rgb.dim() != 5 or rgb.shape[2] != 3:
            raise ValueError(f"expected rgb of shape (B, Q, 3, H, W), got {tuple(rgb.shape)}")
        b, q = rgb.shape[:2]
        h, w = self.config.image_size
        if tuple(rgb.shape[-2:]) != (h, w):
            raise ValueError(f"expected images of {h}x{w} pixels (H x W), got {rgb.shape[-2]}x{rgb.shape[-1]}; "
                             "resize them with strobenet.data.resize_views")
        images = rgb.reshape(b * q, 3, h, w)
        if self.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        return self.stage1(images).reshape(b, q)

    def canonical_points(self, out: Stage1Output, part_weights: torch.Tensor, pivot: torch.Tensor,
                         motion: torch.Tensor) -> torch.Tensor:
        """Every pixel's point at the canonical articulation: (B, Q, H*W, 3), the NAOCS head's
        with ``naocs_head``, else its NOCS point moved back by the joint votes.

        part_weights (B, Q, H*W, P); pivot, motion (B, Q, J, 3) aggregated per view."""
        if out.naocs is not None:
            return out.naocs.flatten(-2).transpose(-1, -2)
        return self.unarticulated(out, part_weights, pivot, motion)

    def unarticulated(self, out: Stage1Output, part_weights: torch.Tensor, pivot: torch.Tensor,
                      motion: torch.Tensor) -> torch.Tensor:
        """Every pixel's NOCS point moved back to the canonical articulation by the joint votes."""
        points = out.nocs.flatten(-2).transpose(-1, -2)  # (..., HW, 3)
        return canonicalize(self.kinematics, points, part_weights, pivot, motion)

    def grid(self, points: torch.Tensor, weights: torch.Tensor, features: torch.Tensor | None,
             views: torch.Tensor | None = None, view_counts: torch.Tensor | None = None) -> torch.Tensor:
        """Union of points (B, N, 3) with weights (B, N) and features (B, N, C) -> (B, 1 + C', R^3).

        views (B, N): each point's view, view_counts (B,): the items' input views (for the
        ``support`` union occupancy; None = one view)."""
        if not self.config.local_features:
            features = None
        if self.config.union_occupancy == "support":
            if views is None:
                views = torch.zeros(points.shape[:2], dtype=torch.int64, device=points.device)
            if view_counts is None:
                view_counts = views.new_ones(points.shape[0])
        else:
            views = view_counts = None
        grid = voxelize(points, weights, features, self.config.grid_box, self.config.grid_resolution,
                        offsets=self.config.voxel_offsets, views=views, view_counts=view_counts)
        return grid.contiguous(memory_format=torch.channels_last_3d) if self.channels_last else grid

    def occupancy_logits(self, grid: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """Logits (B, M) at queries (B, M, 3), NOCS frame."""
        return self.stage2(grid, queries)

    # ------------------------------------------------------------------ training
    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        """The loss dict of a training batch (a collated :class:`strobenet.data.StrobeNetDataset`
        batch: rgb (B, Q, 3, H, W), mask, nocs, naocs, part_ids, joint_pivot/axis/value,
        pose_index, occ_{canonical,posed}_{points,labels}; for stage 3 also views_used (B,))."""
        if self.stage == 3:
            return self._union_forward(batch)
        c = self.config
        out = self.lift(batch["rgb"])
        fg = batch["mask"]  # (B, Q, H, W)
        gt_motion = batch["joint_axis"] * batch["joint_value"][..., None]  # (B, Q, J, 3)
        losses = {
            "nocs": L.nocs_loss(out.nocs, batch["nocs"], fg),
            "mask": L.mask_loss(out.mask_logit, fg),
            "part": L.part_loss(out.part_logits, batch["part_ids"], c.part_pixels),
            "pivot": L.vote_loss(out.pivot, batch["joint_pivot"], fg),
            "motion": L.vote_loss(out.motion, gt_motion, fg),
        }
        pivot, motion = aggregate_votes(out.pivot, out.motion, out.confidence, fg)
        losses["consistency"] = L.consistency_loss(self._canonical_frame_pivots(pivot, motion), motion,
                                                   batch["pose_index"])
        probs = torch.softmax(out.part_logits, dim=2).flatten(-2).transpose(-1, -2)[..., 1:]  # (B, Q, HW, P)
        canonical = self.unarticulated(out, probs, pivot, motion)  # (trains the votes, with or without a NAOCS head)
        b, q, _, h, w = out.nocs.shape
        losses["canonical"] = L.canonical_loss(canonical.transpose(-1, -2).reshape(b, q, 3, h, w),
                                               batch["naocs"], fg)
        weights = {"nocs": c.w_nocs, "mask": c.w_mask, "part": c.w_part, "pivot": c.w_pivot,
                   "motion": c.w_motion, "consistency": c.w_consistency, "canonical": c.w_canonical}
        if out.naocs is not None:
            losses["naocs"] = L.nocs_loss(out.naocs, batch["naocs"], fg)
            weights["naocs"] = c.w_nocs
        if self.stage == 2:
            point_weights, hard = self._foreground_and_parts(out)
            occupancy = self._occupancy_losses(out, point_weights, hard, pivot, motion, batch,
                                               torch.full((b,), q, device=fg.device))
            losses.update(occupancy)
            weights.update({k: c.w_occupancy for k in occupancy})
        total = sum(weights[k] * losses[k] for k in weights)
        with torch.no_grad():
            pred_fg = out.mask_logit > 0
            inter = (pred_fg & (fg > 0.5)).sum()
            union = (pred_fg | (fg > 0.5)).sum().clamp_min(1)
            losses["mask_iou"] = inter.float() / union.float()
        return {"loss": total, **losses}

    def _union_forward(self, batch: dict) -> dict[str, torch.Tensor]:
        """Stage 3: the occupancy losses of unions of each item's first ``views_used`` views,
        built as at inference (predicted foreground and parts, votes from predicted pixels)."""
        with torch.no_grad():
            out = self.lift(batch["rgb"])
            point_weights, hard = self._foreground_and_parts(out)  # (B, Q, HW), (B, Q, HW, P)
            b, q, _, h, w = out.nocs.shape
            used = batch["views_used"].to(torch.int64).clamp(1, q)
            valid = (torch.arange(q, device=used.device)[None] < used[:, None]).to(point_weights.dtype)
            point_weights = point_weights * valid[..., None]
            pivot, motion = aggregate_votes(out.pivot, out.motion, out.confidence,
                                            point_weights.reshape(b, q, h, w))
        # (stage 1's outputs carry no graph: only stage 2 learns here)
        losses = self._occupancy_losses(out, point_weights, hard, pivot, motion, batch, used)
        total = self.config.w_occupancy * sum(losses.values())
        return {"loss": total, **losses}

    def _occupancy_losses(self, out: Stage1Output, point_weights: torch.Tensor, hard: torch.Tensor,
                          pivot: torch.Tensor, motion: torch.Tensor, batch: dict,
                          view_counts: torch.Tensor) -> dict[str, torch.Tensor]:
        """occ_canonical (and occ_posed) BCE of stage 2 on the union of the views' predicted
        foreground points (B, Q, HW) with hard parts (B, Q, HW, P); view_counts (B,)."""
        c = self.config
        b, q, _, h, w = out.nocs.shape
        losses = {}
        hard_canonical = self.canonical_points(out, hard, pivot, motion)  # (B, Q, HW, 3)
        features = out.features.flatten(-2).transpose(-1, -2).flatten(1, 2)  # (B, QHW, C)
        flat_w = point_weights.flatten(1, 2)
        views = torch.arange(q, device=flat_w.device).repeat_interleave(h * w)[None].expand(b, -1)
        canonical_items = slice(0, b)
        if c.posed_targets:
            posed_items = slice(0, b)
            if c.stage2_split and b > 1:
                canonical_items, posed_items = slice(0, b // 2), slice(b // 2, b)
            # network re-posing: the union, moved to the first view's articulation
            first = part_motions(self.kinematics, joint_motions(self.kinematics, pivot[posed_items, 0],
                                                                motion[posed_items, 0]))
            posed = apply_part_motions(first[:, None], hard_canonical[posed_items], hard[posed_items])
            grid = self.grid(posed.flatten(1, 2), flat_w[posed_items], features[posed_items],
                             views[posed_items], view_counts[posed_items])
            logits = self.occupancy_logits(grid, batch["occ_posed_points"][posed_items])
            losses["occ_posed"] = L.occupancy_loss(logits, batch["occ_posed_labels"][posed_items])
        grid = self.grid(hard_canonical[canonical_items].flatten(1, 2), flat_w[canonical_items],
                         features[canonical_items], views[canonical_items], view_counts[canonical_items])
        logits = self.occupancy_logits(grid, batch["occ_canonical_points"][canonical_items])
        losses["occ_canonical"] = L.occupancy_loss(logits, batch["occ_canonical_labels"][canonical_items])
        return losses

    def _canonical_frame_pivots(self, pivot: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
        """Per-view pivots (B, Q, J, 3) moved back by their parent part's motion (identity for
        joints on the base), so that they agree across articulations."""
        if all(p == 1 for p in self.kinematics.parents):
            return pivot
        parents = part_motions(self.kinematics, joint_motions(self.kinematics, pivot, motion))
        undo = rigid_inverse(parents)
        out = []
        for k, parent in enumerate(self.kinematics.parents):
            m = undo[..., parent - 1, :, :]
            out.append((m[..., :3, :3] @ pivot[..., k, :, None])[..., 0] + m[..., :3, 3])
        return torch.stack(out, dim=-2)

    def _foreground_and_parts(self, out: Stage1Output) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, Q, HW) predicted foreground weights (sigmoid > mask_threshold) and (B, Q, HW, P)
        one-hot argmax parts among the object's parts."""
        fg = (torch.sigmoid(out.mask_logit) > self.config.mask_threshold).flatten(-2).to(out.nocs.dtype)
        ids = out.part_logits[:, :, 1:].argmax(dim=2).flatten(-2) + 1
        return fg, part_weights_from_ids(ids, self.config.num_parts, out.nocs.dtype)

    # ------------------------------------------------------------------ inference
    @torch.no_grad()
    def infer(self, rgb: torch.Tensor, masks: torch.Tensor | None = None) -> Inference:
        """Stage 1 + aggregation for one object: rgb (Q, 3, H, W) in [0, 1] at the network's
        image size; masks (Q, H, W) in {0, 1} to use instead of the predicted foreground."""
        out = self.lift(rgb[None]).reshape(rgb.shape[0])
        q, _, h, w = out.nocs.shape
        fg = torch.sigmoid(out.mask_logit) > self.config.mask_threshold
        if masks is not None:
            if masks.shape != fg.shape:
                raise ValueError(f"expected masks of shape {tuple(fg.shape)}, got {tuple(masks.shape)}")
            fg = masks > 0.5
        pivot, motion = aggregate_votes(out.pivot, out.motion, out.confidence, fg.to(rgb.dtype))
        ids = out.part_logits[:, 1:].argmax(dim=1) + 1  # (Q, H, W)
        weights = part_weights_from_ids(ids.flatten(-2), self.config.num_parts, rgb.dtype)
        canonical = self.canonical_points(out, weights, pivot, motion)
        keep = fg.flatten(-2)
        views = torch.arange(q, device=rgb.device)[:, None].expand(q, h * w)
        joints = canonical_joints(self.kinematics, pivot, motion, self.axis_prior)
        return Inference(out, fg, canonical[keep], ids.flatten(-2)[keep], views[keep],
                         out.features.flatten(-2).transpose(-1, -2)[keep], pivot, motion, joints)

    @torch.no_grad()
    def occupancy_function(self, points: torch.Tensor, features: torch.Tensor, views: torch.Tensor | None = None,
                           num_views: int | None = None):
        """A callable ``queries (M, 3) -> probabilities (M,)`` for the cloud ``points`` (N, 3) with
        ``features`` (N, C), from ``views`` (N,) of ``num_views`` input views (None: one view;
        the grid is built and encoded once)."""
        counts = None
        if views is not None:
            views = torch.as_tensor(views, dtype=torch.int64)[None]
            counts = torch.tensor([num_views if num_views is not None else int(views.max()) + 1])
        grid = self.grid(points[None], torch.ones_like(points[None, :, 0]), features[None], views, counts)
        scales = self.stage2.encode(grid)

        @torch.no_grad()
        def probabilities(queries: torch.Tensor) -> torch.Tensor:
            chunks = [torch.sigmoid(self.stage2.decode(scales, chunk[None])[0])
                      for chunk in torch.split(queries, self.config.query_chunk)]
            return torch.cat(chunks) if chunks else queries.new_zeros(0)
        return probabilities

    def reconstruct(self, views: list[dict], **kwargs):
        """The benchmark's entry: see :func:`strobenet.reconstruction.reconstruct`."""
        from strobenet.reconstruction import reconstruct

        return reconstruct(self, views, **kwargs)
