"""Adapters of the model packages (``strobenet``, ``baselines``) to the benchmark's :class:`Method`.

The model packages never import ``benchmark``; an adapter imports its package only when
used, through the entry points the packages publish (both take views as the benchmark
gives them: a list of ``{"rgb": (3, H, W) float32 in [0, 1]}``):

- ``strobenet``: ``strobenet.train.train_strobenet(data, category, views, profile, out, ...)``
  writes ``out/model.pt``; ``strobenet.api.load_model(path)`` gives a model whose
  ``reconstruct(views)`` returns a reconstruction with ``mesh_canonical`` (NOCS frame), the
  estimated ``joints`` (stage 1's joint aggregation, at the canonical articulation), per-view
  joint values ``view_values`` and the part of each mesh vertex ``vertex_parts`` (from the part
  logits of the canonical points); ``repose(values)`` moves the mesh (rigid skinning, same faces).
  Setting ``input`` scores the mesh re-posed to the FIRST view's estimated joint values (the
  paper's Table 2 protocol). The prediction carries the joints, the first view's joint values
  and each face's part (most of its vertices'), for the joint and part metrics.
- ``occnet-c`` / ``occnet-f``: ``baselines.train.train_occnet(OccNetRun(...), out)`` writes
  ``out/checkpoint.pt`` (and ``out/calibration.json``, the mesh level chosen on training items,
  where the profile asks for it); ``baselines.api.load_model(path)`` gives a model with
  ``num_views`` (the only view count it accepts), ``level`` and ``reconstruct(views)`` -> mesh
  (NOCS frame). OccNets predict no joints and no parts: those metrics are absent from their reports.

With ``TrainData.processes`` above 1 an adapter trains through the package's own training
command under ``torchrun`` (``python -m torch.distributed.run --standalone --nproc-per-node N
-m strobenet.train ...``: PyTorch DDP, the profiles' batch is global, so it is the same fit),
its output in ``<fit>/train.log``; the in-process entry points are used otherwise.

Until a package provides its entry points, using its method raises
:class:`MethodUnavailableError` naming what is missing. These adapters are exercised here
only with stand-in packages (``tests/benchmark/test_methods.py``); they are not presented as
measured until a real run of the package's method is on the leaderboard.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import ClassVar

import numpy as np

from benchmark.curves import STAGE_ORDER
from benchmark.methods import (
    Method,
    MethodUnavailableError,
    Prediction,
    TrainData,
    View,
    make_dataclass_config,
    register_method,
)
from benchmark.metrics.parts import face_parts_from_vertices
from benchmark.report import atomic_write_json
from datagen.categories import load_profile
from datagen.verify import sha256_of
from training.calibration import DEFAULT_ITEMS

#: Paper ablations the StrobeNet adapter knows (``--ablation``); the package must support them.
STROBENET_ABLATIONS = ("no-consistency", "no-local-features")
#: Sub-folder of the fit folder the package writes its run into.
MODEL_FOLDER = "model"
#: The log of a fit trained under torchrun, in MODEL_FOLDER's parent.
TORCHRUN_LOG = "train.log"
#: StrobeNet profile settings applied to a finished fit (``after_fit``), so not part of its key.
STROBENET_AFTER_FIT = ("calibrate_parts",)
#: Where a fit's per-part mesh levels, chosen after it by ``after_fit``, are cached (fit folder).
PART_LEVELS_FILE = "part_levels.json"


def train_under_torchrun(module: str, args: list[str], processes: int, log_path: Path,
                         pass_fds: tuple[int, ...] = ()) -> None:
    """Run ``python -m module *args`` in ``processes`` DDP processes on this machine through
    torchrun (its ``--standalone`` rendezvous picks a free port), output appended to ``log_path``.
    ``pass_fds``: descriptors torchrun inherits (the fit folder's lock, so a trainer outliving a
    killed caller still holds it). A failure raises with the log's last lines; killed, the
    caller's resume goes on from the package's checkpoints."""
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", str(processes),
               "-m", module, *args]
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "a") as log:
        log.write("$ " + " ".join(command) + "\n")
        log.flush()
        code = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT, pass_fds=pass_fds,
                              check=False).returncode
    if code:
        tail = log_path.read_text(errors="replace").strip().splitlines()[-5:]
        raise RuntimeError(f"{module} under torchrun ({processes} processes) exited with {code}; "
                           f"{log_path} ends with: " + " | ".join(tail))


def with_assignments(settings: dict, assignments: dict) -> dict:
    """A copy of profile ``settings`` with ``assignments`` set: ``lr`` a field, ``model.X`` field X
    of its ``[model]`` table (the form of the packages' ``--set``)."""
    out = {key: dict(value) if isinstance(value, dict) else value for key, value in settings.items()}
    for key, value in assignments.items():
        table, dot, name = key.partition(".")
        if dot and table == "model":
            out.setdefault("model", {})[name] = value
        elif dot:
            raise ValueError(f"--set {key}: only [model] fields are set by a dotted name (model.<field>)")
        else:
            out[key] = value
    return out


def settings_changes(base: dict, settings: dict) -> dict:
    """The assignments (:func:`with_assignments`' form) that make profile ``base`` into ``settings``."""
    normal = lambda value: json.loads(json.dumps(value))  # noqa: E731  tuples and lists alike
    changes = {}
    for key in settings:
        if key == "model" and isinstance(settings[key], dict):
            model = base.get("model", {})
            changes.update({f"model.{name}": value for name, value in settings[key].items()
                            if name not in model or normal(model[name]) != normal(value)})
        elif key not in base or normal(base[key]) != normal(settings[key]):
            changes[key] = settings[key]
    if set(base) - set(settings) or set(base.get("model", {})) - set(settings.get("model", {})):
        raise ValueError("settings lack fields of their profile file: they were not made from it by --set")
    return changes


def set_arguments(assignments: dict) -> list[str]:
    """``assignments`` as a package command's ``--set FIELD=VALUE`` arguments (values as JSON)."""
    return [arg for key, value in assignments.items() for arg in ("--set", f"{key}={json.dumps(value)}")]


@dataclass(frozen=True)
class AdapterConfig:
    """Adapters have no options of their own: the package's profile file named by ``--profile``
    (``manifests/profiles/<package>/<profile>.toml``) holds the training configuration.
    profile: that name; settings: that file's contents when the config was made, so a report
    records what its fit was trained with and an edited profile is a new config (a new fit)."""

    profile: str = "cpu"
    settings: dict = field(default_factory=dict)


class PackageAdapter(Method):
    """A method implemented by another package. ``requires``: (module, attribute) entry points."""

    requires: ClassVar[tuple[tuple[str, str], ...]] = ()
    issue: ClassVar[str] = ""
    #: The folder of the package's profiles under manifests/profiles/.
    profile_package: ClassVar[str] = ""
    #: Profile fields applied to a finished fit, not part of its training (nor of its key).
    after_fit_settings: ClassVar[tuple[str, ...]] = ()
    config_class = AdapterConfig

    def __init__(self) -> None:
        self.model = None
        self.setting = "canonical"

    def make_config(self, profile: str, overrides: dict | None = None, views: int | None = None):
        """The config of a fit on ``views`` views: ``settings`` as the package's trainer reads the
        profile for it (its ``[by_views.N]`` applied). ``overrides``: this config's fields
        (``profile``, ``settings``) and profile fields (``lr``, ``model.naocs_head``: a ``[model]``
        field), which are set in ``settings`` and checked by the package (``--set`` of ``benchmark
        run``: a new fit, trained with the package's own ``--set``)."""
        values = {"profile": profile, **(overrides or {})}
        own = {f.name for f in fields(AdapterConfig)}
        assignments = {key: values.pop(key) for key in list(values) if key not in own}
        values.setdefault("settings", load_profile(self.profile_package, values["profile"], views))
        if assignments:
            values["settings"] = with_assignments(values["settings"], assignments)
            try:
                self.check_settings(values["profile"], values["settings"])
            except ValueError as error:
                raise ValueError(f"method {self.name!r}, --set {', '.join(assignments)}: {error}") from error
        return make_dataclass_config(AdapterConfig, values, self.name)

    def check_settings(self, profile: str, settings: dict) -> None:
        """Raise ValueError naming the field unless the package's trainer accepts ``settings``
        (profile fields set with ``--set``); a package without a ``--set`` refuses them all."""
        raise ValueError(f"the {self.profile_package or self.name} trainer takes no profile overrides")

    def trainer_overrides(self, config: AdapterConfig, views: int) -> dict:
        """The profile fields ``config`` trains with other than its profile file's (what ``--set``
        changed), as the package's ``--set`` takes them: ``{"lr": 3e-4, "model.naocs_head": True}``.
        Fields applied after the fit (``after_fit_settings``) are left out: they do not train."""
        return {key: value for key, value in settings_changes(
            load_profile(self.profile_package, config.profile, views), config.settings).items()
            if key not in self.after_fit_settings}

    @classmethod
    def entry(cls, module_name: str, attribute: str):
        """``module_name.attribute``, imported now; raises :class:`MethodUnavailableError` when missing."""
        try:
            module = importlib.import_module(module_name)
        except ImportError as error:
            raise MethodUnavailableError(
                f"method {cls.name!r} is not available yet: cannot import {module_name} ({error}); "
                f"it lands with {cls.issue}") from error
        value = getattr(module, attribute, None)
        if value is None:
            raise MethodUnavailableError(
                f"method {cls.name!r} is not available yet: {module_name} has no {attribute} "
                f"(the entry point benchmark/adapters.py calls; it lands with {cls.issue})")
        return value

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """(True, "") when every entry point imports, else (False, why)."""
        try:
            for module_name, attribute in cls.requires:
                cls.entry(module_name, attribute)
        except MethodUnavailableError as error:
            return False, str(error)
        return True, ""

    @staticmethod
    def _resume(out: Path) -> bool:
        return out.is_dir() and any(out.iterdir())


@register_method("strobenet")
class StrobeNetAdapter(PackageAdapter):
    requires = (("strobenet.train", "train_strobenet"), ("strobenet.api", "load_model"))
    issue = "issue 4 (strobenet)"
    profile_package = "strobenet"
    ablations = STROBENET_ABLATIONS
    predicts_joints = True
    predicts_parts = True
    description = "StrobeNet (ICCV 2021), any number of views"
    imports_models = True
    after_fit_settings = STROBENET_AFTER_FIT

    def check_settings(self, profile: str, settings: dict) -> None:
        self.entry("strobenet.config", "Profile").from_dict(profile, settings).check_model_fields()

    def fit(self, train_data: TrainData, config: AdapterConfig, out_dir: Path) -> None:
        train = self.entry("strobenet.train", "train_strobenet")
        out = Path(out_dir) / MODEL_FOLDER
        overrides = self.trainer_overrides(config, train_data.views)
        if train_data.processes > 1:
            args = ["--data", str(train_data.dataset.root), "--category", train_data.category,
                    "--views", str(train_data.views), "--profile", config.profile, "--out", str(out),
                    "--seed", str(train_data.seed), "--no-progress", *set_arguments(overrides)]
            args += ["--ablation", train_data.ablation] if train_data.ablation else []
            args += ["--resume"] if self._resume(out) else []
            train_under_torchrun("strobenet.train", args, train_data.processes, Path(out_dir) / TORCHRUN_LOG,
                                 train_data.inherited_fds)
            self.load(train_data, config, out_dir)
            return
        summary = train(train_data.dataset.root, train_data.category, train_data.views, config.profile, out,
                        resume=self._resume(out), progress=False, seed=train_data.seed, ablation=train_data.ablation,
                        log=lambda line: None, **({"overrides": overrides} if overrides else {}))
        self.model = self.entry("strobenet.api", "load_model")(getattr(summary, "model", out))
        self.setting = train_data.setting

    def load(self, train_data: TrainData, config: AdapterConfig, out_dir: Path) -> None:
        self.model = self.entry("strobenet.api", "load_model")(Path(out_dir) / MODEL_FOLDER)
        self.setting = train_data.setting

    def fit_identity(self, config: AdapterConfig) -> dict:
        identity = asdict(config)
        identity["settings"] = {k: v for k, v in config.settings.items() if k not in STROBENET_AFTER_FIT}
        return identity

    def import_fit(self, source: Path, train_data: TrainData, config: AdapterConfig, out_dir: Path) -> dict:
        """A ``model.pt`` of ``strobenet train`` (e.g. a published one, ``models/laptop``) as the fit:
        its training record (``run``) must be this fit's (``strobenet.api.check_trained_as``), the
        profile's after-fit settings aside; copied to where :meth:`fit` writes its model, with the
        stages' ``losses.csv`` when it lies in its run folder (a published model has none), so
        the leaderboard page draws its training curves as for a fit made here."""
        model = self.entry("strobenet.api", "load_model")(source)
        self.entry("strobenet.api", "check_trained_as")(
            model, source, profile=config.profile, settings=config.settings, category=train_data.category,
            data_config_hash=train_data.dataset.config_hash, views=train_data.views, seed=train_data.seed,
            ablation=train_data.ablation, ignore=STROBENET_AFTER_FIT,
            overrides=self.trainer_overrides(config, train_data.views))
        target = Path(out_dir) / MODEL_FOLDER / "model.pt"
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(f".{target.name}.tmp-{os.getpid()}")
        shutil.copyfile(source, partial)
        os.replace(partial, target)
        for stage in STAGE_ORDER:  # `strobenet train` writes stage1/, end_to_end/, union/ beside model.pt
            losses = Path(source).parent / stage / "losses.csv"
            if losses.is_file():
                (target.parent / stage).mkdir(exist_ok=True)
                shutil.copyfile(losses, target.parent / stage / losses.name)
        self.load(train_data, config, out_dir)
        return {"sha256": sha256_of(target)}

    def after_fit(self, train_data: TrainData, config: AdapterConfig, out_dir: Path, log) -> None:
        """Per-part mesh levels as the profile's ``calibrate_parts`` asks: kept when the fit made them,
        else chosen on training items now (``strobenet.calibrate``, the fit's own rule and items) and
        cached in ``out_dir``; dropped when the profile does not ask for them."""
        model_config = self.model.config if hasattr(self.model, "config") else None  # None: a stand-in package
        if not config.settings.get("calibrate_parts"):
            if getattr(model_config, "mesh_part_thresholds", ()):
                self.model.config = model_config.replace(mesh_part_thresholds=())
            return
        if model_config is None:
            raise ValueError(f"{self.name}: the profile asks for per-part mesh levels (calibrate_parts) but the "
                             "package's model has no config to store them in")
        if model_config.mesh_part_thresholds:
            return
        path = Path(out_dir) / PART_LEVELS_FILE
        wanted = {"mesh_threshold": model_config.mesh_threshold, "views": train_data.views,
                  "items": int(config.settings.get("calibrate_items") or DEFAULT_ITEMS),
                  "criterion": config.settings.get("calibrate_criterion", "fscore")}
        try:
            cached = json.loads(path.read_text())
        except (OSError, ValueError):  # none yet, or unreadable: chosen (again) below
            cached = None
        if not (isinstance(cached, dict) and cached.get("for") == wanted and "result" in cached):
            calibrate = self.entry("strobenet.calibrate", "calibrate_threshold")
            log(f"{self.name} {train_data.category}: choosing per-part mesh levels on {wanted['items']} training "
                "items (cached in the fit)")
            result = calibrate(self.model, train_data.dataset, train_data.category, train_data.views,
                               wanted["items"], mode=config.settings.get("mode", "stroboscope"),
                               seed=train_data.seed, criterion=wanted["criterion"], parts=True)
            cached = {"for": wanted, "result": result}
            atomic_write_json(path, cached)
        # the fit's own shape level stays; only the parts' levels (capped by that same level) are added
        self.model.config = model_config.replace(mesh_part_thresholds=tuple(cached["result"]["part_levels"]))
        log(f"{self.name} {train_data.category}: per-part mesh levels {self.model.config.mesh_part_thresholds}")

    @property
    def fitted(self) -> dict:
        model_config = getattr(self.model, "config", None)
        level = getattr(model_config, "mesh_threshold", None)  # set by `strobenet calibrate`
        if level is None:
            return {}
        parts = getattr(model_config, "mesh_part_thresholds", ())
        return {"mesh_threshold": float(level), **({"mesh_part_thresholds": [float(t) for t in parts]} if parts else {})}

    def predict(self, views: list[View]) -> Prediction:
        if self.model is None:
            raise RuntimeError("strobenet: predict() before fit() or load()")
        rec = self.model.reconstruct(views)
        if self.setting == "input":  # the first view's articulation, from the model's own joint estimates
            mesh = rec.repose(list(rec.view_values[0]))
        else:
            mesh = rec.mesh_canonical
        parts = face_parts_from_vertices(mesh.faces, rec.vertex_parts) if len(mesh.faces) else None
        return Prediction(mesh=mesh, parts=parts, joints=list(rec.joints), joint_values=np.asarray(rec.view_values[0]),
                          extras={"vertex_parts": rec.vertex_parts})


class OccNetAdapter(PackageAdapter):
    requires = (("baselines.train", "train_occnet"), ("baselines.train", "OccNetRun"), ("baselines.api", "load_model"))
    issue = "issue 5 (baselines)"
    profile_package = "occnet"
    setting_specific_fit = True

    @property
    def num_views_supported(self) -> tuple[int, ...] | None:
        count = getattr(self.model, "num_views", None)
        return None if count is None else (int(count),)

    def _checkpoint(self, out_dir: Path) -> Path:
        return Path(out_dir) / MODEL_FOLDER / "checkpoint.pt"

    def check_settings(self, profile: str, settings: dict) -> None:
        profile_class = self.entry("baselines.train", "OccNetProfile")
        profile_class().override(settings)

    def fit(self, train_data: TrainData, config: AdapterConfig, out_dir: Path) -> None:
        train = self.entry("baselines.train", "train_occnet")
        run = self.entry("baselines.train", "OccNetRun")(
            method=self.name, data=str(train_data.dataset.root), category=train_data.category,
            num_views=train_data.views, profile=config.profile, seed=train_data.seed)
        out = Path(out_dir) / MODEL_FOLDER
        overrides = self.trainer_overrides(config, train_data.views)
        if train_data.processes > 1:
            args = ["--method", self.name, "--data", str(train_data.dataset.root), "--category", train_data.category,
                    "--views", str(train_data.views), "--profile", config.profile, "--out", str(out),
                    "--seed", str(train_data.seed), "--no-progress", *set_arguments(overrides)]
            args += ["--resume"] if self._resume(out) else []
            train_under_torchrun("baselines.train", args, train_data.processes, Path(out_dir) / TORCHRUN_LOG,
                                 train_data.inherited_fds)
        elif overrides:
            profile = self.entry("baselines.train", "OccNetProfile").load(config.profile, train_data.views)
            train(run, out, resume=self._resume(out), progress=False, profile=profile.override(overrides))
        else:
            train(run, out, resume=self._resume(out), progress=False)
        self.load(train_data, config, out_dir)

    def load(self, train_data: TrainData, config: AdapterConfig, out_dir: Path) -> None:
        self.model = self.entry("baselines.api", "load_model")(self._checkpoint(out_dir))
        self.setting = train_data.setting

    @property
    def fitted(self) -> dict:
        level = getattr(self.model, "level", None)  # chosen on training items by baselines.calibrate
        return {} if level is None else {"mesh_threshold": float(level)}

    def predict(self, views: list[View]) -> Prediction:
        if self.model is None:
            raise RuntimeError(f"{self.name}: predict() before fit() or load()")
        return Prediction(mesh=self.model.reconstruct(views))


@register_method("occnet-c")
class OccNetCAdapter(OccNetAdapter):
    settings = ("canonical",)
    description = "OccNet supervised with the canonical shape; fixed view count"


@register_method("occnet-f")
class OccNetFAdapter(OccNetAdapter):
    settings = ("input",)
    description = "OccNet supervised with the first view's articulation; fixed view count"
