"""The one interface through which the benchmark knows a method, and the registry of methods by name.

A method is fitted once per category on the training split, then asked for one
:class:`Prediction` per test sample from a list of views:

>>> method = get_method("mean-shape")()                  # a fresh, unfitted instance
>>> method.fit(train_data, method.config_class(), out_dir)  # or .load(train_data, config, out_dir)
>>> prediction = method.predict(views)                   # views: list of dicts, see View below

Predictions live in the NOCS frame of the instance (``shared/METHOD.md``): the canonical
articulation for ``setting="canonical"``, the first view's articulation for ``"input"``.
Methods register with :func:`register_method`; the built-in ones (``mean-shape`` and the
adapters of ``strobenet``, ``occnet-c``, ``occnet-f``) register when the registry is first read.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import trimesh

from benchmark.ground_truth import SETTINGS
from benchmark.metrics.iou import OccupancyFunction
from datagen.frames import JointLabel
from datagen.reader import Dataset

#: Modules whose import registers the built-in methods (imported lazily, on first lookup).
BUILTIN_MODULES = ("benchmark.mean_shape", "benchmark.adapters")

#: A view handed to :meth:`Method.predict`: only what a camera gives.
#:   "rgb": (3, H, W) float32 in [0, 1], display values (``MultiViewDataset``'s ``rgb`` of one view).
#: No masks, NOCS, poses or ground-truth ids: the benchmark never leaks labels to a method.
View = dict[str, np.ndarray]


@dataclass
class Prediction:
    """What a method returns for one sample, NOCS frame of the instance.

    mesh: the reconstruction (``trimesh.Trimesh``), or None.
    occupancy: points (N, 3) float64 -> (N,) bool or probabilities in [0, 1], or None;
        when given, IoU uses it and Chamfer uses the benchmark's marching-cubes mesh of it
        (unless ``mesh`` is given too).
    parts: optional (F,) int part id per face of ``mesh`` (1 = base, 2..P the moving parts in
        the category's order); scored by the part Chamfer.
    joints: optional estimated joints at the canonical articulation (``JointLabel``, NOCS frame,
        one per joint of the category in its order; value unused).
    joint_values: optional (J,) float, the estimated joint values of the FIRST view's
        articulation relative to canonical (radians / NOCS units), scored by the joint-state error.
    mesh and occupancy both None is an empty prediction: scored IoU 0 and the run's worst CD,
    counted as a failure.
    """

    mesh: trimesh.Trimesh | None = None
    occupancy: OccupancyFunction | None = None
    parts: np.ndarray | None = None
    joints: list[JointLabel] | None = None
    joint_values: np.ndarray | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mesh is not None and not isinstance(self.mesh, trimesh.Trimesh):
            raise ValueError(f"Prediction.mesh must be a trimesh.Trimesh or None, got {type(self.mesh).__name__}")
        if self.occupancy is not None and not callable(self.occupancy):
            raise ValueError("Prediction.occupancy must be a callable (points (N, 3) -> (N,)) or None")
        if self.parts is not None:
            faces = None if self.mesh is None else len(self.mesh.faces)
            self.parts = np.asarray(self.parts, dtype=np.int64)
            if faces is None or self.parts.shape != (faces,):
                raise ValueError(f"Prediction.parts must hold one part id per face of mesh ({faces}), "
                                 f"got shape {self.parts.shape}")
        if self.joint_values is not None:
            self.joint_values = np.asarray(self.joint_values, dtype=np.float64).reshape(-1)

    @property
    def empty(self) -> bool:
        return self.occupancy is None and (self.mesh is None or len(self.mesh.faces) == 0)


@dataclass(frozen=True)
class TrainData:
    """What :meth:`Method.fit` trains on.

    dataset: the opened dataset; category: the one category to fit; split: "train".
    setting: "canonical" or "input" (what the predictions will be scored against).
    views: training view count (None: the method does not train on views).
    seed: the global seed (derive every generator from it); profile: "smoke" | "cpu" | "paper",
    the name of the method's own profile file under ``manifests/profiles/``.
    ablation: None or the name of a paper ablation the method supports.
    processes: training processes on this machine; above 1 a method that can trains under
    ``torchrun`` (PyTorch DDP) — how it trains, not what: the fit's config is the same.
    lock_fd: the open descriptor of the fit folder's lock while :meth:`Method.fit` runs (None
    otherwise). A method that trains in a subprocess passes it on (``pass_fds``) so the folder
    stays locked for as long as that trainer lives, even if this process is killed first.
    """

    dataset: Dataset
    category: str
    setting: str
    views: int | None
    seed: int
    profile: str
    split: str = "train"
    ablation: str | None = None
    processes: int = 1
    lock_fd: int | None = None

    @property
    def inherited_fds(self) -> tuple[int, ...]:
        """The descriptors a trainer subprocess must inherit (see ``lock_fd``)."""
        return () if self.lock_fd is None else (self.lock_fd,)


class MethodUnavailableError(NotImplementedError):
    """A registered method whose implementation is not installed or not written yet."""


@dataclass(frozen=True)
class NoConfig:
    """A method without options."""


class Method(ABC):
    """A reconstruction method as the benchmark sees it (one instance per fitted category).

    Class attributes:
        name: the registry name (set by :func:`register_method`).
        config_class: the dataclass of the method's options (saved and hashed in every report).
        settings: the settings it can be scored in.
        ablations: names of paper ablations it supports (``--ablation``).
        uses_images: False for baselines that ignore the views (``mean-shape``).
        setting_specific_fit: True when ``fit`` depends on the setting (so a fit is not shared).
        predicts_joints / predicts_parts: whether its predictions carry joints (``joints``,
            ``joint_values``) / part labels (``parts``); where False, reports give those metrics
            as absent (null), not as zero or as failures.
    """

    name: ClassVar[str] = ""
    config_class: ClassVar[type] = NoConfig
    settings: ClassVar[tuple[str, ...]] = SETTINGS
    ablations: ClassVar[tuple[str, ...]] = ()
    uses_images: ClassVar[bool] = True
    setting_specific_fit: ClassVar[bool] = False
    predicts_joints: ClassVar[bool] = False
    predicts_parts: ClassVar[bool] = False
    description: ClassVar[str] = ""
    #: True when a trained model can stand for a fit (``benchmark run --model``, :meth:`import_fit`).
    imports_models: ClassVar[bool] = False

    @property
    def num_views_supported(self) -> tuple[int, ...] | None:
        """View counts :meth:`predict` accepts (None = any number); may depend on the fit."""
        return None

    @property
    def fitted(self) -> dict:
        """What the fit chose beyond its config (e.g. a tuned surface level), JSON-ready; saved per
        category in every run report so a number can be traced to it."""
        return {}

    def make_config(self, profile: str, overrides: dict | None = None, views: int | None = None):
        """The method's config for ``profile`` with ``overrides`` (field -> value) applied, for a
        fit on ``views`` training views (None: a method without images, or the profile's own
        values; a method whose profile has settings by view count resolves them here)."""
        return make_dataclass_config(self.config_class, overrides or {}, self.name)

    def fit_identity(self, config) -> dict:
        """What names a fit of ``config`` (hashed into its folder's key): the whole config, unless
        some of it is applied to a finished fit by :meth:`after_fit` and so needs no new fit."""
        return asdict(config)

    def after_fit(self, train_data: TrainData, config, out_dir: Path, log: Callable[[str], None]) -> None:
        """Apply what ``config`` settles after training (e.g. how the mesh level is chosen) to the
        fit just made or reloaded from ``out_dir``; anything it computes is cached there. Default: nothing."""
        return None

    @abstractmethod
    def fit(self, train_data: TrainData, config, out_dir: Path) -> None:
        """Train on ``train_data`` and write everything :meth:`load` needs under ``out_dir``."""

    def load(self, train_data: TrainData, config, out_dir: Path) -> None:
        """Restore the finished :meth:`fit` of the same arguments from ``out_dir``; raise ValueError
        when what is there is corrupt or was fitted otherwise. The default cannot: fit again."""
        raise NotImplementedError(f"{self.name} cannot reload a fit")

    def import_fit(self, source: Path, train_data: TrainData, config, out_dir: Path) -> dict:
        """Make ``out_dir`` hold the fit that the trained model file ``source`` stands for, as
        :meth:`fit` would have left it, and load it; return the stored copy's ``{"sha256"}`` (the
        harness adds the file's name, :func:`benchmark.harness.recorded_path`).
        Raise ValueError naming the field when ``source`` was trained otherwise than this fit
        would be (another profile, seed, view count, ablation or data recipe), before writing
        anything. The default cannot (only methods with ``imports_models``)."""
        raise NotImplementedError(f"{self.name} cannot stand a trained model in for a fit")

    @abstractmethod
    def predict(self, views: list[View]) -> Prediction:
        """One reconstruction from ``views`` (see :data:`View`), NOCS frame."""


def make_dataclass_config(config_class: type, values: dict, method: str):
    """``config_class(**values)``; an unknown field lists the valid ones, a bad value says why."""
    valid = [f.name for f in fields(config_class)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"Unknown option(s) {', '.join(unknown)} for method {method!r}. Valid values are: "
                         f"{', '.join(valid) or '(none)'}")
    try:
        return config_class(**values)
    except TypeError as error:
        raise ValueError(f"method {method!r}: bad option value: {error}") from error


_REGISTRY: dict[str, type[Method]] = {}
_BUILTINS_LOADED = False


def register_method(name: str) -> Callable[[type[Method]], type[Method]]:
    """Class decorator: register a :class:`Method` subclass under ``name`` (a duplicate raises)."""

    def decorate(cls: type[Method]) -> type[Method]:
        if not (isinstance(cls, type) and issubclass(cls, Method)):
            raise TypeError(f"register_method({name!r}) expects a Method subclass, got {cls!r}")
        if name in _REGISTRY:
            raise ValueError(f"A method is already registered as {name!r} ({_REGISTRY[name].__module__}."
                             f"{_REGISTRY[name].__qualname__})")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return decorate


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        for module in BUILTIN_MODULES:
            importlib.import_module(module)


def method_names() -> list[str]:
    """Registered method names, sorted."""
    _load_builtins()
    return sorted(_REGISTRY)


def get_method(name: str) -> type[Method]:
    """The method class registered as ``name``; an unknown name lists the valid ones."""
    _load_builtins()
    if name not in _REGISTRY:
        raise ValueError(f"Unknown method {name!r}. Valid values are: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def unregister_method(name: str) -> None:
    """Remove ``name`` from the registry (for tests that register throwaway methods)."""
    _REGISTRY.pop(name, None)
