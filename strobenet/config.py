"""Typed configuration of the StrobeNet model and of its training profiles.

- :class:`CategorySpec`: what the model must know of its category (parts, joints with
  their types, units, ranges and canonical values, the reconstruction volumes), read from a
  dataset manifest (``categories.<name>``) so that a checkpoint carries it.
- :class:`StrobeNetConfig`: every size and weight of the network and its losses.
- :class:`Profile`: a training profile from ``manifests/profiles/strobenet/<name>.toml``
  (model sizes, images, points, steps per stage, optimiser).

Everything here is JSON-able (``to_dict`` / ``from_dict``) and is saved beside every
checkpoint and output.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

from training.calibration import CRITERIA as CALIBRATE_CRITERIA  # what can choose the mesh level

#: Joint types the network can move (``datagen.kinematics.JOINT_TYPES``).
JOINT_TYPES = ("revolute", "prismatic")


@dataclass(frozen=True)
class JointSpec:
    """One joint of the category.

    name: joint name (as in the category manifest); type: revolute | prismatic.
    parent, child: part ids (1 = base; joint k moves part k + 2).
    unit: the manifest's unit for user-facing values (deg | rad | m | fraction).
    range: (low, high) sampling range in ``unit``; canonical: canonical value in ``unit``.
    """

    name: str
    type: str
    parent: int
    child: int
    unit: str
    range: tuple[float, float]
    canonical: float

    def __post_init__(self) -> None:
        if self.type not in JOINT_TYPES:
            raise ValueError(f"joint {self.name!r}: unknown type {self.type!r}. Valid values are: "
                             f"{', '.join(JOINT_TYPES)}")


@dataclass(frozen=True)
class CategorySpec:
    """name; parts (P,) names, base first; joints (J = P - 1); volumes as ((x, y, z), (x, y, z))
    low/high corners in the NOCS frame: ``canonical_volume`` holds canonical shapes (the padded
    unit cube), ``posed_volume`` every articulation of the category (from the dataset manifest)."""

    name: str
    parts: tuple[str, ...]
    joints: tuple[JointSpec, ...]
    canonical_volume: tuple[tuple[float, float, float], tuple[float, float, float]]
    posed_volume: tuple[tuple[float, float, float], tuple[float, float, float]]

    @property
    def num_parts(self) -> int:
        return len(self.parts)

    @property
    def num_joints(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @classmethod
    def from_manifest(cls, manifest: dict, name: str) -> CategorySpec:
        """From a dataset manifest's ``categories.<name>`` entry."""
        categories = manifest.get("categories", {})
        if name not in categories:
            raise ValueError(f"Unknown category {name!r} in this dataset. Valid values are: "
                             f"{', '.join(sorted(categories))}")
        info = categories[name]
        parts = tuple(info["parts"])
        joints = tuple(
            JointSpec(j["name"], j["type"], parts.index(j["parent"]) + 1, parts.index(j["child"]) + 1,
                      j.get("unit", "rad"), tuple(float(v) for v in j.get("range", (-math.inf, math.inf))),
                      float(j.get("canonical", 0.0)))
            for j in info["joints"])
        for k, joint in enumerate(joints):
            if joint.child != k + 2:
                raise ValueError(f"category {name!r}: joint {joint.name!r} must move part {k + 2}, "
                                 f"moves {joint.child}")
        box = lambda v: (tuple(float(x) for x in v[0]), tuple(float(x) for x in v[1]))  # noqa: E731
        return cls(name, parts, joints, box(info["canonical_volume"]), box(info["posed_volume"]))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> CategorySpec:
        joints = tuple(JointSpec(**{**j, "range": tuple(j["range"])}) for j in data["joints"])
        box = lambda v: (tuple(v[0]), tuple(v[1]))  # noqa: E731
        return cls(data["name"], tuple(data["parts"]), joints, box(data["canonical_volume"]),
                   box(data["posed_volume"]))


#: Values of :attr:`StrobeNetConfig.part_pixels`.
PART_PIXELS = ("image", "object", "both")


