"""The published models under models/: every entry is present, small, intact and loads; `strobenet
reconstruct --model laptop` reconstructs rendered test images of the laptop category with no training."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yourdfpy
from click.testing import CliRunner
from PIL import Image

from benchmark.ground_truth import canonical_mesh
from benchmark.metrics.chamfer import chamfer_distance
from datagen.config import OccupancyConfig, RenderConfig
from datagen.reader import open_dataset
from datagen.render.job import run
from strobenet.api import load_model
from strobenet.cli import main
from strobenet.published import MODELS_DIR, published_model, published_models, sha256_of
from tests.script_loader import load_script


def test_every_published_model_is_present_small_intact_and_of_its_category():
    entries = published_models()
    assert {"laptop", "oven", "eyeglasses"} <= set(entries)  # the paper's three categories (issue 18)
    for name, entry in entries.items():
        path = published_model(name)
        assert path.stat().st_size < 5_000_000, f"{path} is over 5 MB"
        assert sha256_of(path) == entry["sha256"]
        assert load_model(path).config.category.name == entry["category"]
        assert (MODELS_DIR / entry["card"]).is_file()


def test_an_edited_or_unknown_model_is_refused(tmp_path):
    shutil.copytree(MODELS_DIR, tmp_path / "models")
    path = tmp_path / "models" / published_models()["laptop"]["file"]
    path.write_bytes(path.read_bytes()[:-1])
    with pytest.raises(ValueError, match="has sha256 .* the index records"):
        published_model("laptop", tmp_path / "models")
    names = ", ".join(sorted(published_models()))
    with pytest.raises(ValueError, match=f"Unknown published model 'sofa'. Valid values are: {names}$"):
        published_model("sofa")


def render_test_laptop(folder: Path, width: int, height: int):
    """A fresh procedural test laptop, 1 pose x 2 views at width x height: its record."""
    config = RenderConfig(categories=("laptop",), poses=1, views=2, train_instances=0, test_instances=1,
                          width=width, height=height, occupancy=OccupancyConfig(near=200, uniform=100, surface=50))
    run(config, folder / "data", workers=1, progress=False)
    dataset = open_dataset(folder / "data")
    return dataset.instance(*dataset.instances("laptop", "test")[0])


@pytest.fixture(scope="module")
def laptop_photos(tmp_path_factory):
    """Two views of a test laptop at the published model's size (a fresh procedural instance)."""
    folder = tmp_path_factory.mktemp("laptop_photos")
    record = render_test_laptop(folder, 96, 72)
    paths = []
    for v in range(2):
        Image.fromarray(record.view(0, v, ("rgb",))["rgb"]).save(folder / f"view{v}.png")
        paths.append(str(folder / f"view{v}.png"))
    return paths


def test_reconstruct_with_the_published_laptop_model(laptop_photos, tmp_path):
    out = tmp_path / "rec"
    result = CliRunner().invoke(main, ["reconstruct", "--model", "laptop", *laptop_photos, "--out", str(out),
                                       "--no-sheet"])
    assert result.exit_code == 0, result.output
    mesh = trimesh.load(out / "mesh_canonical.obj", force="mesh")
    assert len(mesh.faces) > 100
    # the shape follows the photographed laptop: CD-L2 x1000 against its true canonical shape well
    # below a wrong-scale or wrong-frame mesh (the model's 2-view test mean is 0.59, the mean shape ~1.4)
    dataset = open_dataset(Path(laptop_photos[0]).parent / "data")
    truth = canonical_mesh(dataset.instance(*dataset.instances("laptop", "test")[0]))
    points = trimesh.sample.sample_surface(mesh, 20000, seed=0)[0], trimesh.sample.sample_surface(truth, 20000, seed=0)[0]
    cd = 1000 * chamfer_distance(*points).l2
    assert cd < 3.0, cd
    robot = yourdfpy.URDF.load(str(out / "urdf" / "laptop.urdf"))
    assert robot.joint_names == ["lid"]
    both = CliRunner().invoke(main, ["reconstruct", "--model", "laptop", "--checkpoint", "x", *laptop_photos,
                                     "--out", str(tmp_path / "r2")])
    assert both.exit_code == 2 and "exactly one of --checkpoint and --model" in both.output


