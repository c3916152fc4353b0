"""Training items for StrobeNet: ``datagen`` multi-view items at the profile's image size.

:class:`StrobeNetDataset` wraps :class:`datagen.reader.MultiViewDataset` (whose view and pose
choice it reuses) and

- resizes every view to the network's (H, W): area interpolation for RGB, nearest
  (pixel-centre aligned) for the label maps (mask, NOCS, NAOCS, part ids), so labels are
  never blended across edges;
- keeps each instance, once read, in memory at that size (a 320x240 laptop set at 96x72
  needs about 1 GB), since decompressing full-size shards every step would cost more CPU
  than the network on this 2-core machine;
- has ``virtual_epochs`` copies of every (instance, pose) item, item ``i`` of copy ``e``
  choosing its views and occupancy points with epoch ``e``, so the epoch-free,
  resumable sampler of :mod:`training.loop` sees fresh view combinations while
  every index still names one exact item.

Items (numpy, collated into tensors by DataLoader): rgb (Q, 3, H, W) float32 [0, 1];
mask (Q, H, W) float32; nocs, naocs (Q, 3, H, W) float32 NOCS frame; part_ids (Q, H, W)
int64; joint_pivot, joint_axis (Q, J, 3) and joint_value (Q, J) float32 NOCS frame;
pose_index, view_index (Q,) int64; occ_canonical_points (N, 3) NAOCS / occ_posed_points
(N, 3) NOCS frame (first view's pose) with their labels (N,) float32; instance () int64;
views_used () int64: how many of the Q views the item's union uses (Q, or with
``random_view_count`` a count drawn uniformly from 1..Q per item, for the union stage).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from datagen.reader import Dataset, MultiViewDataset, open_dataset
from datagen.seeding import rng_for

#: Label maps resized with nearest-neighbour sampling (values must not be blended).
LABEL_FIELDS = ("mask", "nocs", "naocs", "part_ids")


# --------------------------------------------------------------------------- resizing
def resize_rgb(rgb: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(N, 3, H, W) float -> (N, 3, h, w) by area interpolation (box filter)."""
    if tuple(rgb.shape[-2:]) == tuple(size):
        return rgb
    return F.interpolate(rgb, size=size, mode="area")


