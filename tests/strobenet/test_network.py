import pytest
import torch

from strobenet.network import SegNet
from tests.strobenet.conftest import tiny_config


@pytest.mark.parametrize("size", [(24, 32), (27, 35)])  # odd sizes unpool back to the input size
def test_heads_have_the_documented_shapes_and_nocs_range(laptop_spec, size):
    config = tiny_config(laptop_spec, image_size=size, widths=(4, 8, 8))
    out = SegNet(config)(torch.rand(3, 3, *size))
    h, w = size
    p, j, c = config.num_parts, config.num_joints, config.feature_channels
    assert out.nocs.shape == (3, 3, h, w)
    assert out.mask_logit.shape == (3, h, w)
    assert out.part_logits.shape == (3, p + 1, h, w)
    assert out.pivot.shape == out.motion.shape == (3, j, 3, h, w)
    assert out.confidence.shape == (3, j, h, w)
    assert out.features.shape == (3, c, h, w)
    low, high = (torch.tensor(v) for v in laptop_spec.posed_volume)
    assert (out.nocs >= low.view(1, 3, 1, 1)).all() and (out.nocs <= high.view(1, 3, 1, 1)).all()


def test_every_head_channel_receives_gradient(laptop_spec):
    net = SegNet(tiny_config(laptop_spec))
    out = net(torch.rand(2, 3, 24, 32))
    total = sum(t.pow(2).mean() for t in (out.nocs, out.mask_logit, out.part_logits, out.pivot, out.motion,
                                          out.confidence, out.features))
    total.backward()
    per_channel = net.head.weight.grad.abs().sum(dim=(1, 2, 3))
    assert per_channel.shape[0] == sum(net.config.head_channels.values())
    assert (per_channel > 0).all()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in net.parameters())


def test_bad_input_shape_is_refused(laptop_spec):
    with pytest.raises(ValueError, match=r"expected images of shape \(N, 3, H, W\)"):
        SegNet(tiny_config(laptop_spec))(torch.rand(2, 4, 24, 32))
