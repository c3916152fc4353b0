"""The method registry, the mean-shape floor, and the package adapters (with stand-in packages)."""

import sys
import types
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import trimesh

from benchmark.adapters import PackageAdapter
from benchmark.mean_shape import FIT_FILE, MeanShape, MeanShapeConfig, tune_level
from benchmark.methods import (
    Method,
    MethodUnavailableError,
    Prediction,
    TrainData,
    get_method,
    method_names,
    register_method,
    unregister_method,
)
from benchmark.metrics.iou import iou
from datagen.frames import JointLabel
from datagen.reader import open_dataset
from tests.datagen.fake_dataset import write_fake_dataset


def test_the_builtin_methods_are_registered():
    assert method_names() == ["mean-shape", "occnet-c", "occnet-f", "strobenet"]
    assert get_method("mean-shape") is MeanShape
    assert get_method("occnet-c").settings == ("canonical",)
    assert get_method("occnet-f").settings == ("input",)
    assert get_method("strobenet").ablations == ("no-consistency", "no-local-features")


def test_an_unknown_method_lists_the_valid_ones():
    with pytest.raises(ValueError, match="Unknown method 'nerf'. Valid values are: mean-shape, occnet-c, occnet-f, "
                                         "strobenet"):
        get_method("nerf")


def test_a_duplicate_name_raises():
    with pytest.raises(ValueError, match="already registered as 'mean-shape'"):
        @register_method("mean-shape")
        class Again(MeanShape):
            pass
    assert get_method("mean-shape") is MeanShape
    with pytest.raises(TypeError, match="expects a Method subclass"):
        register_method("thing")(object)


def test_registering_a_method_makes_it_available():
    @register_method("test-constant")
    class Constant(Method):
        uses_images = False

        def fit(self, train_data, config, out_dir):
            pass

        def predict(self, views):
            return Prediction()

    try:
        assert get_method("test-constant") is Constant and Constant.name == "test-constant"
        assert Constant().predict([]).empty
    finally:
        unregister_method("test-constant")
    assert "test-constant" not in method_names()


def test_prediction_checks_its_fields():
    with pytest.raises(ValueError, match="trimesh.Trimesh or None, got ndarray"):
        Prediction(mesh=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="must be a callable"):
        Prediction(occupancy=5)
    assert Prediction(mesh=trimesh.Trimesh()).empty
    assert not Prediction(occupancy=lambda p: np.zeros(len(p), bool)).empty


def test_unknown_method_options_list_the_valid_ones():
    with pytest.raises(ValueError, match="Unknown option.* grid for method 'mean-shape'. Valid values are: "
                                         "resolution, level, tune_level"):
        MeanShape().make_config("smoke", {"grid": 3})
    with pytest.raises(ValueError, match="resolution must be an integer >= 2"):
        MeanShape().make_config("smoke", {"resolution": 1})


# ------------------------------------------------------------------ mean-shape
def test_the_mean_of_one_shape_is_that_shape(tmp_path):
    # Fake instances with the same index share their geometry: train_00000 is test_00000.
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=1)
    dataset = open_dataset(root)
    method = MeanShape()
    config = MeanShapeConfig(resolution=48)
    method.fit(TrainData(dataset, "laptop", "canonical", None, 0, "smoke"), config, tmp_path / "fit")
    from benchmark.ground_truth import canonical_mesh

    truth = canonical_mesh(dataset.instance("laptop", "test", "test_00000"))
    prediction = method.predict([{}])
    assert prediction.mesh.is_watertight
    assert iou(prediction.mesh, truth, dataset.volume("laptop", posed=False), 20_000,
               rng=np.random.default_rng(0)) > 0.85
    again = MeanShape()
    again.load(TrainData(dataset, "laptop", "canonical", None, 0, "smoke"), config, tmp_path / "fit")
    np.testing.assert_array_equal(again.mean, method.mean)