def resize_labels(labels: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """(N, C, H, W) any dtype -> (N, C, h, w) by nearest sampling at pixel centres."""
    if tuple(labels.shape[-2:]) == tuple(size):
        return labels
    dtype = labels.dtype
    out = F.interpolate(labels.to(torch.float32), size=size, mode="nearest-exact")
    return out.to(dtype)


def crop_to_aspect(image: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Centre-crop (..., H, W) to the aspect ratio of ``size`` (h, w)."""
    h, w = image.shape[-2:]
    target = size[1] / size[0]
    if w / h > target:  # too wide
        new_w = max(1, round(h * target))
        left = (w - new_w) // 2
        return image[..., left:left + new_w]
    new_h = max(1, round(w / target))
    top = (h - new_h) // 2
    return image[..., top:top + new_h, :]


def mask_boxes(masks: torch.Tensor) -> torch.Tensor:
    """(N, H, W) masks -> (N, 4) float bounding boxes ``top, left, height, width`` in pixels of
    their foreground (> 0.5); NaN rows for empty masks."""
    boxes = torch.full((masks.shape[0], 4), float("nan"))
    for i, m in enumerate(masks > 0.5):
        rows, cols = m.any(1).nonzero()[:, 0], m.any(0).nonzero()[:, 0]
        if len(rows):
            boxes[i] = torch.tensor([rows[0], cols[0], rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1],
                                    dtype=torch.float32)
    return boxes


def object_fill(masks: torch.Tensor, aspect: float) -> torch.Tensor:
    """How much of each image its object fills: (N, H, W) masks -> (N,) the larger of the mask's
    bounding-box height / H and width / (H * ``aspect``), i.e. of a frame of aspect ``aspect`` (w / h)
    and the image's height (NaN for an empty mask). Training renders centre the object; the median
    of this over a training set is how large a photo's object must be made to look as they do."""
    return _box_fill(mask_boxes(masks), aspect, masks.shape[1])


def _box_fill(boxes: torch.Tensor, aspect: float, height: int) -> torch.Tensor:
    """(N, 4) boxes -> (N,) the larger of box height / ``height`` and width / (``height`` * aspect)."""
    return torch.maximum(boxes[:, 2], boxes[:, 3] / aspect) / height


def object_windows(masks: torch.Tensor, size: tuple[int, int], fill: float) -> torch.Tensor:
    """Per image, the window that frames its object as the training renders do: (N, H, W) masks
    -> (N, 4) int64 rows ``top, left, height, width`` in pixels of the image, of the aspect of
    ``size`` (h, w), centred on the mask's bounding box, which fills ``fill`` of it in its larger
    dimension (:func:`object_fill`). An empty mask gets the whole image (centre-cropped to the
    aspect). A window may reach past the image; :func:`crop_windows` pads there.
    """
    if not 0 < fill <= 1:
        raise ValueError(f"fill must be in (0, 1], got {fill}")
    _, height, width = masks.shape
    aspect = size[1] / size[0]
    out = []
    boxes = mask_boxes(masks)
    for (top, left, box_h, box_w), share in zip(boxes.tolist(), _box_fill(boxes, aspect, height).tolist(), strict=True):
        if math.isnan(share):
            h, cy, cx = min(height, width / aspect), height / 2, width / 2
        else:
            h, cy, cx = share * height / fill, top + box_h / 2, left + box_w / 2
        h = max(1, round(h))
        w = max(1, round(h * aspect))
        out.append([round(cy - h / 2), round(cx - w / 2), h, w])
    return torch.tensor(out, dtype=torch.int64).reshape(-1, 4)


def crop_windows(images: torch.Tensor, windows: torch.Tensor, size: tuple[int, int], labels: bool = False
                 ) -> torch.Tensor:
    """(N, C, H, W) images cut to their ``windows`` (N, 4: top, left, height, width) and resized
    to ``size`` (h, w): area interpolation for colour (the part past the image repeats its edge
    pixels), nearest for ``labels`` (0, i.e. background, past the image)."""
    out = []
    height, width = images.shape[-2:]
    for image, (top, left, h, w) in zip(images, windows.tolist(), strict=True):
        pads = (max(0, -left), max(0, left + w - width), max(0, -top), max(0, top + h - height))
        if any(pads):
            mode = "constant" if labels else "replicate"
            image = F.pad(image[None].to(torch.float32), pads, mode=mode)[0].to(image.dtype)
            top, left = top + pads[2], left + pads[0]
        window = image[None, :, top:top + h, left:left + w]
        out.append(resize_labels(window, size)[0] if labels else resize_rgb(window.to(torch.float32), size)[0])
    return torch.stack(out)


def prepare_views(rgb: list[torch.Tensor], size: tuple[int, int], masks: list[torch.Tensor | None] | None = None
                  ) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Photos of any size -> the network's input: each (3, H_i, W_i) float [0, 1] is centre-cropped
    to the aspect of ``size`` (h, w) and area-resized; masks (H_i, W_i) likewise with nearest
    sampling. Returns rgb (Q, 3, h, w) and masks (Q, h, w) float {0, 1} (None when none given)."""
    images = [resize_rgb(crop_to_aspect(x.to(torch.float32), size)[None], size)[0] for x in rgb]
    out_masks = None
    if masks is not None and any(m is not None for m in masks):
        if len(masks) != len(rgb) or any(m is None for m in masks):
            raise ValueError(f"give a mask for every image or none: {len(rgb)} images, "
                             f"{sum(m is not None for m in masks)} masks")
        resized = []
        for i, (m, x) in enumerate(zip(masks, rgb, strict=True)):
            if tuple(m.shape[-2:]) != tuple(x.shape[-2:]):
                raise ValueError(f"mask {i + 1} is {m.shape[-1]}x{m.shape[-2]} pixels, its image "
                                 f"{x.shape[-1]}x{x.shape[-2]}")
            resized.append(resize_labels(crop_to_aspect((m > 0.5).to(torch.float32), size)[None, None], size)[0, 0])
        out_masks = torch.stack(resized)
    return torch.stack(images).clamp(0.0, 1.0), out_masks


# --------------------------------------------------------------------------- cache
@dataclass
class InstanceCache:
    """One instance at the network's size. T poses, V views, h x w pixels, J joints, N points.

    rgb (T, V, 3, h, w) uint8; mask, part_ids (T, V, h, w) uint8; nocs, naocs (T, V, 3, h, w)
    float16; joint_pivot, joint_axis (T, J, 3), joint_value (T, J) float32; occ_canonical
    (N, 3) float16 + labels (N,) uint8; occ_posed (T, N, 3) float16 + labels (T, N) uint8.
    """

    rgb: np.ndarray
    mask: np.ndarray
    part_ids: np.ndarray
    nocs: np.ndarray
    naocs: np.ndarray
    joint_pivot: np.ndarray
    joint_axis: np.ndarray
    joint_value: np.ndarray
    occ_canonical_points: np.ndarray
    occ_canonical_labels: np.ndarray
    occ_posed_points: np.ndarray
    occ_posed_labels: np.ndarray

    @property
    def nbytes(self) -> int:
        return sum(v.nbytes for v in vars(self).values())


def load_instance(record, size: tuple[int, int]) -> InstanceCache:
    """Read every view of ``record`` (a :class:`datagen.reader.InstanceRecord`) at ``size`` (h, w)."""
    t, v = record.num_poses, record.num_views
    h, w = size

    def images(field: str) -> torch.Tensor:
        array = record.read(f"views/{field}")  # (T, V, H, W[, 3])
        tensor = torch.from_numpy(np.ascontiguousarray(array))
        if tensor.dim() == 4:
            tensor = tensor[..., None]
        return tensor.permute(0, 1, 4, 2, 3).flatten(0, 1)  # (T*V, C, H, W)

    rgb = resize_rgb(images("rgb").to(torch.float32), size).round().clamp(0, 255).to(torch.uint8)
    labels = {f: resize_labels(images(f), size) for f in LABEL_FIELDS}
    pivots = record.read("poses/joint_pivot").astype(np.float32).reshape(t, -1, 3)
    axes = record.read("poses/joint_axis").astype(np.float32).reshape(t, -1, 3)
    values = record.read("poses/joint_value").astype(np.float32).reshape(t, -1)
    can_points, can_labels = record.occupancy(None)
    posed_points, posed_labels = record.read("poses/occ_points"), record.read("poses/occ_labels")
    shape = lambda x, c: x.reshape(t, v, *([c] if c else []), h, w).numpy()  # noqa: E731
    return InstanceCache(
        rgb=shape(rgb, 3), mask=shape(labels["mask"][:, 0], 0), part_ids=shape(labels["part_ids"][:, 0], 0),
        nocs=shape(labels["nocs"], 3), naocs=shape(labels["naocs"], 3), joint_pivot=pivots, joint_axis=axes,
        joint_value=values, occ_canonical_points=np.asarray(can_points, np.float16),
        occ_canonical_labels=np.asarray(can_labels, np.uint8), occ_posed_points=np.asarray(posed_points, np.float16),
        occ_posed_labels=np.asarray(posed_labels, np.uint8))


class StrobeNetDataset(torch.utils.data.Dataset):
    """Q-view training/evaluation items of one category and split at ``image_size`` (h, w).

    root: dataset folder or :class:`datagen.reader.Dataset`; num_views: Q; mode: same_pose |
    stroboscope (see :class:`datagen.reader.MultiViewDataset`); occupancy_points: N points per
    shape per item (drawn without replacement from the stored ones; None = all);
    deterministic: one fixed choice per item (evaluation; then ``virtual_epochs`` is 1);
    virtual_epochs: copies of the item list with their own random choices (training);
    random_view_count: each item's ``views_used`` drawn from 1..Q (with its views and points).
    """

    def __init__(self, root: str | Dataset, category: str, split: str, num_views: int, image_size: tuple[int, int],
                 occupancy_points: int | None = 2048, mode: str = "stroboscope", seed: int = 0,
                 deterministic: bool = False, virtual_epochs: int = 64, random_view_count: bool = False):
        self.dataset = root if isinstance(root, Dataset) else open_dataset(root)
        self.base = MultiViewDataset(self.dataset, category, split, num_views, mode=mode, occupancy_points=None,
                                     seed=seed, deterministic=deterministic, fields=("mask",))
        if len(self.base) == 0:
            raise ValueError(f"{self.dataset.root}: no {split} items of category {category!r}")
        if virtual_epochs < 1:
            raise ValueError(f"virtual_epochs must be >= 1, got {virtual_epochs}")
        self.category, self.split, self.num_views = category, split, num_views
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.occupancy_points, self.seed, self.deterministic = occupancy_points, seed, deterministic
        self.virtual_epochs = 1 if deterministic else int(virtual_epochs)
        self.random_view_count = bool(random_view_count)
        self._cache: dict[int, InstanceCache] = {}

    def __repr__(self) -> str:
        return (f"StrobeNetDataset({str(self.dataset.root)!r}, {self.category!r}, {self.split!r}, "
                f"num_views={self.num_views}, {self.image_size[1]}x{self.image_size[0]}, "
                f"{self.num_items} items x {self.virtual_epochs}"
                + (", 1..Q views used" if self.random_view_count else "") + ")")

    @property
    def num_items(self) -> int:
        """(instance, pose) items, without the virtual copies."""
        return len(self.base)

    def __len__(self) -> int:
        return self.num_items * self.virtual_epochs

    def instance(self, index: int) -> InstanceCache:
        """The cached arrays of instance ``index`` (read on first use)."""
        if index not in self._cache:
            self._cache[index] = load_instance(self.base.record(index), self.image_size)
        return self._cache[index]

    def share_instances(self, other: StrobeNetDataset) -> None:
        """Use ``other``'s cached instances (the same dataset, category, split and image size)."""
        if (other.dataset.root, other.category, other.split, other.image_size) != \
                (self.dataset.root, self.category, self.split, self.image_size):
            raise ValueError(f"{other!r} holds other instances than {self!r}")
        self._cache = other._cache

    def preload(self, progress: bool = False) -> int:
        """Read every instance now; returns the bytes held."""
        from tqdm import tqdm

        for i in tqdm(range(len(self.base.instance_keys)), desc=f"load {self.split}", unit="instance",
                      disable=not progress):
            self.instance(i)
        return sum(c.nbytes for c in self._cache.values())

    def item_key(self, index: int):
        return self.base.item_key(index % self.num_items)

    def __getitem__(self, index: int) -> dict[str, np.ndarray]:
        index = int(index)
        if not 0 <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} items")
        epoch, item = divmod(index, self.num_items)
        self.base.set_epoch(epoch)
        poses, views = self.base.choose(item)
        instance, t0 = self.base._items[item]
        cache = self.instance(instance)
        out = {
            "rgb": cache.rgb[poses, views].astype(np.float32) / 255.0,
            "mask": cache.mask[poses, views].astype(np.float32),
            "nocs": cache.nocs[poses, views].astype(np.float32),
            "naocs": cache.naocs[poses, views].astype(np.float32),
            "part_ids": cache.part_ids[poses, views].astype(np.int64),
            "joint_pivot": cache.joint_pivot[poses],
            "joint_axis": cache.joint_axis[poses],
            "joint_value": cache.joint_value[poses],
            "pose_index": poses, "view_index": views, "instance": np.int64(instance),
            "views_used": np.int64(self.num_views),
        }
        key = self.base.instance_keys[instance]
        if self.random_view_count:
            rng = rng_for(self.seed, "strobenet-views-used", "fixed" if self.deterministic else epoch,
                          key.category, key.split, key.name, t0)
            out["views_used"] = np.int64(rng.integers(1, self.num_views + 1))
        for shape, points, labels in (("canonical", cache.occ_canonical_points, cache.occ_canonical_labels),
                                      ("posed", cache.occ_posed_points[t0], cache.occ_posed_labels[t0])):
            if self.occupancy_points is not None:
                if self.occupancy_points > len(points):
                    raise ValueError(f"occupancy_points={self.occupancy_points} > {len(points)} stored points")
                rng = rng_for(self.seed, "strobenet-occupancy", shape, "fixed" if self.deterministic else epoch,
                              key.category, key.split, key.name, t0)
                chosen = rng.choice(len(points), self.occupancy_points, replace=False)
                points, labels = points[chosen], labels[chosen]
            out[f"occ_{shape}_points"] = points.astype(np.float32)
            out[f"occ_{shape}_labels"] = labels.astype(np.float32)
        return out


# --------------------------------------------------------------------------- statistics
def category_statistics(dataset: Dataset, category, split: str = "train") -> dict[str, np.ndarray]:
    """Training-set statistics: ``axis_prior`` (J, 3), the mean unit joint axis (NOCS frame), and
    ``unit_scale`` (J,), NOCS-label units (radians or NOCS lengths) per manifest unit of each
    joint (deg: pi/180; m: 1/diagonal; fraction: limits span), which the model keeps as buffers;
    and ``object_fill`` (), the median :func:`object_fill` of the training views, which its run
    record keeps so that photos can be framed as the renders were (``reconstruct --framing``)."""
    j = category.num_joints
    axes = np.zeros((j, 3))
    scales = np.zeros(j)
    keys = dataset.instances(category.name, split)
    if not keys:
        raise ValueError(f"{dataset.root}: no {split} instances of {category.name!r} for the category statistics")
    fills = []
    for key in keys:
        record = dataset.instance(*key)
        masks = torch.from_numpy(np.ascontiguousarray(record.read("views/mask")))
        fills.append(object_fill(masks.flatten(0, 1), masks.shape[-1] / masks.shape[-2]))
        axes += record.read("poses/joint_axis").astype(np.float64).reshape(-1, j, 3).sum(0)
        lower, upper, _ = record.joint_limits()
        diagonal = record.nocs_frame.diagonal
        for k, spec in enumerate(category.joints):
            if spec.unit == "deg":
                scale = np.pi / 180.0
            elif spec.unit == "fraction":
                scale = upper[k] - lower[k]
            else:  # rad or m
                scale = 1.0
            if spec.type == "prismatic":
                scale /= diagonal
            scales[k] += scale / len(keys)
    norms = np.linalg.norm(axes, axis=-1, keepdims=True)
    axes = np.where(norms > 1e-9, axes / np.maximum(norms, 1e-12), np.array([1.0, 0.0, 0.0]))
    return {"axis_prior": axes.astype(np.float32), "unit_scale": scales.astype(np.float32),
            "object_fill": np.float32(np.nanmedian(torch.cat(fills).numpy()))}
