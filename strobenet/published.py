"""Published models: the small trained StrobeNets committed under ``models/`` (``models/index.toml``).

:func:`published_model` turns a name (``laptop``) into the checked path of its ``model.pt``: the
file must exist and match the sha256 the index records, so a truncated download or an edited
file is refused before it is loaded.
"""

from __future__ import annotations

from pathlib import Path

import tomllib

from datagen.verify import sha256_of

#: Where the published models live (the repository's ``models/`` folder).
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
INDEX_NAME = "index.toml"


def published_models(root: Path = MODELS_DIR) -> dict[str, dict]:
    """name -> {file, sha256, category, card} from ``root/index.toml`` ({} without an index)."""
    index = root / INDEX_NAME
    if not index.is_file():
        return {}
    with open(index, "rb") as f:
        entries = tomllib.load(f)
    for name, entry in entries.items():
        missing = [k for k in ("file", "sha256", "category") if k not in entry]
        if missing:
            raise ValueError(f"{index}: [{name}] lacks {', '.join(missing)}")
    return entries


def published_model(name: str, root: Path = MODELS_DIR) -> Path:
    """The checked ``model.pt`` of the published model ``name``."""
    entries = published_models(root)
    if name not in entries:
        valid = ", ".join(sorted(entries)) or "none (no models/index.toml)"
        raise ValueError(f"Unknown published model {name!r}. Valid values are: {valid}")
    path = root / entries[name]["file"]
    if not path.is_file():
        raise ValueError(f"published model {name!r}: {path} is missing (a checkout without its files?)")
    found = sha256_of(path)
    if found != entries[name]["sha256"]:
        raise ValueError(f"published model {name!r}: {path} has sha256 {found}, the index records "
                         f"{entries[name]['sha256']}; restore the file (git checkout -- {path.name})")
    return path
