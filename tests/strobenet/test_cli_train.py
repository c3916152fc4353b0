import json

import pytest
import torch
from click.testing import CliRunner

from strobenet.api import load_model
from strobenet.cli import main
from strobenet.config import load_strobenet_profile
from training.loop import load_checkpoint


def test_smoke_run_writes_stages_model_and_config(smoke_run):
    for stage in ("stage1", "end_to_end"):
        assert (smoke_run / stage / "checkpoint.pt").is_file()
        assert (smoke_run / stage / "losses.csv").is_file() and (smoke_run / stage / "losses.png").is_file()
    run = json.loads((smoke_run / "run.json").read_text())
    assert run["profile"]["name"] == "smoke" and run["data"]["category"] == "laptop" and run["seed"] == 0
    profile = load_strobenet_profile("smoke")
    assert run["schedule"] == {"stage1": profile.stage1_steps, "end_to_end": profile.end_to_end_steps, "union": 0}
    assert not (smoke_run / "union").exists()
    assert load_checkpoint(smoke_run / "end_to_end" / "checkpoint.pt")["step"] == profile.end_to_end_steps
    model = load_model(smoke_run)
    assert model.config.category.name == "laptop" and model.config.image_size == (24, 32)
    torch.testing.assert_close(model.axis_prior, torch.tensor([[-1.0, 0.0, 0.0]]), atol=1e-4, rtol=0)


def test_train_cli_refuses_a_used_folder_and_resumes_a_finished_run(tiny_dataset, tmp_path):
    runner = CliRunner()
    args = ["train", "--data", str(tiny_dataset), "--category", "laptop", "--profile", "smoke", "--out",
            str(tmp_path / "run"), "--no-progress"]
    first = runner.invoke(main, args)
    assert first.exit_code == 0, first.output
    before = load_checkpoint(tmp_path / "run" / "model.pt")["model"]
    again = runner.invoke(main, args)
    assert again.exit_code == 2 and "--resume" in again.output
    resumed = runner.invoke(main, [*args, "--resume"])
    assert resumed.exit_code == 0, resumed.output
    after = load_checkpoint(tmp_path / "run" / "model.pt")["model"]
    assert all(torch.equal(before[k], after[k]) for k in before)  # a finished run stays as it was


@pytest.mark.parametrize("args, message", [
    (["--profile", "nope"], "Unknown strobenet profile 'nope'. Valid values are: cpu, paper, smoke"),
    (["--category", "oven"], "Unknown category 'oven' in this dataset. Valid values are: laptop"),
])
def test_train_cli_bad_input(tiny_dataset, tmp_path, args, message):
    base = {"--data": str(tiny_dataset), "--category": "laptop", "--profile": "smoke", "--out": str(tmp_path / "r")}
    for key, value in zip(args[::2], args[1::2], strict=True):
        base[key] = value
    result = CliRunner().invoke(main, ["train", *[x for kv in base.items() for x in kv], "--no-progress"])
    assert result.exit_code == 2
    assert message in result.output


def test_train_cli_missing_dataset(tmp_path):
    result = CliRunner().invoke(main, ["train", "--data", str(tmp_path), "--category", "laptop", "--out",
                                       str(tmp_path / "r")])
    assert result.exit_code == 2 and "manifest.json: not found" in result.output


def test_every_command_has_help_with_examples():
    runner = CliRunner()
    for command in ("train", "reconstruct", "evaluate", "perf"):
        result = runner.invoke(main, [command, "--help"])
        assert result.exit_code == 0 and "Examples:" in result.output


def test_ablations_are_known_by_name(tiny_dataset, tmp_path):
    from strobenet.train import ABLATIONS, train_strobenet

    assert set(ABLATIONS) == {"no-consistency", "no-local-features"}
    with pytest.raises(ValueError, match="Unknown ablation 'no-joints'. Valid values are: no-consistency"):
        train_strobenet(tiny_dataset, "laptop", 2, "smoke", tmp_path / "r", ablation="no-joints")


def test_set_overrides_profile_fields_and_records_them(tiny_dataset, tmp_path):
    base = ["train", "--data", str(tiny_dataset), "--category", "laptop", "--profile", "smoke", "--no-progress"]
    result = CliRunner().invoke(main, [*base, "--out", str(tmp_path / "run"), "--set", "stage1_steps=2",
                                       "--set", "end_to_end_steps=1", "--set", "model.voxel_offsets=true"])
    assert result.exit_code == 0, result.output
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["schedule"] == {"stage1": 2, "end_to_end": 1, "union": 0} and run["model"]["voxel_offsets"] is True
    assert run["profile_overrides"] == {"stage1_steps": 2, "end_to_end_steps": 1, "model.voxel_offsets": True}
    bad = CliRunner().invoke(main, [*base, "--out", str(tmp_path / "bad"), "--set", "bogus=1"])
    assert bad.exit_code == 2 and "unknown field 'bogus'" in bad.output
    bad = CliRunner().invoke(main, [*base, "--out", str(tmp_path / "bad"), "--set", "model.bogus=1"])
    assert bad.exit_code == 2 and "unknown [model] field(s) ['bogus']" in bad.output
    assert not (tmp_path / "bad").exists()  # refused before anything is written
    # the fit stands for `benchmark run --set` of the same fields (its settings hold them), not for the profile's
    from benchmark.adapters import with_assignments
    from datagen.categories import load_profile
    from strobenet.api import check_trained_as

    fit = dict(profile="smoke", category="laptop", data_config_hash=run["data"]["config_hash"], views=2, seed=0,
               ablation=None)
    model, overrides = load_model(tmp_path / "run"), run["profile_overrides"]
    check_trained_as(model, "run", settings=with_assignments(load_profile("strobenet", "smoke", 2), overrides),
                     overrides=overrides, **fit)
    with pytest.raises(ValueError, match="field 'run.profile.end_to_end_steps': the model was trained with 1"):
        check_trained_as(model, "run", settings=load_profile("strobenet", "smoke", 2), **fit)
    with pytest.raises(ValueError, match="field 'run.profile_overrides'"):
        check_trained_as(model, "run", settings=with_assignments(load_profile("strobenet", "smoke", 2), overrides),
                         **fit)