def test_the_mean_shape_labels_its_parts_and_predicts_the_mean_joints(tmp_path):
    root = write_fake_dataset(tmp_path / "fake", categories=("laptop",), train=2, test=1, poses=3, views=1)
    dataset = open_dataset(root)
    method = MeanShape()
    method.fit(TrainData(dataset, "laptop", "canonical", None, 0, "smoke"), MeanShapeConfig(resolution=48),
               tmp_path / "fit")
    prediction = method.predict([{}])
    centres = prediction.mesh.triangles_center
    # fake laptops: the base box below y = 0.8, the lid slab above it (tests/datagen/fake_dataset.py)
    assert np.all(prediction.parts[centres[:, 1] < 0.78] == 1) and np.all(prediction.parts[centres[:, 1] > 0.82] == 2)
    (joint,) = prediction.joints  # every fake laptop has the same hinge
    np.testing.assert_allclose(joint.axis, [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(joint.pivot, [0.5, 0.2, 0.5], atol=1e-6)
    values = [label.value for key in dataset.instances("laptop", "train")
              for t in range(3) for label in dataset.instance(*key).joint_labels(t)]
    assert prediction.joint_values == pytest.approx([np.mean(values)])
    again = MeanShape()
    again.load(TrainData(dataset, "laptop", "canonical", None, 0, "smoke"), MeanShapeConfig(resolution=48),
               tmp_path / "fit")
    np.testing.assert_array_equal(again.predict([{}]).parts, prediction.parts)
    assert again.predict([{}]).joints[0].name == "lid"


def test_mean_joints_align_the_axes_signs_first():
    from benchmark.mean_shape import mean_joints

    def hinge(axis, pivot):
        return [JointLabel("lid", "revolute", np.asarray(pivot, float), np.asarray(axis, float), 0.0, 1, 2)]

    tilt = np.radians(10)
    joints = mean_joints([hinge((1, 0, 0), (0.5, 0.2, 0.5)),
                          hinge((-np.cos(tilt), -np.sin(tilt), 0), (0.5, 0.3, 0.5))])
    # +x and the flipped 10-degree axis average to 5 degrees, not to a near-zero vector
    np.testing.assert_allclose(joints[0].axis, [np.cos(tilt / 2), np.sin(tilt / 2), 0], atol=1e-12)
    # the mean pivot (0.5, 0.25, 0.5), moved along the mean axis to the point nearest the cube centre
    assert np.dot(joints[0].pivot - 0.5, joints[0].axis) == pytest.approx(0.0, abs=1e-12)


def test_an_older_mean_shape_fit_is_fitted_again(tmp_path):
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=1)
    train = TrainData(open_dataset(root), "laptop", "canonical", None, 0, "smoke")
    MeanShape().fit(train, MeanShapeConfig(resolution=8), tmp_path / "fit")
    with np.load(tmp_path / "fit" / FIT_FILE) as data:  # as format 1 wrote it
        kept = {k: data[k] for k in ("mean", "low", "high", "shapes", "level", "config")}
    np.savez_compressed(tmp_path / "fit" / FIT_FILE, **kept)
    with pytest.raises(NotImplementedError, match="without part votes and joints"):
        MeanShape().load(train, MeanShapeConfig(resolution=8), tmp_path / "fit")


def test_the_mean_shape_averages_every_instance(tmp_path):
    root = write_fake_dataset(tmp_path / "fake", train=3, test=1, poses=2, views=1)
    dataset = open_dataset(root)
    for setting, shapes in (("canonical", 3), ("input", 6)):
        method = MeanShape()
        method.fit(TrainData(dataset, "laptop", setting, None, 0, "smoke"), MeanShapeConfig(resolution=16),
                   tmp_path / setting)
        assert method.shapes == shapes
        assert method.mean.min() >= 0 and method.mean.max() <= 1
        assert set(np.unique(np.round(method.mean * shapes, 6))) <= set(range(shapes + 1))


def test_the_tuned_level_fits_thin_shapes_that_a_majority_vote_loses():
    # four thin slabs at different heights: no node is inside more than a quarter of them, so the
    # 0.5 majority is empty (IoU 0) while the level 0.25 mesh (their union) scores 1/4 on each
    n = 16
    grid = np.zeros((4, n, n, n), dtype=bool)
    for k in range(4):
        grid[k, 4:12, 4:12, 4 + 2 * k] = True
    flat = grid.reshape(4, -1)
    mean = flat.mean(axis=0)
    assert mean.max() == 0.25
    assert tune_level(mean, [np.packbits(s) for s in flat], 0.5) == 0.25
    one = tune_level(flat[0].astype(float), [np.packbits(flat[0])], 0.5)
    assert one == 0.5  # a perfect fit at every level: the tie goes to the default


def test_a_corrupt_or_foreign_mean_shape_fit_is_refused(tmp_path):
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=1)
    train = TrainData(open_dataset(root), "laptop", "canonical", None, 0, "smoke")
    MeanShape().fit(train, MeanShapeConfig(resolution=8), tmp_path / "fit")
    with pytest.raises(ValueError, match="fitted with config"):
        MeanShape().load(train, MeanShapeConfig(resolution=9), tmp_path / "fit")
    (tmp_path / "fit" / FIT_FILE).write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="corrupt mean-shape fit"):
        MeanShape().load(train, MeanShapeConfig(resolution=8), tmp_path / "fit")
    with pytest.raises(ValueError, match="missing"):
        MeanShape().load(train, MeanShapeConfig(resolution=8), tmp_path / "elsewhere")
    with pytest.raises(RuntimeError, match="before fit"):
        MeanShape().predict([])


