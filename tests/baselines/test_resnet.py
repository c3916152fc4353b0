"""ResNet-18 against torchvision's architecture (key names, shapes, parameter count) and weight loading."""

import pytest
import torch

from baselines.resnet import load_torchvision_weights, resnet18

#: torchvision.models.resnet18(): 11,689,512 parameters with the 1000-class fc.
TORCHVISION_RESNET18_PARAMETERS = 11_689_512
BN = ("weight", "bias", "running_mean", "running_var", "num_batches_tracked")


def torchvision_resnet18_shapes() -> dict[str, tuple]:
    """Every state_dict key of torchvision's resnet18 and its shape, written out from its architecture."""
    shapes = {"conv1.weight": (64, 3, 7, 7)}
    shapes.update({f"bn1.{k}": () if k == "num_batches_tracked" else (64,) for k in BN})
    in_planes = 64
    for stage, planes in enumerate((64, 128, 256, 512), start=1):
        for block in range(2):
            prefix = f"layer{stage}.{block}"
            first_in = in_planes if block == 0 else planes
            for conv, bn, conv_in in (("conv1", "bn1", first_in), ("conv2", "bn2", planes)):
                shapes[f"{prefix}.{conv}.weight"] = (planes, conv_in, 3, 3)
                shapes.update({f"{prefix}.{bn}.{k}": () if k == "num_batches_tracked" else (planes,) for k in BN})
            if block == 0 and stage > 1:
                shapes[f"{prefix}.downsample.0.weight"] = (planes, in_planes, 1, 1)
                shapes.update({f"{prefix}.downsample.1.{k}": () if k == "num_batches_tracked" else (planes,)
                               for k in BN})
        in_planes = planes
    shapes["fc.weight"], shapes["fc.bias"] = (1000, 512), (1000,)
    return shapes


def test_state_dict_keys_shapes_and_parameter_count_match_torchvision():
    model = resnet18()
    expected = torchvision_resnet18_shapes()
    state = model.state_dict()
    assert len(expected) == 122
    assert list(state) == list(expected)  # same names in the same order
    assert {k: tuple(v.shape) for k, v in state.items()} == expected
    assert sum(p.numel() for p in model.parameters()) == TORCHVISION_RESNET18_PARAMETERS


def test_forward_shapes():
    model = resnet18(num_classes=256).eval()
    with torch.no_grad():
        assert model(torch.rand(2, 3, 24, 32)).shape == (2, 256)
        assert model.features(torch.rand(1, 3, 96, 128)).shape == (1, 512)


def test_torchvision_state_dict_loads_from_disk_without_its_fc(tmp_path):
    torch.manual_seed(1)
    imagenet = resnet18(num_classes=1000)  # stands in for torchvision's ImageNet weights
    torch.save(imagenet.state_dict(), tmp_path / "resnet18.pth")
    torch.manual_seed(2)
    encoder = resnet18(num_classes=256)
    fc_before = encoder.fc.weight.clone()
    load_torchvision_weights(encoder, tmp_path / "resnet18.pth")
    assert torch.equal(encoder.layer4[1].conv2.weight, imagenet.layer4[1].conv2.weight)
    assert torch.equal(encoder.bn1.running_var, imagenet.bn1.running_var)
    assert torch.equal(encoder.fc.weight, fc_before)


def test_bad_weights_are_refused_with_the_reason(tmp_path):
    state = resnet18().state_dict()
    del state["layer3.1.bn2.running_mean"]
    with pytest.raises(ValueError, match=r"missing keys \['layer3.1.bn2.running_mean'\]"):
        load_torchvision_weights(resnet18(256), state)
    state = resnet18().state_dict()
    state["conv1.weight"] = torch.zeros(64, 4, 7, 7)
    with pytest.raises(ValueError, match=r"conv1.weight: expected \(64, 3, 7, 7\), got \(64, 4, 7, 7\)"):
        load_torchvision_weights(resnet18(256), state)
    with pytest.raises(ValueError, match="do not exist"):
        load_torchvision_weights(resnet18(256), tmp_path / "nothing.pth")
    torch.save(resnet18(), tmp_path / "whole_model.pth")  # a pickled module, not a state dict
    with pytest.raises(ValueError, match="not a readable state dict"):
        load_torchvision_weights(resnet18(256), tmp_path / "whole_model.pth")
