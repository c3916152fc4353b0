import pytest

from strobenet.config import Profile, StrobeNetConfig, load_strobenet_profile


def test_paper_profile_is_the_official_defaults(laptop_spec):
    paper = load_strobenet_profile("paper")
    config = paper.model_config(laptop_spec)
    assert config.image_size == (240, 320) and config.widths == (64, 128, 256, 512, 512)
    assert config.feature_channels == 64 and config.grid_resolution == 128
    assert (paper.lr, paper.betas, paper.batch_size) == (1e-4, (0.5, 0.9), 1)
    assert (paper.stage1_epochs, paper.end_to_end_epochs) == (30, 5)
    assert paper.schedule(940).stage1 == 30 * 940
    assert config.w_mask == 0.1 and config.w_occupancy == 0.1 and config.w_nocs == 1.0


@pytest.mark.parametrize("name", ["smoke", "cpu"])
def test_profiles_build_valid_configs(name, laptop_spec):
    profile = load_strobenet_profile(name)
    config = profile.model_config(laptop_spec)
    assert StrobeNetConfig.from_dict(config.to_dict()) == config
    assert profile.schedule(100).stage1 > 0 and profile.schedule(100).end_to_end > 0


def test_config_and_profile_errors(laptop_spec):
    with pytest.raises(ValueError, match="Unknown strobenet profile 'gpu'. Valid values are: cpu, paper, smoke"):
        load_strobenet_profile("gpu")
    with pytest.raises(ValueError, match="unknown \\[model\\] field"):
        Profile("x", model={"width": 3}, stage1_steps=1, end_to_end_steps=1).model_config(laptop_spec)
    with pytest.raises(ValueError, match="exactly one of stage1_steps, stage1_epochs"):
        Profile("x", end_to_end_steps=1)
    with pytest.raises(ValueError, match="Unknown calibrate_criterion 'cd'. Valid values are: fscore, iou"):
        Profile("x", stage1_steps=1, end_to_end_steps=1, calibrate_criterion="cd")
    with pytest.raises(ValueError, match=r"mesh_part_thresholds must give one level in \(0, 1\) per part \(2: base, lid\)"):
        StrobeNetConfig(laptop_spec, mesh_part_thresholds=(0.4,))
    with pytest.raises(ValueError, match="mesh_part_thresholds"):
        StrobeNetConfig(laptop_spec, mesh_part_thresholds=(0.4, 1.0))
    with pytest.raises(ValueError, match="Unknown part_pixels 'parts'. Valid values are: image, object, both"):
        StrobeNetConfig(laptop_spec, part_pixels="parts")
    config = StrobeNetConfig(laptop_spec, mesh_part_thresholds=(0.4, 0.35))
    assert StrobeNetConfig.from_dict(config.to_dict()) == config  # saved and loaded with the model
    with pytest.raises(ValueError, match="Unknown norm"):
        StrobeNetConfig(laptop_spec, norm="layer")
    with pytest.raises(ValueError, match="image_size"):
        StrobeNetConfig(laptop_spec, image_size=(8, 8))