# ------------------------------------------------------------------ adapters
@pytest.mark.parametrize("name", ["strobenet", "occnet-c", "occnet-f"])
def test_adapters_say_clearly_that_their_package_is_missing(monkeypatch, name):
    cls = get_method(name)
    train_module = cls.requires[0][0]
    monkeypatch.setitem(sys.modules, train_module, None)  # import raises ImportError
    with pytest.raises(MethodUnavailableError, match=f"method '{name}' is not available yet: cannot import "
                                                     f"{train_module}"):
        cls().fit(TrainData(None, "laptop", "canonical", 1, 0, "smoke"), cls().make_config("smoke"), Path("unused"))
    assert cls.available()[0] is False
    monkeypatch.setitem(sys.modules, train_module, types.ModuleType(train_module))  # no entry points
    with pytest.raises(MethodUnavailableError, match=f"{train_module} has no {cls.requires[0][1]}"):
        cls().fit(TrainData(None, "laptop", "canonical", 1, 0, "smoke"), cls().make_config("smoke"), Path("unused"))


@dataclass
class FakeReconstruction:
    mesh_canonical: trimesh.Trimesh
    view_values: np.ndarray
    joints: list
    vertex_parts: np.ndarray

    def repose(self, values):
        mesh = self.mesh_canonical.copy()
        mesh.apply_translation((0.0, float(values[0]), 0.0))
        return mesh


#: The stand-in StrobeNet's joints: the fake laptop's true hinge (tests/datagen/fake_dataset.py).
FAKE_HINGE = JointLabel("lid", "revolute", np.array([0.5, 0.2, 0.5]), np.array([1.0, 0.0, 0.0]), 0.0, 1, 2)
#: The joint value relative to canonical (radians) the stand-in StrobeNet estimates for every view.
FAKE_VALUE = 0.1


@dataclass
class FakeModel:
    """A stand-in trained model: a ball (its upper half part 2), and records of what it was given;
    StrobeNet's also estimates ``record.joints`` and FAKE_VALUE for every view."""

    num_views: int | None
    record: types.SimpleNamespace

    def reconstruct(self, views):
        self.record.calls.append([(v["rgb"].shape, v["rgb"].dtype) for v in views])
        ball = trimesh.creation.icosphere(2, radius=0.3)
        ball.apply_translation((0.5, 0.5, 0.5))
        if self.num_views is not None:  # OccNet: a mesh
            return ball
        parts = np.where(ball.vertices[:, 1] > 0.5, 2, 1)
        return FakeReconstruction(ball, np.full((len(views), len(self.record.joints)), FAKE_VALUE),
                                  list(self.record.joints), parts)