@dataclass(frozen=True)
class StrobeNetConfig:
    """Sizes, thresholds, loss weights and ablation switches of StrobeNet (``shared/METHOD.md``).

    Defaults are the paper's (the ``paper`` profile); profiles override fields.
    """

    category: CategorySpec
    # ---------------------------------------------------------------- stage 1 (2D, per view)
    image_size: tuple[int, int] = (240, 320)
    """(H, W) pixels the network sees; inputs are resized to it (area for RGB, nearest for labels)."""
    widths: tuple[int, ...] = (64, 128, 256, 512, 512)
    """Encoder channels per level (one 2x max-pool between levels; VGG16-like: 64/128/256/512/512);
    the decoder mirrors them with max-unpooling (SegNet) and skip concatenation. >= 2 levels."""
    convs_per_level: int = 2
    """3x3 conv + norm + ReLU layers per encoder and decoder level (1-3; VGG16 uses 2-3)."""
    norm: str = "batch"
    """Normalisation after each conv: batch | group (8 groups) | none."""
    feature_channels: int = 64
    """C: unsupervised per-pixel feature channels carried into stage 2 (>= 0)."""
    mask_threshold: float = 0.7
    """Foreground = sigmoid(mask logit) > this (0-1); those pixels become NOCS points."""
    # ---------------------------------------------------------------- stage 2 (IF-Net)
    grid_resolution: int = 128
    """R: voxels per axis of the grid the points are averaged into (spans ``grid_volume``)."""
    grid_volume: str = "posed"
    """Box the grid spans: posed (the category's posed volume: canonical AND re-posed inputs fit)."""
    ifnet_widths: tuple[int, ...] = (16, 32, 64, 128, 128)
    """3D CNN channels: the first at full resolution (1 conv), each next one after a 2x max-pool
    (2 convs each); IF-Net's 128^3 encoder is 16/32/64/128/128 (9 convs)."""
    neighbour_offset: float = 0.0722
    """Offset of the 6 extra samples per scale, in grid_sample's normalised units ([-1, 1] spans
    the grid; IF-Net's ``displacment`` value, i.e. 3.6% of the grid extent)."""
    decoder_hidden: tuple[int, ...] = (512, 256, 256)
    """Hidden widths of the per-point occupancy MLP (then 1 logit)."""
    local_features: bool = True
    """Ablation switch: False = the grid holds only point occupancy, no stage-1 features
    (the paper's "without local features")."""
    union_occupancy: str = "binary"
    """Grid channel 0: binary (1 where a voxel holds a point of any view) | support (the share of
    the input views with a point in the voxel, so that one view's stray points weigh less the
    more views there are; train with a union stage of varied view counts, ``union_steps``)."""
    voxel_offsets: bool = False
    """Three more grid channels: the mean position of each voxel's points relative to the voxel
    centre (not in the paper). At coarse grids a laptop lid is thinner than a voxel; these say
    where in the voxel its surface lies (``strobenet.ifnet.voxelize``)."""
    naocs_head: bool = False
    """Stage 1 also predicts each pixel's point at the canonical articulation (a NAOCS map, as
    ANCSH does; loss L1-style like NOCS, weight ``w_nocs``), and the canonical points stage 2 sees
    are those instead of the NOCS points moved back by the joint votes (not in the paper). The
    votes still re-pose the shape. Off in every profile. Measured on eyeglasses (benchmark README):
    moving a thin temple's NOCS back by a poorly predicted part and state puts it farther from its
    canonical place (0.32 NOCS units) than one constant point per part would (0.19); the head
    gave 0.28, and a full ``cpu`` fit with it CD x1000 7.42 / IoU 8.42% against 4.35 / 6.45."""
    posed_targets: bool = True
    """Also train stage 2 on the first view's articulation: the canonical points re-posed with
    that view's joint estimates must give the posed shape (the paper's network re-posing)."""
    stage2_split: bool = False
    """Cost saver for CPUs: with posed targets, the first half of each batch trains stage 2 on the
    canonical shape and the second half on the posed one (one grid per item, not two)."""
    # ---------------------------------------------------------------- losses (METHOD.md weights)
    w_nocs: float = 1.0
    w_mask: float = 0.1
    w_pivot: float = 1.0
    w_motion: float = 1.0
    w_consistency: float = 1.0
    """Pairwise joint consistency between views (0 = the paper's "without consistency" ablation)."""
    w_part: float = 1.0
    part_pixels: str = "image"
    """Pixels the part cross-entropy (L6) is taken over: image (every pixel, the background one of
    P + 1 classes) | object (the true object's pixels, among its P parts only: the choice that
    canonicalisation makes, and one where a thin part is not outweighed by the background: an
    eyeglasses temple is 0.2% of the image but 7% of the object, ``scripts/part_coverage.py``) |
    both (the sum of the two). Measured on eyeglasses (benchmark README): "object" alone also
    takes away what the background class teaches the shared trunk, and the mask head found no
    foreground after 1200 steps."""
    w_canonical: float = 1.0
    w_occupancy: float = 0.1
    """Occupancy BCE weight (the official code's 0.1), applied to the canonical and the posed term."""
    # ---------------------------------------------------------------- meshing
    mesh_resolution: int = 128
    """Marching-cubes samples per axis of the padded canonical cube (the paper: 128)."""
    mesh_threshold: float = 0.5
    """Occupancy probability of the surface."""
    mesh_part_thresholds: tuple[float, ...] = ()
    """Per-part surface levels, base first (``strobenet calibrate --parts``): a point is inside
    where its probability exceeds the level of the part of its nearest canonical point (the part
    its mesh vertex is skinned to); empty = ``mesh_threshold`` everywhere."""
    query_chunk: int = 65536
    """Occupancy queries per forward pass when meshing (memory only)."""

    def __post_init__(self) -> None:
        if len(self.widths) < 2 or min(self.widths) < 1:
            raise ValueError(f"widths must list >= 2 positive channel counts, got {self.widths}")
        if not 1 <= self.convs_per_level <= 3:
            raise ValueError(f"convs_per_level must be 1-3, got {self.convs_per_level}")
        if self.norm not in ("batch", "group", "none"):
            raise ValueError(f"Unknown norm {self.norm!r}. Valid values are: batch, group, none")
        if self.feature_channels < 0:
            raise ValueError(f"feature_channels must be >= 0, got {self.feature_channels}")
        if len(self.image_size) != 2 or min(self.image_size) < 2 ** (len(self.widths) - 1):
            raise ValueError(f"image_size (H, W) must be at least {2 ** (len(self.widths) - 1)} pixels for "
                             f"{len(self.widths)} levels, got {self.image_size}")
        if self.grid_resolution < 2 ** (len(self.ifnet_widths) - 1):
            raise ValueError(f"grid_resolution {self.grid_resolution} is too small for "
                             f"{len(self.ifnet_widths)} IF-Net scales")
        if self.union_occupancy not in ("binary", "support"):
            raise ValueError(f"Unknown union_occupancy {self.union_occupancy!r}. Valid values are: binary, support")
        if self.part_pixels not in PART_PIXELS:
            raise ValueError(f"Unknown part_pixels {self.part_pixels!r}. Valid values are: {', '.join(PART_PIXELS)}")
        if self.grid_volume not in ("posed",):
            raise ValueError(f"Unknown grid_volume {self.grid_volume!r}. Valid values are: posed")
        if not 0.0 < self.mask_threshold < 1.0 or not 0.0 < self.mesh_threshold < 1.0:
            raise ValueError("mask_threshold and mesh_threshold must lie in (0, 1)")
        if self.mesh_part_thresholds and (len(self.mesh_part_thresholds) != self.num_parts
                                          or not all(0.0 < t < 1.0 for t in self.mesh_part_thresholds)):
            raise ValueError(f"mesh_part_thresholds must give one level in (0, 1) per part ({self.num_parts}: "
                             f"{', '.join(self.category.parts)}), got {list(self.mesh_part_thresholds)}")

    # ------------------------------------------------------------------ derived sizes
    @property
    def num_parts(self) -> int:
        return self.category.num_parts

    @property
    def num_joints(self) -> int:
        return self.category.num_joints

    @property
    def head_channels(self) -> dict[str, int]:
        """Output channels of stage 1, in order: nocs 3, mask 1, parts P + 1, per joint 7, features C,
        then naocs 3 with :attr:`naocs_head`."""
        channels = {"nocs": 3, "mask": 1, "parts": self.num_parts + 1, "joints": 7 * self.num_joints,
                    "features": self.feature_channels}
        return channels | {"naocs": 3} if self.naocs_head else channels

    @property
    def grid_box(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        return self.category.posed_volume

    def to_dict(self) -> dict:
        data = asdict(self)
        data["category"] = self.category.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict) -> StrobeNetConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown StrobeNetConfig field(s) {sorted(unknown)}; valid fields are {sorted(known)}")
        data = dict(data)
        data["category"] = CategorySpec.from_dict(data["category"])
        for key in ("image_size", "widths", "ifnet_widths", "decoder_hidden", "mesh_part_thresholds"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)

    def replace(self, **changes) -> StrobeNetConfig:
        return replace(self, **changes)