@pytest.fixture(scope="module")
def small_laptop_photos(tmp_path_factory):
    """A test laptop as a real photo might show it: rendered at 192x144, shrunk to half and put
    off-centre on a flat background twice the render's size (so a quarter of the frame the
    training renders give it; `scripts/framing_check.py`), with its masks and its true shape."""
    folder = tmp_path_factory.mktemp("small_laptop")
    record = render_test_laptop(folder, 192, 144)
    small_off_centre = load_script("framing_check").small_off_centre
    photos, masks = [], []
    for v in range(2):
        view = record.view(0, v, ("rgb", "mask"))
        photo, mask = small_off_centre(view["rgb"], view["mask"].astype(bool))
        for array, name, paths in ((photo, f"view{v}.png", photos), (mask.astype(np.uint8) * 255, f"mask{v}.png", masks)):
            Image.fromarray(array).save(folder / name)
            paths.append(str(folder / name))
    return photos, masks, canonical_mesh(record)


def test_object_framing_finds_a_small_off_centre_object_in_a_photo(small_laptop_photos, tmp_path):
    photos, masks, truth = small_laptop_photos

    def chamfer(*options):
        out = tmp_path / "-".join(options).replace("/", "_")
        result = CliRunner().invoke(main, ["reconstruct", "--model", "laptop", *photos, "--out", str(out), "--no-sheet",
                                           *options])
        assert result.exit_code == 0, result.output
        mesh = trimesh.load(out / "mesh_canonical.obj", force="mesh")
        summary = json.loads((out / "reconstruction.json").read_text())
        if len(mesh.faces) == 0:
            return math.inf, summary
        points = (trimesh.sample.sample_surface(mesh, 20000, seed=0)[0],
                  trimesh.sample.sample_surface(truth, 20000, seed=0)[0])
        return 1000 * chamfer_distance(*points).l2, summary

    centre, _ = chamfer("--framing", "centre")
    located, summary = chamfer("--framing", "object")
    masked, masked_summary = chamfer("--framing", "object", "--mask", masks[0], "--mask", masks[1])
    # the laptop fills a quarter of the frame it has in training, off-centre: centred, the model
    # sees an object smaller than any it learned; framed, it sees one as it learned
    assert located < 3.0 and masked < 3.0 and centre > 2 * max(located, masked), (centre, located, masked)
    assert summary["framing"]["fill"] == published_models()["laptop"]["object_fill"]
    for top, left, height, width in masked_summary["framing"]["windows_top_left_height_width"]:
        assert 144 <= top + height / 2 <= 216 and 32 <= left + width / 2 <= 128  # centred on the pasted render
        assert abs(width / height - 96 / 72) < 0.02


def test_training_records_the_fill_and_a_model_without_one_needs_fill(smoke_run, laptop_photos, tmp_path):
    from strobenet.api import save_model

    model = load_model(smoke_run)
    assert 0 < model.run_info["statistics"]["object_fill"] < 1  # recorded by `strobenet train`
    del model.run_info["statistics"]["object_fill"]  # as a model trained before it was recorded
    old = save_model(tmp_path / "old.pt", model, model.run_info)
    args = ["reconstruct", "--checkpoint", str(old), *laptop_photos, "--framing", "object", "--no-sheet", "--out"]
    refused = CliRunner().invoke(main, [*args, str(tmp_path / "r")])
    assert refused.exit_code == 2 and "records no training object_fill" in refused.output and "give --fill" in refused.output
    assert not (tmp_path / "r").exists()
    given = CliRunner().invoke(main, [*args, str(tmp_path / "r2"), "--fill", "0.5"])
    assert given.exit_code == 0, given.output
    assert json.loads((tmp_path / "r2" / "reconstruction.json").read_text())["framing"]["fill"] == 0.5