def install_fake_package(monkeypatch, package: str, num_views: int | None = None) -> types.SimpleNamespace:
    """Stand-ins for ``<package>.train`` and ``<package>.api`` with the entry points the adapters call."""
    record = types.SimpleNamespace(trained=[], calls=[], loaded=[], joints=[FAKE_HINGE], profiles=[])
    train_module, api_module = types.ModuleType(f"{package}.train"), types.ModuleType(f"{package}.api")

    def load_model(path):
        path = Path(path)
        if not (path if path.suffix else path / "model.pt").exists():
            raise ValueError(f"{path}: no checkpoint")
        record.loaded.append(path)
        return FakeModel(num_views, record)

    if package == "strobenet":
        def train_strobenet(data, category, views, profile, out, *, resume, progress, seed, ablation, log,
                            overrides=None):
            record.trained.append({"data": Path(data), "category": category, "views": views, "profile": profile,
                                   "seed": seed, "resume": resume, "ablation": ablation,
                                   **({"overrides": overrides} if overrides is not None else {})})
            Path(out).mkdir(parents=True, exist_ok=True)
            (Path(out) / "model.pt").write_text("weights")
            return types.SimpleNamespace(model=Path(out) / "model.pt")
        train_module.train_strobenet = train_strobenet
    else:
        @dataclass(frozen=True)
        class OccNetRun:
            method: str
            data: str
            category: str
            num_views: int
            profile: str = "cpu"
            seed: int | None = None

        def train_occnet(run, out, *, resume, progress, profile=None):
            record.trained.append(run)
            record.profiles.append(profile)
            Path(out).mkdir(parents=True, exist_ok=True)
            (Path(out) / "checkpoint.pt").write_text("weights")
        from baselines.train import OccNetProfile  # the package's own: it checks --set fields

        train_module.train_occnet, train_module.OccNetRun = train_occnet, OccNetRun
        train_module.OccNetProfile = OccNetProfile
    api_module.load_model = load_model
    monkeypatch.setitem(sys.modules, f"{package}.train", train_module)
    monkeypatch.setitem(sys.modules, f"{package}.api", api_module)
    return record


def test_the_strobenet_adapter_drives_the_package_entry_points(monkeypatch, tmp_path):
    record = install_fake_package(monkeypatch, "strobenet")
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=2)
    adapter = get_method("strobenet")()
    assert isinstance(adapter, PackageAdapter) and adapter.available() == (True, "")
    train = TrainData(open_dataset(root), "laptop", "input", 2, 7, "smoke")
    adapter.fit(train, adapter.make_config("smoke"), tmp_path / "fit")
    assert record.trained == [{"data": root, "category": "laptop", "views": 2, "profile": "smoke", "seed": 7,
                               "resume": False, "ablation": None}]
    views = [{"rgb": np.zeros((3, 12, 16), np.float32)} for _ in range(2)]
    prediction = adapter.predict(views)
    assert record.calls == [[((3, 12, 16), np.float32)] * 2]
    # input setting: the canonical mesh re-posed by the first view's estimated joint values (0.1 here)
    assert prediction.mesh.bounds[0][1] == pytest.approx(0.5 - 0.3 + 0.1, abs=0.01)
    assert adapter.num_views_supported is None
    # joints from stage 1's aggregation, the first view's values, each face's part from its vertices'
    assert prediction.joints == [FAKE_HINGE] and prediction.joint_values.tolist() == [FAKE_VALUE]
    assert prediction.parts.shape == (len(prediction.mesh.faces),) and set(prediction.parts) == {1, 2}
    assert get_method("strobenet").predicts_joints and not get_method("occnet-c").predicts_joints
    again = get_method("strobenet")()
    again.load(TrainData(open_dataset(root), "laptop", "canonical", 2, 7, "smoke"), again.make_config("smoke"),
               tmp_path / "fit")
    assert again.predict(views).mesh.bounds[0][1] == pytest.approx(0.2, abs=0.01)
    adapter.fit(TrainData(open_dataset(root), "laptop", "canonical", 2, 7, "smoke", ablation="no-consistency"),
                adapter.make_config("smoke"), tmp_path / "fit2")
    assert record.trained[-1]["ablation"] == "no-consistency"


@pytest.mark.parametrize(("method", "package", "module"), [("strobenet", "strobenet", "strobenet.train"),
                                                          ("occnet-c", "baselines", "baselines.train")])
def test_with_several_processes_an_adapter_trains_through_the_package_command_under_torchrun(
        monkeypatch, tmp_path, method, package, module):
    import subprocess

    import benchmark.adapters as adapters

    record = install_fake_package(monkeypatch, package, num_views=2)
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=2)
    commands = []

    def fake_run(command, stdout, stderr, check, pass_fds=()):
        commands.append((command, pass_fds))
        out = Path(command[command.index("--out") + 1])
        out.mkdir(parents=True, exist_ok=True)
        (out / ("model.pt" if package == "strobenet" else "checkpoint.pt")).write_text("weights")
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(adapters.subprocess, "run", fake_run)
    adapter = get_method(method)()
    train = TrainData(open_dataset(root), "laptop", "canonical", 2, 7, "smoke", processes=2, lock_fd=9)
    adapter.fit(train, adapter.make_config("smoke"), tmp_path / "fit")
    ((command, inherited),) = commands
    assert inherited == (9,)  # the trainer inherits the fit folder's lock
    assert command[1:7] == ["-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2", "-m"]
    assert command[7] == module and not record.trained  # the in-process entry point was not used
    assert command[command.index("--views") + 1] == "2" and command[command.index("--profile") + 1] == "smoke"
    assert "--resume" not in command and record.loaded  # then loaded like an in-process fit
    assert (tmp_path / "fit" / "train.log").read_text().startswith("$ ")

    monkeypatch.setattr(adapters.subprocess, "run", lambda command, **kw: subprocess.CompletedProcess(command, 3))
    with pytest.raises(RuntimeError, match=f"{module} under torchrun \\(2 processes\\) exited with 3; .*train.log"):
        adapter.fit(train, adapter.make_config("smoke"), tmp_path / "fit")  # (a second try resumes the folder)


