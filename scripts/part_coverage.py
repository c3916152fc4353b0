"""How many pixels each part of a dataset's objects covers, and how often an object is cut by the frame.

    .venv/bin/python scripts/part_coverage.py data/benchmark/<dataset>
    .venv/bin/python scripts/part_coverage.py data/a data/b --category eyeglasses --split train

Per category and split of each dataset, from its ground-truth part ids (``views/part_ids``): the
mean object area in pixels and as a share of the image, each part's mean and median pixels, the
share of views whose object touches the image border (a camera too close for the category cuts
parts off), and how much larger the object would be in an image cropped to its box (10% margin
each side, at the image's aspect) and resized back: what an object-centred crop would give at no
cost in network input pixels. Made to size the camera and resolution of a category with thin
parts (the benchmark README's eyeglasses section): a part of some 20 pixels is hard for a 2D
network to see at all. No model is needed; it reads the labels only.
"""

from __future__ import annotations

import click
import numpy as np


def coverage(dataset, category: str, split: str) -> dict | None:
    """{"views", "size", "image_px", "object_px", "parts": {name: (mean px, median px)}, "border",
    "crop_gain": (median, 10th, 90th percentile)} over every view of ``category``'s ``split`` in
    ``dataset`` (an open :class:`datagen.reader.Dataset`); None when the split has no instances."""
    keys = dataset.instances(category, split)
    if not keys:
        return None
    names = dataset.instance(category, split, keys[0].name).part_names
    counts, border, gains = [], [], []
    for key in keys:
        ids = dataset.instance(category, split, key.name).read("views/part_ids")  # (T, V, H, W), 0 = background
        ids = ids.reshape(-1, *ids.shape[-2:])
        counts.append(np.stack([(ids == p).sum(axis=(1, 2)) for p in range(1, len(names) + 1)], axis=1))
        fg = ids > 0
        border.append(fg[:, 0].any(1) | fg[:, -1].any(1) | fg[:, :, 0].any(1) | fg[:, :, -1].any(1))
        gains += [crop_gain(view) for view in fg if view.any()]
    counts, border = np.concatenate(counts), np.concatenate(border)
    height, width = ids.shape[-2:]
    return {"views": len(counts), "image_px": height * width, "size": (width, height),
            "object_px": float(counts.sum(1).mean()),
            "parts": {name: (float(counts[:, p].mean()), float(np.median(counts[:, p]))) for p, name in enumerate(names)},
            "border": float(border.mean()),
            "crop_gain": tuple(float(np.percentile(gains, q)) for q in (50, 10, 90)) if gains else None}


def crop_gain(foreground: np.ndarray, margin: float = 0.1) -> float:
    """How many times larger (in area) the object of the (H, W) mask ``foreground`` is after
    cropping the image to the object's box, widened by ``margin`` of its size on each side and then
    to the image's aspect, and resizing the crop to (H, W); 1 when that box is the whole image or more."""
    height, width = foreground.shape
    rows, cols = np.nonzero(foreground)
    box_h = (rows.max() - rows.min() + 1) * (1 + 2 * margin)
    box_w = (cols.max() - cols.min() + 1) * (1 + 2 * margin)
    box_h, box_w = max(box_h, box_w * height / width), max(box_w, box_h * width / height)
    return max(1.0, height * width / (box_h * box_w))


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("data", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option("--category", default=None, help="Default: every category of each dataset.")
@click.option("--split", type=click.Choice(["train", "test"]), default=None, help="Default: both.")
def main(data, category, split):
    """Print the part coverage of each DATA folder (a datagen dataset)."""
    from datagen.reader import open_dataset

    for root in data:
        dataset = open_dataset(root)
        if category is not None and category not in dataset.categories:
            raise click.BadParameter(f"{root} has no category {category!r} (it has {', '.join(dataset.categories)})",
                                     param_hint="--category")
        for name in [category] if category else dataset.categories:
            for part_split in [split] if split else ["train", "test"]:
                c = coverage(dataset, name, part_split)
                if c is None:
                    continue
                width, height = c["size"]
                parts = ", ".join(f"{p} {mean:.1f} (median {median:.0f})" for p, (mean, median) in c["parts"].items())
                click.echo(f"{root} {name} {part_split}: {c['views']} views at {width}x{height}; object "
                           f"{c['object_px']:.1f} px ({100 * c['object_px'] / c['image_px']:.2f}% of the image); "
                           f"parts (px) {parts}; touching the border in {100 * c['border']:.1f}% of the views; "
                           + ("cropped to its box: {:.1f}x larger (median; 10-90%: {:.1f}-{:.1f}x)".format(*c["crop_gain"])
                              if c["crop_gain"] else "no view shows the object"))


if __name__ == "__main__":
    main()
