"""Occupancy Networks (Mescheder et al. 2019) for a fixed number of views: OccNet-C and OccNet-F.

The network is OccNet's single-image model (``im2mesh/onet`` with the ``resnet18`` encoder
and ``cbatchnorm`` decoder), made multi-view as in the StrobeNet paper's baselines:

- **Encoder**: a ResNet-18 (``baselines.resnet``, torchvision's architecture) whose ``fc``
  maps the 512 pooled features to a code of ``c_dim`` = 256, applied to every view with
  shared weights; images are resized to ``image_size`` and normalised with ImageNet's
  mean/std (so ``--pretrained`` torchvision weights see what they were trained on).
- **Multi-view fusion: concatenated per-view codes** -> one linear layer (V * 256 -> 256),
  for V > 1 (V = 1 is plain OccNet). Chosen over stacking the V images as 3V input
  channels because (a) the views are unposed and show the object from unrelated
  directions, so pixels at one location in different views have nothing in common and
  early channel fusion has nothing to align; (b) the encoder stays a standard 3-channel
  ResNet-18, shared across views, so ImageNet weights load unchanged and the encoder
  costs the same per view for every V; (c) concatenation keeps the view order, which
  OccNet-F needs: its target is the articulation of the FIRST view, so the network must
  know which view is first (an order-free fusion such as averaging could not tell).
  The price is the paper's limitation: the fusion layer's width fixes V, and a model
  refuses any other number of views (:class:`ViewCountError`).
- **Decoder** (OccNet's ``DecoderCBatchNorm``): the query point (3 -> 256, linear), 5
  residual blocks of two (conditional batch norm -> ReLU -> linear 256 -> 256) whose
  batch-norm scale and shift are linear functions of the code, a final conditional
  batch norm -> ReLU -> linear to one occupancy logit. Initialised as OccNet does (the
  second linear of each block at zero, scales at 1, shifts at 0).

Targets (see ``baselines.methods.METHODS``): **OccNet-C** learns the canonical-articulation shape
(``occ_canonical_*`` of a :class:`datagen.reader.MultiViewDataset` item, padded NOCS cube);
**OccNet-F** the shape posed as in the first input view (``occ_posed_*``, which the reader
draws from the first view's pose; posed volume of the category). Loss: binary cross-entropy
with logits, averaged over the points and the batch (OccNet sums over points; with Adam
only the scale differs).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from baselines.methods import get_method
from baselines.resnet import IMAGENET_MEAN, IMAGENET_STD, ResNet, load_torchvision_weights, resnet18

#: Query points are shifted by the NOCS cube centre so the decoder sees coordinates around 0,
#: as in OccNet (its points lie in [-0.55, 0.55]^3).
NOCS_CENTER = 0.5
#: Smallest image side: ResNet-18 downsamples by 32, and 16 pixels still leave a 1x1 map.
MIN_IMAGE_SIZE = 16


@dataclass(frozen=True)
class OccNetConfig:
    """method: a name of ``baselines.methods.METHODS``; num_views: V >= 1 input views, fixed at training time;
    image_size: (height, width) pixels every view is resized to before the encoder;
    c_dim: code width (256 in OccNet); hidden: decoder width (256); blocks: decoder residual
    blocks (5)."""

    method: str
    num_views: int
    image_size: tuple[int, int] = (240, 320)
    c_dim: int = 256
    hidden: int = 256
    blocks: int = 5

    def __post_init__(self) -> None:
        get_method(self.method)
        if isinstance(self.num_views, bool) or not isinstance(self.num_views, int) or self.num_views < 1:
            raise ValueError(f"num_views must be an integer >= 1, got {self.num_views!r}")
        size = tuple(self.image_size)
        if len(size) != 2 or min(size) < MIN_IMAGE_SIZE:
            raise ValueError(f"image_size must be (height, width) with both >= {MIN_IMAGE_SIZE} pixels, "
                             f"got {self.image_size!r}")
        object.__setattr__(self, "image_size", (int(size[0]), int(size[1])))
        for name in ("c_dim", "hidden", "blocks"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")

    @property
    def target(self) -> str:
        return get_method(self.method).target

    def to_dict(self) -> dict:
        data = asdict(self)
        data["image_size"] = list(self.image_size)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> OccNetConfig:
        data = dict(data)
        data["image_size"] = tuple(data.get("image_size", cls.image_size))
        return cls(**data)


class ViewCountError(ValueError):
    """A model trained for V views was given another number of views."""


# ------------------------------------------------------------------ decoder
# OccNet writes these layers as 1x1 Conv1d on (B, F, N); here they are nn.Linear on
# (B, N, F) and batch norm on (B*N, F) -- the same functions, about 1.5-2x faster on CPU
# (measured on 8 x 2048 points, forward + backward).
class CBatchNorm1d(nn.Module):
    """Batch norm over all points without own affine parameters; scale and shift come from the code.

    x: (B, N, F) features; c: (B, C) code -> (B, N, F).
    """

    def __init__(self, c_dim: int, f_dim: int):
        super().__init__()
        self.gamma = nn.Linear(c_dim, f_dim)
        self.beta = nn.Linear(c_dim, f_dim)
        self.bn = nn.BatchNorm1d(f_dim, affine=False)
        nn.init.zeros_(self.gamma.weight)
        nn.init.ones_(self.gamma.bias)
        nn.init.zeros_(self.beta.weight)
        nn.init.zeros_(self.beta.bias)

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        B, N, F_ = x.shape
        normed = self.bn(x.reshape(B * N, F_)).view(B, N, F_)
        return self.gamma(c).unsqueeze(1) * normed + self.beta(c).unsqueeze(1)


class CResnetBlock(nn.Module):
    """(CBN -> ReLU -> linear) twice, plus the identity; the second linear starts at zero."""

    def __init__(self, c_dim: int, size: int):
        super().__init__()
        self.bn_0 = CBatchNorm1d(c_dim, size)
        self.bn_1 = CBatchNorm1d(c_dim, size)
        self.fc_0 = nn.Linear(size, size)
        self.fc_1 = nn.Linear(size, size)
        nn.init.zeros_(self.fc_1.weight)

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        net = self.fc_0(F.relu(self.bn_0(x, c)))
        return x + self.fc_1(F.relu(self.bn_1(net, c)))


class DecoderCBatchNorm(nn.Module):
    """OccNet's decoder: points (B, N, 3) and code (B, C) -> occupancy logits (B, N)."""

    def __init__(self, c_dim: int = 256, hidden: int = 256, blocks: int = 5, dim: int = 3):
        super().__init__()
        self.fc_p = nn.Linear(dim, hidden)
        self.blocks = nn.ModuleList(CResnetBlock(c_dim, hidden) for _ in range(blocks))
        self.bn = CBatchNorm1d(c_dim, hidden)
        self.fc_out = nn.Linear(hidden, 1)

    def forward(self, points: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        net = self.fc_p(points)
        for block in self.blocks:
            net = block(net, c)
        return self.fc_out(F.relu(self.bn(net, c))).squeeze(-1)


# ------------------------------------------------------------------ encoder
class ImageEncoder(nn.Module):
    """ResNet-18 with a ``c_dim``-wide ``fc``: images (B, 3, H, W) in [0, 1] -> codes (B, c_dim)."""

    def __init__(self, c_dim: int = 256, image_size: tuple[int, int] = (240, 320)):
        super().__init__()
        self.image_size = tuple(image_size)
        self.backbone: ResNet = resnet18(num_classes=c_dim)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        if tuple(images.shape[-2:]) != self.image_size:
            images = F.interpolate(images, size=self.image_size, mode="bilinear", align_corners=False,
                                   antialias=True)
        return self.backbone((images - self.mean) / self.std)


# ------------------------------------------------------------------ model
class OccNet(nn.Module):
    """OccNet-C / OccNet-F for ``config.num_views`` views (see the module docstring).

    ``forward(batch)`` is the training step of ``training.loop.train``: batch["rgb"]
    (B, V, 3, H, W) float32 in [0, 1] and the target occupancy of :meth:`targets`; returns
    {"loss": BCE, "accuracy", "iou"} (the last two on the training points, probability 0.5).
    """

    def __init__(self, config: OccNetConfig, pretrained: str | None = None):
        super().__init__()
        self.config = config
        self.num_views = config.num_views
        self.target = config.target
        self.encoder = ImageEncoder(config.c_dim, config.image_size)
        if pretrained is not None:
            load_torchvision_weights(self.encoder.backbone, pretrained)
        self.fuse = nn.Linear(config.num_views * config.c_dim, config.c_dim) if config.num_views > 1 else nn.Identity()
        self.decoder = DecoderCBatchNorm(config.c_dim, config.hidden, config.blocks)

    def check_views(self, count: int) -> None:
        if count != self.num_views:
            raise ViewCountError(f"trained for {self.num_views} views, got {count}; OccNet baselines cannot change "
                                 "the number of views")

    def encode(self, rgb: torch.Tensor) -> torch.Tensor:
        """rgb (B, V, 3, H, W) float in [0, 1], views in input order -> code (B, c_dim)."""
        if rgb.ndim != 5 or rgb.shape[2] != 3:
            raise ValueError(f"expected rgb of shape (B, V, 3, H, W), got {tuple(rgb.shape)}")
        self.check_views(rgb.shape[1])
        B, V = rgb.shape[:2]
        codes = self.encoder(rgb.flatten(0, 1)).view(B, V * self.config.c_dim)
        return self.fuse(codes)

    def decode(self, points: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
        """points (B, N, 3) NOCS frame, code (B, c_dim) -> occupancy logits (B, N)."""
        if points.ndim != 3 or points.shape[2] != 3:
            raise ValueError(f"expected points of shape (B, N, 3), got {tuple(points.shape)}")
        return self.decoder(points - NOCS_CENTER, code)

    def targets(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """(points (B, N, 3), labels (B, N) in {0, 1}) that supervise this variant: the canonical
        occupancy for OccNet-C, the first view's posed occupancy for OccNet-F (NOCS frame)."""
        return batch[f"occ_{self.target}_points"], batch[f"occ_{self.target}_labels"]

    def forward(self, batch: dict) -> dict[str, torch.Tensor]:
        points, labels = self.targets(batch)
        logits = self.decode(points, self.encode(batch["rgb"]))
        loss = F.binary_cross_entropy_with_logits(logits, labels)
        with torch.no_grad():
            predicted, truth = logits > 0, labels > 0.5
            union = (predicted | truth).sum().clamp(min=1)
            metrics = {"accuracy": (predicted == truth).float().mean(), "iou": (predicted & truth).sum() / union}
        return {"loss": loss, **metrics}