@pytest.mark.parametrize(("method", "package", "field", "value"), [
    ("strobenet", "strobenet", "model.naocs_head", True), ("strobenet", "strobenet", "lr", 3e-4),
    ("occnet-c", "baselines", "lr", 3e-4)])
def test_set_changes_a_profile_field_so_another_fit_trained_with_the_package_set(
        monkeypatch, tmp_path, method, package, field, value):
    import subprocess

    import benchmark.adapters as adapters
    from datagen.cli_common import parse_assignments

    record = install_fake_package(monkeypatch, package, num_views=2)
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=2)
    adapter = get_method(method)()
    base, changed = adapter.make_config("smoke", views=2), adapter.make_config("smoke", {field: value}, views=2)
    table, _, name = field.rpartition(".")
    assert (changed.settings[table][name] if table else changed.settings[field]) == value
    assert adapter.fit_identity(changed) != adapter.fit_identity(base)  # a new fit, under its own key
    assert adapter.trainer_overrides(base, 2) == {} and adapter.trainer_overrides(changed, 2) == {field: value}
    assert base.settings == adapter.make_config("smoke", views=2).settings  # the profile's own is untouched

    adapter.fit(TrainData(open_dataset(root), "laptop", "canonical", 2, 0, "smoke"), changed, tmp_path / "fit")
    if package == "strobenet":
        assert record.trained[-1]["overrides"] == {field: value}
    else:
        assert getattr(record.profiles[-1], field) == value and record.profiles[-1].steps == base.settings["steps"]
    commands = []

    def fake_run(command, stdout, stderr, check, pass_fds=()):
        commands.append(command)
        out = Path(command[command.index("--out") + 1])
        out.mkdir(parents=True, exist_ok=True)
        (out / ("model.pt" if package == "strobenet" else "checkpoint.pt")).write_text("weights")
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(adapters.subprocess, "run", fake_run)
    adapter.fit(TrainData(open_dataset(root), "laptop", "canonical", 2, 0, "smoke", processes=2), changed,
                tmp_path / "fit2")
    (command,) = commands
    assignments = [command[i + 1] for i, arg in enumerate(command) if arg == "--set"]
    assert parse_assignments(assignments, "--set") == {field: value}  # the trainer parses back the same value


@pytest.mark.parametrize(("method", "field", "message"), [
    ("strobenet", "bogus", "unknown field.*bogus"), ("strobenet", "model.bogus", "unknown \\[model\\] field.*bogus"),
    ("strobenet", "train.lr", "only \\[model\\] fields are set by a dotted name"),
    ("occnet-c", "bogus", "unknown field.*bogus"), ("occnet-f", "model.width", "unknown field.*model"),
    ("mean-shape", "bogus", "Unknown option.* bogus for method 'mean-shape'")])
def test_set_of_a_field_the_trainer_lacks_is_refused_naming_it(method, field, message):
    with pytest.raises(ValueError, match=message):
        get_method(method)().make_config("smoke", {field: 1}, views=2)


def test_set_of_a_setting_applied_after_the_fit_reuses_the_fit():
    adapter = get_method("strobenet")()
    base, changed = adapter.make_config("smoke", views=2), adapter.make_config("smoke", {"calibrate_parts": True},
                                                                                views=2)
    assert changed.settings["calibrate_parts"] is True and changed != base
    assert adapter.fit_identity(changed) == adapter.fit_identity(base) and adapter.trainer_overrides(changed, 2) == {}


