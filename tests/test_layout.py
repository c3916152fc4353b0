"""Dependencies point one way (shared/STYLE.md): datagen imports no model or benchmark code; the
shared training harness belongs to no method; a baseline never leans on the method it is
compared with; nobody imports benchmark."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package -> top-level packages of ours it must not import.
FORBIDDEN = {
    "datagen": {"training", "strobenet", "baselines", "benchmark"},
    "training": {"strobenet", "baselines", "benchmark"},
    "strobenet": {"baselines", "benchmark"},
    "baselines": {"strobenet", "benchmark"},
}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_dependencies_point_one_way(package):
    wrong = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for name in _imports(path):
            if name.split(".")[0] in FORBIDDEN[package]:
                wrong.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not wrong, "\n".join(wrong)


def test_urdf_writing_is_not_borrowed_from_the_procedural_generators():
    for path in sorted((ROOT / "strobenet").rglob("*.py")):
        assert not any(n.startswith("datagen.procedural") for n in _imports(path)), path