# --------------------------------------------------------------------------- profiles
@dataclass(frozen=True)
class StageSchedule:
    """Steps of each training stage: ``stage1`` = stage 1 alone (2D losses + canonical points),
    then ``end_to_end`` = both stages with every loss, then ``union`` = stage 2 alone on unions
    of 1..``union_views`` views. Any may be 0 (epochs are converted to steps by the trainer when
    given as ``*_epochs``)."""

    stage1: int
    end_to_end: int
    union: int = 0


@dataclass(frozen=True)
class Profile:
    """A training profile (``manifests/profiles/strobenet/<name>.toml``).

    name; model: StrobeNetConfig field overrides; views: views per training item (Q);
    occupancy_points: query points per shape per item (canonical and posed each; 0 = all stored);
    stage1_steps/end_to_end_steps: optimiser steps (or ``*_epochs``: passes over the items);
    batch_size: items per step (end_to_end_batch_size for the end-to-end stage, None = the same);
    lr; betas; lr_schedule: constant | cosine (per stage, to 5% of lr; see training.loop);
    grad_clip (None = off); log_every/checkpoint_every: steps;
    mode: same_pose | stroboscope (the paper's: each view its own articulation);
    calibrate_items: after training, choose the mesh surface level on this many training items
    (``strobenet.calibrate``; 0 = keep the model's ``mesh_threshold``, the paper's 0.5);
    calibrate_criterion: what chooses it, fscore (surface F-score) | iou;
    calibrate_parts: also give each part its own level, by its own surface F-score and never above
    the shape's (``mesh_part_thresholds``; keeps a thin part the shape's level drops);
    union_steps: steps of the union stage (stage 1 frozen; stage 2 on the union of a random
    number of views, 1..union_views, per item; 0 = no union stage), union_batch_size its items
    per step (None = end_to_end_batch_size).
    A profile file's ``[by_views.N]`` table holds what a fit on N views takes instead of these
    values; :func:`load_strobenet_profile` applies it for the fit's view count.
    """

    name: str
    model: dict = field(default_factory=dict)
    views: int = 2
    occupancy_points: int = 2048
    stage1_steps: int | None = None
    end_to_end_steps: int | None = None
    stage1_epochs: float | None = None
    end_to_end_epochs: float | None = None
    batch_size: int = 1
    end_to_end_batch_size: int | None = None
    lr: float = 1e-4
    betas: tuple[float, float] = (0.5, 0.9)
    lr_schedule: str = "constant"
    grad_clip: float | None = None
    log_every: int = 10
    checkpoint_every: int = 200
    mode: str = "stroboscope"
    calibrate_items: int = 0
    calibrate_criterion: str = "fscore"
    calibrate_parts: bool = False
    union_steps: int = 0
    union_views: int = 6
    union_batch_size: int | None = None
    seed: int = 0
    description: str = ""

    def __post_init__(self) -> None:
        for stage in ("stage1", "end_to_end"):
            if (getattr(self, f"{stage}_steps") is None) == (getattr(self, f"{stage}_epochs") is None):
                raise ValueError(f"profile {self.name!r}: give exactly one of {stage}_steps, {stage}_epochs")
        if self.mode not in ("same_pose", "stroboscope"):
            raise ValueError(f"profile {self.name!r}: Unknown mode {self.mode!r}. Valid values are: "
                             "same_pose, stroboscope")
        if self.union_steps < 0 or self.union_views < 1:
            raise ValueError(f"profile {self.name!r}: union_steps must be >= 0 and union_views >= 1, got "
                             f"{self.union_steps} and {self.union_views}")
        if self.calibrate_criterion not in CALIBRATE_CRITERIA:
            raise ValueError(f"profile {self.name!r}: Unknown calibrate_criterion {self.calibrate_criterion!r}. "
                             f"Valid values are: {', '.join(CALIBRATE_CRITERIA)}")

    def schedule(self, items: int) -> StageSchedule:
        """Steps per stage for a training set of ``items`` items."""
        def steps(stage: str) -> int:
            fixed = getattr(self, f"{stage}_steps")
            if fixed is not None:
                return int(fixed)
            return int(math.ceil(getattr(self, f"{stage}_epochs") * items / self.stage_batch_size(stage)))
        return StageSchedule(steps("stage1"), steps("end_to_end"), int(self.union_steps))

    def stage_batch_size(self, stage: str) -> int:
        """Items per step of ``stage`` (stage1 | end_to_end | union)."""
        if stage == "union" and self.union_batch_size is not None:
            return self.union_batch_size
        if stage in ("end_to_end", "union") and self.end_to_end_batch_size is not None:
            return self.end_to_end_batch_size
        return self.batch_size

    def check_model_fields(self) -> None:
        """Raise ValueError unless every ``[model]`` field names a :class:`StrobeNetConfig` field."""
        known = {f.name for f in fields(StrobeNetConfig)} - {"category"}
        unknown = set(self.model) - known
        if unknown:
            raise ValueError(f"profile {self.name!r}: unknown [model] field(s) {sorted(unknown)}; "
                             f"valid fields are {sorted(known)}")

    def model_config(self, category: CategorySpec) -> StrobeNetConfig:
        self.check_model_fields()
        overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in self.model.items()}
        return StrobeNetConfig(category=category, **overrides)

    def to_dict(self) -> dict:
        return asdict(self)

    def override(self, options: dict) -> Profile:
        """This profile with ``options`` set: ``{"batch_size": 4, "model.voxel_offsets": True}``
        (``model.<field>`` sets a :class:`StrobeNetConfig` field); unknown fields are refused."""
        data, model = self.to_dict(), dict(self.model)
        for key, value in options.items():
            if key.startswith("model."):
                model[key[len("model."):]] = value
            elif key in data and key not in ("name", "model"):
                data[key] = value
            else:
                valid = sorted(set(data) - {"name", "model"})
                raise ValueError(f"profile {self.name!r}: unknown field {key!r} in --set; valid fields are "
                                 f"{', '.join(valid)} and model.<StrobeNetConfig field>")
        data["model"] = model
        profile = Profile.from_dict(self.name, data)
        profile.check_model_fields()
        return profile

    @classmethod
    def from_dict(cls, name: str, data: dict) -> Profile:
        data = dict(data)
        data.pop("name", None)
        train = data.pop("train", {})
        known = {f.name for f in fields(cls)} - {"name"}
        merged = {**data, **train}
        unknown = set(merged) - known
        if unknown:
            raise ValueError(f"profile {name!r}: unknown field(s) {sorted(unknown)}; valid fields are {sorted(known)}")
        if "betas" in merged:
            merged["betas"] = tuple(merged["betas"])
        return cls(name=name, **merged)


def load_strobenet_profile(name: str, views: int | None = None) -> Profile:
    """The profile ``manifests/profiles/strobenet/<name>.toml`` as a fit on ``views`` views trains
    with it (its ``[by_views.N]`` table applied: ``datagen.categories.load_profile``; None: the
    profile's own values); unknown names list the valid ones."""
    from datagen.categories import load_profile

    return Profile.from_dict(name, load_profile("strobenet", name, views))
