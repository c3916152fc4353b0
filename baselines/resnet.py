"""ResNet-18 (He et al. 2016) with torchvision's architecture and parameter names.

torchvision cannot be installed beside this project's torch build, so the network is
written here, layer for layer as ``torchvision.models.resnet18``: a 7x7/2 stem, a 3x3/2
max-pool, four stages of two :class:`BasicBlock` (widths 64-128-256-512, stride 2 from
the second stage, 1x1 convolution + batch norm shortcut where the shape changes),
global average pooling and a linear classifier ``fc``. Its ``state_dict`` keys
(``conv1.weight``, ``layer2.0.downsample.1.running_mean``, ``fc.bias``, ...) and shapes
are torchvision's, so an ImageNet state dict saved with torchvision loads unchanged
(:func:`load_torchvision_weights`). Weight initialisation follows torchvision too
(Kaiming-normal fan-out convolutions, batch norm weight 1 / bias 0, default linear).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

#: Blocks per stage and stage widths of ResNet-18.
RESNET18_LAYERS = (2, 2, 2, 2)
RESNET18_WIDTHS = (64, 128, 256, 512)
#: Mean and std (per RGB channel, images in [0, 1]) that torchvision's ImageNet weights expect.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def _conv3x3(in_planes: int, out_planes: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(in_planes, out_planes, kernel_size=3, stride=stride, padding=1, bias=False)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with batch norm and an identity (or 1x1 projection) shortcut."""

    expansion = 1

    def __init__(self, in_planes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = _conv3x3(in_planes, planes, stride)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = _conv3x3(planes, planes)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet(nn.Module):
    """A ResNet of :class:`BasicBlock` stages; ``forward`` maps images (B, 3, H, W) to (B, num_classes).

    Any H, W >= 16 work (global average pooling); ``features`` stops before ``fc``.
    """

    def __init__(self, layers: tuple[int, ...] = RESNET18_LAYERS, widths: tuple[int, ...] = RESNET18_WIDTHS,
                 num_classes: int = 1000):
        super().__init__()
        if len(layers) != len(widths):
            raise ValueError(f"expected one width per stage, got {len(layers)} stages and {len(widths)} widths")
        self.in_planes = widths[0]
        self.conv1 = nn.Conv2d(3, widths[0], kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(widths[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        for i, (blocks, width) in enumerate(zip(layers, widths, strict=True)):
            setattr(self, f"layer{i + 1}", self._stage(width, blocks, stride=1 if i == 0 else 2))
        self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
        self.fc = nn.Linear(widths[-1] * BasicBlock.expansion, num_classes)
        self.num_stages = len(layers)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.constant_(m.weight, 1)
                nn.init.constant_(m.bias, 0)

    def _stage(self, planes: int, blocks: int, stride: int) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.in_planes != planes * BasicBlock.expansion:
            downsample = nn.Sequential(
                nn.Conv2d(self.in_planes, planes * BasicBlock.expansion, kernel_size=1, stride=stride, bias=False),
                nn.BatchNorm2d(planes * BasicBlock.expansion),
            )
        stage = [BasicBlock(self.in_planes, planes, stride, downsample)]
        self.in_planes = planes * BasicBlock.expansion
        stage += [BasicBlock(self.in_planes, planes) for _ in range(1, blocks)]
        return nn.Sequential(*stage)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """images (B, 3, H, W) -> pooled features (B, 512)."""
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        for i in range(self.num_stages):
            x = getattr(self, f"layer{i + 1}")(x)
        return torch.flatten(self.avgpool(x), 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.features(x))


def resnet18(num_classes: int = 1000) -> ResNet:
    """torchvision's ResNet-18, randomly initialised; ``num_classes`` sets the width of ``fc``."""
    return ResNet(RESNET18_LAYERS, RESNET18_WIDTHS, num_classes)


def load_torchvision_weights(model: ResNet, source: str | Path | dict, *, include_fc: bool = False) -> None:
    """Load a torchvision ResNet state dict (a ``.pth`` file or a dict) into ``model``.

    Every backbone tensor (all keys but ``fc.*``) must be present with torchvision's shape;
    ``fc.*`` is loaded only when ``include_fc`` (a 1000-class head does not fit a 256-d code).
    The file is read with ``weights_only=True``; a whole pickled model is refused.
    Raises ValueError naming missing, unexpected or mis-shaped keys.
    """
    if isinstance(source, dict):
        state, where = source, "the given state dict"
    else:
        path = Path(source)
        where = str(path)
        if not path.is_file():
            raise ValueError(f"pretrained weights {path} do not exist")
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as error:  # torch raises several types for unreadable files
            raise ValueError(f"{path}: not a readable state dict ({error}); save one with "
                             "torch.save(torchvision.models.resnet18(weights=...).state_dict(), PATH)") from error
        if not isinstance(state, dict):
            raise ValueError(f"{path}: expected a state dict (key -> tensor), got {type(state).__name__}")
    own = {k: v for k, v in model.state_dict().items() if include_fc or not k.startswith("fc.")}
    given = {k: v for k, v in state.items() if include_fc or not k.startswith("fc.")}
    missing = sorted(set(own) - set(given))
    unexpected = sorted(set(given) - set(own))
    if missing or unexpected:
        raise ValueError(f"{where}: not a torchvision resnet18 state dict; missing keys {missing[:5]}"
                         f"{' ...' if len(missing) > 5 else ''}, unexpected keys {unexpected[:5]}"
                         f"{' ...' if len(unexpected) > 5 else ''}")
    wrong = [f"{k}: expected {tuple(own[k].shape)}, got {tuple(given[k].shape)}"
             for k in own if tuple(own[k].shape) != tuple(given[k].shape)]
    if wrong:
        raise ValueError(f"{where}: tensors of the wrong shape: {'; '.join(wrong[:5])}")
    model.load_state_dict(given, strict=False)
