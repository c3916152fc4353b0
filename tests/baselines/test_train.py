"""``python -m baselines.train`` / ``baselines.cli train``: end to end on CPU, profiles, errors."""

import csv
import json
import re

import pytest
from click.testing import CliRunner

from baselines.cli import main
from baselines.train import OccNetProfile
from datagen.reader import open_dataset
from training.loop import load_checkpoint


def test_smoke_training_writes_a_resumable_checkpoint_with_its_provenance(smoke_run):
    data, out = smoke_run
    state = load_checkpoint(out / "checkpoint.pt")
    config = state["config"]
    assert state["step"] == 3 and config == json.loads((out / "config.json").read_text())
    assert config["method"] == "occnet-f" and config["model"]["num_views"] == 2
    assert config["profile"]["name"] == "smoke" and config["profile"]["points"] == 256
    dataset = open_dataset(data)
    assert config["data"]["config_hash"] == dataset.config_hash
    assert config["volume"] == [v.tolist() for v in dataset.volume("laptop", posed=True)]
    rows = list(csv.DictReader(open(out / "losses.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3] and {"loss", "accuracy", "iou"} <= set(rows[0])
    assert (out / "losses.png").exists()


def _train(data, out, *extra):
    return CliRunner().invoke(main, ["train", "--method", "occnet-f", "--data", str(data), "--category", "laptop",
                                     "--views", "2", "--profile", "smoke", "--out", str(out), "--no-progress", *extra])


def test_an_existing_run_needs_resume(smoke_run):
    data, out = smoke_run
    result = _train(data, out)
    assert result.exit_code == 2 and "pass --resume" in result.output
    result = _train(data, out, "--resume")
    assert result.exit_code == 0, result.output
    assert "3 steps" in result.output


def test_seed_option_overrides_the_profile_seed_everywhere_it_is_used(smoke_run, tmp_path):
    data, out = smoke_run
    result = _train(data, tmp_path / "seeded", "--seed", "5")
    assert result.exit_code == 0, result.output
    seeded = load_checkpoint(tmp_path / "seeded" / "checkpoint.pt")
    assert seeded["config"]["profile"]["seed"] == 5 and seeded["config"]["train"]["seed"] == 5
    default = load_checkpoint(out / "checkpoint.pt")
    assert default["config"]["train"]["seed"] == 0  # the smoke profile's
    assert any((a != b).any() for a, b in zip(seeded["model"].values(), default["model"].values(), strict=True))


def test_set_overrides_profile_fields_and_a_bad_one_exits_2(smoke_run, tmp_path):
    data, _ = smoke_run
    result = _train(data, tmp_path / "set", "--set", "steps=2", "--set", "lr=0.003")
    assert result.exit_code == 0, result.output
    config = load_checkpoint(tmp_path / "set" / "checkpoint.pt")["config"]
    assert config["profile"]["steps"] == 2 and config["profile"]["lr"] == 0.003 and "2 steps" in result.output
    bad = _train(data, tmp_path / "bad", "--set", "stepz=2")
    assert bad.exit_code == 2 and "unknown field(s) ['stepz'] in --set" in bad.output
    bad = _train(data, tmp_path / "bad", "--set", "steps=0")
    assert bad.exit_code == 2 and "steps must be >= 1" in bad.output
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("args, message", [
    (["--profile", "nope"], "Unknown occnet profile 'nope'. Valid values are: cpu, paper, smoke"),
    (["--category", "oven"], "Unknown category 'oven'"),
    (["--views", "5"], "num_views=5 > 4 images"),
    (["--method", "occnet-x"], "'occnet-x' is not one of 'occnet-c', 'occnet-f'"),
])
def test_bad_input_gets_one_line_and_exit_2(tiny_laptops, tmp_path, args, message):
    base = {"--method": "occnet-c", "--category": "laptop", "--views": "2", "--profile": "smoke"}
    base.update(dict(zip(args[::2], args[1::2], strict=True)))
    argv = ["train", "--data", str(tiny_laptops), "--out", str(tmp_path / "run"), "--no-progress"]
    for key, value in base.items():
        argv += [key, value]
    result = CliRunner().invoke(main, argv)
    assert result.exit_code == 2
    assert message in result.output


def test_the_shipped_profiles_load():
    profiles = {name: OccNetProfile.load(name) for name in ("smoke", "cpu", "paper")}
    assert profiles["paper"].points == 2048 and profiles["paper"].batch_size == 64
    assert profiles["paper"].mesh_resolution == 128 and profiles["paper"].image_size == (240, 320)
    assert profiles["cpu"].points == 2048 and profiles["paper"].lr == 1e-4  # OccNet's
    assert profiles["paper"].lr_schedule == "constant" and profiles["cpu"].lr_schedule == "cosine"
    assert all(p.mode == "stroboscope" for p in profiles.values())


def test_a_cosine_profile_trains_with_the_cosine_rate_and_records_it(tiny_laptops, tmp_path):
    from dataclasses import replace

    from baselines.train import OccNetRun, train_occnet
    from training.loop import TrainConfig

    profile = replace(OccNetProfile.load("smoke"), steps=4, lr=1e-3, lr_schedule="cosine", lr_final_fraction=0.1)
    result = train_occnet(OccNetRun("occnet-c", str(tiny_laptops), "laptop", 2, "smoke"), tmp_path / "run",
                          progress=False, profile=profile)
    state = load_checkpoint(result.checkpoint)
    assert state["config"]["train"]["lr_schedule"] == "cosine" and state["config"]["profile"]["lr_schedule"] == "cosine"
    expected = TrainConfig(steps=4, lr=1e-3, lr_schedule="cosine", lr_final_fraction=0.1).lr_at(3)
    assert expected == pytest.approx(1e-4) and state["optimizer"]["param_groups"][0]["lr"] == pytest.approx(expected)


@pytest.mark.parametrize("field, value, message", [
    ("lr_schedule", "linear", "Unknown lr_schedule 'linear'. Valid values are: constant, cosine"),
    ("lr_final_fraction", 0.0, "lr_final_fraction must be in (0, 1], got 0.0"),
])
def test_a_bad_schedule_is_refused(field, value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        OccNetProfile(**{field: value})


def test_a_profile_with_an_unknown_field_is_refused(tmp_path, monkeypatch):
    (tmp_path / "profiles" / "occnet").mkdir(parents=True)
    (tmp_path / "profiles" / "occnet" / "typo.toml").write_text("steps = 3\nbatch = 2\n")
    monkeypatch.setenv("STROBENET_MANIFESTS", str(tmp_path))
    with pytest.raises(ValueError, match=r"occnet profile 'typo': unknown field\(s\) \['batch'\]"):
        OccNetProfile.load("typo")