def test_the_occnet_adapter_reports_its_fixed_view_count(monkeypatch, tmp_path):
    record = install_fake_package(monkeypatch, "baselines", num_views=2)
    root = write_fake_dataset(tmp_path / "fake", train=1, test=1, poses=1, views=2)
    adapter = get_method("occnet-f")()
    adapter.fit(TrainData(open_dataset(root), "laptop", "input", 2, 0, "cpu"), adapter.make_config("cpu"),
                tmp_path / "fit")
    (run,) = record.trained
    assert (run.method, run.category, run.num_views, run.profile, run.seed) == ("occnet-f", "laptop", 2, "cpu", 0)
    assert adapter.num_views_supported == (2,)
    assert isinstance(adapter.predict([{"rgb": np.zeros((3, 4, 4), np.float32)}] * 2).mesh, trimesh.Trimesh)


@pytest.mark.parametrize(("method", "package"), [("strobenet", "strobenet"), ("occnet-c", "occnet")])
def test_a_package_config_holds_its_profile_so_an_edited_profile_is_another_fit(manifests_copy, method, package):
    from dataclasses import asdict

    from benchmark.report import config_hash

    adapter = get_method(method)()
    before = adapter.make_config("smoke")
    profile = manifests_copy / "profiles" / package / "smoke.toml"
    assert before.profile == "smoke" and before.settings and before.settings == adapter.make_config("smoke").settings
    profile.write_text(profile.read_text() + "\n# a comment changes nothing\n")
    assert config_hash(asdict(adapter.make_config("smoke"))) == config_hash(asdict(before))
    profile.write_text("edited = true\n" + profile.read_text())  # a top-level field, before any table
    after = adapter.make_config("smoke")
    assert after.settings["edited"] is True and config_hash(asdict(after)) != config_hash(asdict(before))
    with pytest.raises(ValueError, match=f"Unknown {package} profile 'huge'. Valid values are: cpu, paper, smoke"):
        adapter.make_config("huge")


@pytest.mark.parametrize(("method", "package"), [("strobenet", "strobenet"), ("occnet-c", "occnet")])
def test_settings_for_one_view_count_change_the_config_of_fits_on_that_count_only(manifests_copy, method, package):
    from dataclasses import asdict

    from baselines.train import OccNetProfile
    from benchmark.report import config_hash
    from strobenet.config import load_strobenet_profile

    adapter = get_method(method)()
    hashes = lambda: {v: config_hash(asdict(adapter.make_config("smoke", views=v))) for v in (None, 1, 2)}  # noqa: E731
    before = hashes()
    assert before[None] == before[1] == before[2]
    profile = manifests_copy / "profiles" / package / "smoke.toml"
    profile.write_text(profile.read_text() + "\n[by_views.1]\nbatch_size = 3\n")
    after = hashes()
    assert after[2] == after[None] == before[2]  # fits on other counts keep their config, so their key
    assert after[1] != before[1] and adapter.make_config("smoke", views=1).settings["batch_size"] == 3
    assert "by_views" not in adapter.make_config("smoke", views=1).settings
    # and the package's trainer reads the profile the same way
    load = load_strobenet_profile if package == "strobenet" else OccNetProfile.load
    assert load("smoke", 1).batch_size == 3 and load("smoke", 2).batch_size == load("smoke").batch_size != 3

def test_nodes_where_exactly_half_the_shapes_are_inside_count_as_inside():
    # Two training shapes that overlap nowhere: every occupied node has mean occupancy 0.5.
    volume = (np.zeros(3), np.ones(3))
    from benchmark.meshing import grid_points

    points = grid_points(volume, 33)
    first = np.all((points > 0.2) & (points < 0.45), axis=1)
    second = np.all((points > 0.55) & (points < 0.8), axis=1)
    mean = ((first.astype(float) + second) / 2).reshape(33, 33, 33)
    method = MeanShape()
    method._set(mean, volume, 0.5, 2)
    # inside nodes span 7 grid steps per axis; the level sits just below 0.5, so the surface hugs them
    assert method.mesh.volume == pytest.approx(2 * (7 / 32) ** 3, rel=0.01)
    method._set(mean, volume, 0.6, 2)
    assert len(method.mesh.faces) == 0


def test_the_strobenet_adapter_offers_exactly_the_package_ablations():
    from strobenet.train import ABLATIONS

    assert sorted(get_method("strobenet").ablations) == sorted(ABLATIONS)
