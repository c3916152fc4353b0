"""Stage 2: IF-Net (Chibane et al. 2020) on the aggregated, feature-carrying point cloud.

- :func:`voxelize`: the union of every view's points (any number of views, any order: a sum)
  is averaged into an R^3 grid over an axis-aligned box of the NOCS frame: channel 0 is the
  point occupancy (1 where a voxel holds a point) or, with view indices, the views' support
  (the share of the input views with a point in the voxel: a stray point of one view out of six
  weighs 1/6, a surface every view sees 1), channels 1..C the mean stage-1 feature of the
  voxel's points.
- :class:`IFNet`: a multi-scale 3D CNN over the grid; at each scale (the input grid
  included) features are sampled trilinearly at the query point and at 6 points offset along
  +-x, +-y, +-z; all of them, concatenated with the query xyz, go through a per-point MLP to
  an occupancy logit.

Grid layout: ``grid[b, c, i, j, k]`` is the voxel at x index i, y index j, z index k;
voxel i spans ``[low + i s, low + (i + 1) s)`` per axis (s = extent / R).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from strobenet.config import StrobeNetConfig


def voxelize(points: torch.Tensor, weights: torch.Tensor, features: torch.Tensor | None,
             box: tuple, resolution: int, offsets: bool = False, views: torch.Tensor | None = None,
             view_counts: torch.Tensor | None = None) -> torch.Tensor:
    """Average point features into a grid.

    points (B, N, 3) NOCS frame; weights (B, N) in {0, 1} (0 = not a point, e.g. background
    pixels); features (B, N, C) or None; box ((x, y, z) low, (x, y, z) high); R = resolution.
    views (B, N) int64, the view of each point, and view_counts (B,) the number of input views of
    each item (a view without points still counts): channel 0 becomes the share of the views
    with a point in the voxel instead of 0/1.
    Returns (B, 1 + C (+ 3), R, R, R) float: occupancy or support, then mean features (0 in empty voxels),
    then with ``offsets`` the mean position of the voxel's points relative to its centre, in
    voxels (-0.5..0.5): the sub-voxel place of a surface thinner than a voxel.
    Points outside the box are dropped. Differentiable with respect to ``features``.
    """
    b, n, _ = points.shape
    low = torch.as_tensor(box[0], dtype=points.dtype, device=points.device)
    high = torch.as_tensor(box[1], dtype=points.dtype, device=points.device)
    scaled = (points.detach() - low) / (high - low) * resolution
    cell = scaled.floor().long()
    inside = ((cell >= 0) & (cell < resolution)).all(-1) & (weights > 0)
    cell = cell.clamp(0, resolution - 1)
    flat = (cell[..., 0] * resolution + cell[..., 1]) * resolution + cell[..., 2]
    flat = flat + torch.arange(b, device=points.device)[:, None] * resolution ** 3
    w = inside.to(points.dtype).reshape(-1)
    flat = flat.reshape(-1)
    count = points.new_zeros(b * resolution ** 3).index_add_(0, flat, w)
    if views is None:
        channels = [(count > 0).to(points.dtype)]
    else:
        q = int(views.max()) + 1 if views.numel() else 1
        seen = points.new_zeros(b * resolution ** 3 * q).index_add_(0, flat * q + views.reshape(-1), w)
        distinct = (seen.reshape(-1, q) > 0).sum(-1).to(points.dtype).reshape(b, -1)
        counts = view_counts.to(points.dtype).clamp_min(1.0)[:, None]
        channels = [(distinct / counts).reshape(-1)]
    if features is not None and features.shape[-1] > 0:
        c = features.shape[-1]
        summed = features.new_zeros(b * resolution ** 3, c).index_add_(0, flat, features.reshape(-1, c) * w[:, None])
        mean = summed / count.clamp_min(1.0)[:, None]
        channels += list(mean.unbind(-1))
    if offsets:
        within = (scaled - cell.to(scaled.dtype) - 0.5).reshape(-1, 3) * w[:, None]
        summed = within.new_zeros(b * resolution ** 3, 3).index_add_(0, flat, within)
        channels += list((summed / count.clamp_min(1.0)[:, None]).unbind(-1))
    grid = torch.stack(channels, dim=-1).reshape(b, resolution, resolution, resolution, -1)
    return grid.permute(0, 4, 1, 2, 3).contiguous()


def to_grid_coords(points: torch.Tensor, box: tuple) -> torch.Tensor:
    """NOCS points (..., 3) -> grid_sample coordinates (..., 3) in [-1, 1] over ``box``, ordered
    (z, y, x) because grid_sample's last coordinate indexes the grid's last dimension."""
    low = torch.as_tensor(box[0], dtype=points.dtype, device=points.device)
    high = torch.as_tensor(box[1], dtype=points.dtype, device=points.device)
    return (2.0 * (points - low) / (high - low) - 1.0).flip(-1)


class IFNet(nn.Module):
    """grid (B, 1 + C (+ 3 offsets), R, R, R) and query points (B, M, 3) NOCS frame -> logits (B, M)."""

    def __init__(self, config: StrobeNetConfig):
        super().__init__()
        self.config = config
        cin = self.input_channels
        widths = config.ifnet_widths
        self.blocks = nn.ModuleList()
        for i, w in enumerate(widths):
            if i == 0:
                layers = [nn.Conv3d(cin, w, 3, padding=1), nn.ReLU(inplace=True), nn.BatchNorm3d(w)]
            else:
                layers = [nn.Conv3d(widths[i - 1], w, 3, padding=1), nn.ReLU(inplace=True),
                          nn.Conv3d(w, w, 3, padding=1), nn.ReLU(inplace=True), nn.BatchNorm3d(w)]
            self.blocks.append(nn.Sequential(*layers))
        d = config.neighbour_offset
        offsets = [[0.0, 0.0, 0.0]]
        for axis in range(3):
            for sign in (-1.0, 1.0):
                o = [0.0, 0.0, 0.0]
                o[axis] = sign * d
                offsets.append(o)
        self.register_buffer("offsets", torch.tensor(offsets), persistent=False)  # (7, 3) grid units
        feature_size = (cin + sum(widths)) * len(offsets) + 3
        hidden = config.decoder_hidden
        sizes = [feature_size, *hidden]
        self.decoder = nn.ModuleList(nn.Conv1d(a, b, 1) for a, b in zip(sizes[:-1], sizes[1:], strict=True))
        self.out = nn.Conv1d(sizes[-1], 1, 1)

    @property
    def input_channels(self) -> int:
        c = self.config
        return 1 + (c.feature_channels if c.local_features else 0) + (3 if c.voxel_offsets else 0)

    def encode(self, grid: torch.Tensor) -> list[torch.Tensor]:
        """The feature grids of every scale, the input first."""
        scales = [grid]
        x = grid
        for i, block in enumerate(self.blocks):
            if i > 0:
                x = F.max_pool3d(x, 2)
            x = block(x)
            scales.append(x)
        return scales

    def decode(self, scales: list[torch.Tensor], points: torch.Tensor) -> torch.Tensor:
        """Occupancy logits (B, M) at ``points`` (B, M, 3) NOCS frame."""
        b, m, _ = points.shape
        coords = to_grid_coords(points, self.config.grid_box)  # (B, M, 3) zyx
        samples = coords[:, None, :, None, :] + self.offsets.flip(-1)[None, :, None, None, :]  # (B, 7, M, 1, 3)
        feats = [F.grid_sample(s, samples, mode="bilinear", padding_mode="zeros", align_corners=False)
                 for s in scales]  # each (B, c, 7, M, 1)
        x = torch.cat(feats, dim=1).reshape(b, -1, m)
        x = torch.cat([x, points.transpose(1, 2)], dim=1)
        for layer in self.decoder:
            x = F.relu(layer(x))
        return self.out(x)[:, 0]

    def forward(self, grid: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        return self.decode(self.encode(grid), points)