def test_a_fit_on_a_view_count_the_profile_sets_apart_trains_and_records_its_settings(manifests_copy, tiny_dataset,
                                                                                      tmp_path):
    """``[by_views.1]`` in the profile: a 1-view fit trains with those settings and records them,
    so only the 1-view settings stand for it (``check_trained_as``); a 2-view fit is unchanged."""
    from datagen.categories import load_profile
    from strobenet.api import check_trained_as

    profile = manifests_copy / "profiles" / "strobenet" / "smoke.toml"
    profile.write_text(profile.read_text() + "\n[by_views.1]\nbatch_size = 3\nstage1_steps = 2\nend_to_end_steps = 1\n")
    assert load_strobenet_profile("smoke", 2) == load_strobenet_profile("smoke")
    result = CliRunner().invoke(main, ["train", "--data", str(tiny_dataset), "--category", "laptop", "--views", "1",
                                       "--profile", "smoke", "--out", str(tmp_path / "run"), "--no-progress"])
    assert result.exit_code == 0, result.output
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["schedule"] == {"stage1": 2, "end_to_end": 1, "union": 0} and run["profile"]["batch_size"] == 3
    assert "1 end-to-end steps of 3" in result.output and run["profile_overrides"] == {}
    fit = dict(profile="smoke", category="laptop", data_config_hash=run["data"]["config_hash"], views=1, seed=0,
               ablation=None)
    model = load_model(tmp_path / "run")
    check_trained_as(model, "run", settings=load_profile("strobenet", "smoke", 1), **fit)
    with pytest.raises(ValueError, match="field 'run.profile.batch_size': the model was trained with 3"):
        check_trained_as(model, "run", settings=load_profile("strobenet", "smoke", 2), **fit)

def test_a_union_stage_on_top_of_a_trained_model(smoke_run, tiny_dataset, tmp_path):
    """--init-from a trained run and only union steps: stage 1 keeps the trained weights, stage 2
    moves, the run records the schedule and where its weights came from; the union's grid
    channel is the views' support. A model of other sizes is refused naming the tensor."""
    args = ["train", "--data", str(tiny_dataset), "--category", "laptop", "--profile", "smoke", "--no-progress",
            "--init-from", str(smoke_run), "--set", "stage1_steps=0", "--set", "end_to_end_steps=0",
            "--set", "union_steps=3", "--set", "union_views=4", "--set", "model.union_occupancy=support"]
    result = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["schedule"] == {"stage1": 0, "end_to_end": 0, "union": 3}
    assert run["model"]["union_occupancy"] == "support"
    assert run["init_from"]["path"] == str((smoke_run / "model.pt").resolve()) and len(run["init_from"]["sha256"]) == 64
    assert load_checkpoint(tmp_path / "run" / "union" / "checkpoint.pt")["step"] == 3
    assert not (tmp_path / "run" / "stage1").exists()
    before = load_checkpoint(smoke_run / "model.pt")["model"]
    after = load_checkpoint(tmp_path / "run" / "model.pt")["model"]
    stage1 = [k for k in before if k.startswith("stage1.")]
    stage2 = [k for k in before if k.startswith("stage2.") and before[k].is_floating_point()]
    assert stage1 and all(torch.equal(before[k], after[k]) for k in stage1)
    assert any(not torch.equal(before[k], after[k]) for k in stage2)
    model = load_model(tmp_path / "run")
    assert model.config.union_occupancy == "support" and model.stage == 2
    bad = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "bad"), "--set", "union_views=0"])
    assert bad.exit_code == 2 and "union_views" in bad.output
    other = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "other"), "--set", "model.feature_channels=2"])
    assert other.exit_code == 2 and "--init-from weights do not fit" in other.output, other.output


def test_one_command_trains_all_three_stages(tiny_dataset, tmp_path):
    result = CliRunner().invoke(main, ["train", "--data", str(tiny_dataset), "--category", "laptop", "--profile",
                                       "smoke", "--no-progress", "--out", str(tmp_path / "run"),
                                       "--set", "union_steps=2", "--set", "union_views=3"])
    assert result.exit_code == 0, result.output
    for stage, steps in (("stage1", 10), ("end_to_end", 3), ("union", 2)):
        assert load_checkpoint(tmp_path / "run" / stage / "checkpoint.pt")["step"] == steps
    union = load_checkpoint(tmp_path / "run" / "union" / "checkpoint.pt")["model"]
    final = load_checkpoint(tmp_path / "run" / "model.pt")["model"]
    assert all(torch.equal(union[k], final[k]) for k in union)
