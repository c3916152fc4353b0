"""Stage 1: the per-view 2D network (SegNet-style encoder-decoder with skip connections).

One network, weights shared across views. Each encoder level is ``convs_per_level`` 3x3
conv + norm + ReLU layers followed by a 2x max-pool whose indices the matching decoder
level uses to unpool (SegNet); the decoder also concatenates the encoder's activations of
the same level (skip connections). A 1x1 conv gives all heads at full resolution:

- ``nocs`` (3): NOCS coordinates, squashed into the category's posed volume
  (``low + (high - low) * sigmoid``) so every articulation can be represented;
- ``mask`` (1): foreground logit;
- ``parts`` (P + 1): part logits, 0 = background;
- per joint ``pivot`` (3, NOCS frame, around the cube centre), ``motion`` (3: axis * angle
  for revolute, axis * displacement for prismatic, NOCS units) and ``confidence`` (1, logit);
- ``features`` (C): unsupervised features for stage 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from strobenet.config import StrobeNetConfig

#: Groups of GroupNorm when ``norm = "group"`` (fewer when a layer has fewer channels).
NORM_GROUPS = 8


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "group":
        return nn.GroupNorm(min(NORM_GROUPS, channels), channels)
    return nn.Identity()


def _conv_block(cin: int, cout: int, count: int, norm: str) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(count):
        layers += [nn.Conv2d(cin if i == 0 else cout, cout, 3, padding=1, bias=norm == "none"),
                   _norm(norm, cout), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


@dataclass
class Stage1Output:
    """Per-view predictions; B items x Q views flattened or not, H x W pixels (full resolution).

    nocs (..., 3, H, W) NOCS frame; mask_logit (..., H, W); part_logits (..., P + 1, H, W);
    pivot, motion (..., J, 3, H, W) NOCS frame; confidence (..., J, H, W) logits;
    features (..., C, H, W); naocs (..., 3, H, W) canonical articulation, or None without a
    NAOCS head.
    """

    nocs: torch.Tensor
    mask_logit: torch.Tensor
    part_logits: torch.Tensor
    pivot: torch.Tensor
    motion: torch.Tensor
    confidence: torch.Tensor
    features: torch.Tensor
    naocs: torch.Tensor | None = None

    def reshape(self, *lead: int) -> Stage1Output:
        """The same predictions with the leading (image) dimension reshaped to ``lead``."""
        def r(t: torch.Tensor, trailing: int) -> torch.Tensor:
            return t.reshape(*lead, *t.shape[t.dim() - trailing:])
        return Stage1Output(r(self.nocs, 3), r(self.mask_logit, 2), r(self.part_logits, 3), r(self.pivot, 4),
                            r(self.motion, 4), r(self.confidence, 3), r(self.features, 3),
                            None if self.naocs is None else r(self.naocs, 3))


class SegNet(nn.Module):
    """images (N, 3, H, W) float in [0, 1] -> :class:`Stage1Output` with leading dim N."""

    def __init__(self, config: StrobeNetConfig):
        super().__init__()
        self.config = config
        widths, count, norm = config.widths, config.convs_per_level, config.norm
        self.encoders = nn.ModuleList()
        cin = 3
        for w in widths:
            self.encoders.append(_conv_block(cin, w, count, norm))
            cin = w
        # decoder level i (deepest first): a 1x1 conv maps level i+1's channels to widths[i], the
        # encoder's pooling indices unpool them (SegNet), then the skip is concatenated and fused
        self.ups = nn.ModuleList(nn.Conv2d(widths[i + 1], widths[i], 1, bias=False)
                                 for i in range(len(widths) - 2, -1, -1))
        self.decoders = nn.ModuleList(_conv_block(2 * widths[i], widths[i], count, norm)
                                      for i in range(len(widths) - 2, -1, -1))
        self.head = nn.Conv2d(widths[0], sum(config.head_channels.values()), 1)
        for name, (low, high) in (("nocs", config.category.posed_volume), ("naocs", config.category.canonical_volume)):
            self.register_buffer(f"{name}_low", torch.tensor(low, dtype=torch.float32), persistent=False)
            self.register_buffer(f"{name}_high", torch.tensor(high, dtype=torch.float32), persistent=False)

    def forward(self, images: torch.Tensor) -> Stage1Output:
        if images.dim() != 4 or images.shape[1] != 3:
            raise ValueError(f"expected images of shape (N, 3, H, W), got {tuple(images.shape)}")
        x = images
        skips, indices, sizes = [], [], []
        for level, encoder in enumerate(self.encoders):
            x = encoder(x)
            if level < len(self.encoders) - 1:
                skips.append(x)
                sizes.append(x.shape[-2:])
                x, idx = F.max_pool2d(x, 2, return_indices=True)
                indices.append(idx)
        for up, decoder in zip(self.ups, self.decoders, strict=True):
            skip, idx, size = skips.pop(), indices.pop(), sizes.pop()
            x = F.max_unpool2d(up(x), idx, 2, output_size=size)
            x = decoder(torch.cat([x, skip], dim=1))
        return self.split_heads(self.head(x))

    def split_heads(self, out: torch.Tensor) -> Stage1Output:
        """(N, sum(head_channels), H, W) -> :class:`Stage1Output`."""
        n, _, h, w = out.shape
        sizes = self.config.head_channels
        heads = dict(zip(sizes, torch.split(out, list(sizes.values()), dim=1), strict=True))
        joints = heads["joints"].reshape(n, self.config.num_joints, 7, h, w)
        centre = torch.tensor([0.5, 0.5, 0.5], dtype=out.dtype, device=out.device).view(1, 1, 3, 1, 1)
        return Stage1Output(
            nocs=self._squash(heads["nocs"], "nocs"),
            mask_logit=heads["mask"][:, 0],
            part_logits=heads["parts"],
            pivot=joints[:, :, 0:3] + centre,
            motion=joints[:, :, 3:6],
            confidence=joints[:, :, 6],
            features=heads["features"],
            naocs=self._squash(heads["naocs"], "naocs") if "naocs" in heads else None,
        )

    def _squash(self, logits: torch.Tensor, volume: str) -> torch.Tensor:
        """(N, 3, H, W) logits -> points inside the ``volume``'s box (nocs: posed, naocs: canonical)."""
        low, high = (getattr(self, f"{volume}_{end}").view(1, 3, 1, 1) for end in ("low", "high"))
        return low + (high - low) * torch.sigmoid(logits)