@pytest.mark.parametrize("name", ["laptop", "oven", "eyeglasses"])
def test_each_published_model_stands_for_the_benchmark_fit_it_came_from(name):
    """`benchmark run --method strobenet --model NAME` (the benchmark's `cpu` profile, 2 views,
    seed 0) stores the published file as that fit: its training record must still be the `cpu`
    StrobeNet profile's and its data the benchmark `cpu` recipe's. An edited profile, or a datagen
    version that changes the recipe, fails here until the model is trained and published again."""
    from benchmark.adapters import STROBENET_AFTER_FIT
    from benchmark.harness import profile_recipe
    from benchmark.profiles import load_profile as load_benchmark_profile
    from datagen.categories import load_profile
    from strobenet.api import check_trained_as

    entry = published_models()[name]
    recipe = profile_recipe(load_benchmark_profile("cpu"), [entry["category"]]).hash
    model = load_model(published_model(name))
    check_trained_as(model, name, profile="cpu", settings=load_profile("strobenet", "cpu"), category=entry["category"],
                     data_config_hash=recipe, views=2, seed=0, ablation=None, ignore=STROBENET_AFTER_FIT)
    with pytest.raises(ValueError, match=r"field 'run\.seed': the model was trained with 0, this fit is of 1"):
        check_trained_as(model, name, profile="cpu", settings=load_profile("strobenet", "cpu"),
                         category=entry["category"], data_config_hash=recipe, views=2, seed=1, ablation=None,
                         ignore=STROBENET_AFTER_FIT)


def test_a_model_trained_otherwise_than_the_fit_is_refused_naming_the_field():
    import copy

    from benchmark.adapters import STROBENET_AFTER_FIT
    from datagen.categories import load_profile
    from strobenet.api import check_trained_as

    model = load_model(published_model("laptop"))
    record = copy.deepcopy(model.run_info)
    settings = load_profile("strobenet", "cpu")
    fit = dict(profile="cpu", settings=settings, category="laptop", data_config_hash=record["data"]["config_hash"],
               views=2, seed=0, ablation=None, ignore=STROBENET_AFTER_FIT)
    check_trained_as(model, "m.pt", **fit)
    edits = [
        (lambda r: r["profile"].update(stage1_steps=3999), r"'run\.profile\.stage1_steps': .* with 3999, the 'cpu' profile now has 4000"),
        (lambda r: r["profile"]["model"].update(grid_resolution=32), r"'run\.profile\.model'"),
        (lambda r: r.update(profile_overrides={"lr": 0.01}), r"'run\.profile_overrides'"),
        (lambda r: r["data"].update(config_hash="0" * 16), r"'run\.data\.config_hash'"),
        (lambda r: r.update(ablation="no-consistency"), r"'run\.ablation': .* with 'no-consistency', this fit is of None"),
        (lambda r: r.update(init_from={"path": "/x/model.pt", "sha256": "0" * 64}), r"'run\.init_from'.* /x/model\.pt"),
        (lambda r: r.pop("profile"), r"field 'run': the model has no training record"),
    ]
    for edit, message in edits:
        model.run_info = copy.deepcopy(record)
        edit(model.run_info)
        with pytest.raises(ValueError, match=message):
            check_trained_as(model, "m.pt", **fit)
    model.run_info = copy.deepcopy(record)
    model.run_info["profile"].pop("union_steps")  # a model from before a field existed: its default then
    with pytest.raises(ValueError, match=r"'run\.profile\.union_steps': .* with 0, the 'cpu' profile now has 400"):
        check_trained_as(model, "m.pt", **fit)
    model.run_info["profile"]["union_steps"] = 400
    model.run_info["profile"].pop("grad_clip")  # default None, the profile's too: the same training
    check_trained_as(model, "m.pt", **fit)
