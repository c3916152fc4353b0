"""Fault injection for ``datagen render`` / ``datagen verify``: how hostile or broken assets end.

Writes mutants of a PartNet-Mobility-shaped laptop (the test fixture) and renders each with tiny
settings in a subprocess, then classifies the outcome:

- ``refused``: exit 2 with one ``Error:`` line (what bad input must get);
- ``rendered``: exit 0 and ``datagen verify`` passes (the mutant was harmless);
- ``bad-success``: exit 0 but verify fails (the project accepted data it rejects);
- ``traceback`` / ``crash`` / ``timeout``: anything else.

    .venv/bin/python scripts/fault_inject.py --out /tmp/faults

(the renders run the ``datagen`` that the interpreter imports: another version of the code needs
its own environment).

Prints one line per mutant and the counts per outcome (a measurement, not a test).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.datagen.partnet_fixture import write_partnet_asset  # noqa: E402

TINY = ["--poses", "1", "--views", "1", "--resolution", "32x24", "--no-progress", "--workers", "1",
        "--test-instances", "0"]
TIMEOUT = 120


def _urdf_edit(pattern: str, replacement: str, count: int = 1):
    def edit(folder: Path) -> None:
        path = folder / "mobility.urdf"
        text = path.read_text()
        new = re.sub(pattern, replacement, text, count=count)
        assert new != text, pattern
        path.write_text(new)
    return edit


def _obj_edit(content: str):
    def edit(folder: Path) -> None:
        for obj in sorted((folder / "textured_objs").glob("*.obj"))[:1]:
            obj.write_text(content)
    return edit


def _fifo(folder: Path) -> None:
    obj = sorted((folder / "textured_objs").glob("*.obj"))[0]
    obj.unlink()
    os.mkfifo(obj)


def _all_objs(content: str):
    def edit(folder: Path) -> None:
        for obj in (folder / "textured_objs").glob("*.obj"):
            obj.write_text(content)
    return edit


def _many_links(count: int):
    def edit(folder: Path) -> None:
        path = folder / "mobility.urdf"
        extra = "".join(f'\t<link name="extra_{k}"/>\n\t<joint name="fx_{k}" type="fixed"><parent link="base"/>'
                        f'<child link="extra_{k}"/></joint>\n' for k in range(count))
        path.write_text(path.read_text().replace("</robot>", extra + "</robot>"))
    return edit


def _many_visuals(count: int):
    def edit(folder: Path) -> None:
        path = folder / "mobility.urdf"
        text = path.read_text()
        visual = re.search(r"\t\t<visual name=.*?</visual>\n", text, flags=re.S).group(0)
        path.write_text(text.replace(visual, visual * count, 1))
    return edit


def _mapping(parts: dict, joints: dict):
    return {"up": "+z", "front": "-x", "parts": parts, "joints": joints}


#: name -> (edit of the asset folder, optional --mapping dict)
MUTANTS = {
    "baseline (no fault)": (None, None),
    "limits lower == upper": (_urdf_edit(r'upper="[^"]*"', 'upper="-0.7"'), None),
    "limit lower -1e308": (_urdf_edit(r'lower="-0.7"', 'lower="-1e308"'), None),
    "limit lower > upper": (_urdf_edit(r'upper="[^"]*"', 'upper="-2.0"'), None),
    "limit NaN": (_urdf_edit(r'upper="[^"]*"', 'upper="nan"'), None),
    "axis 1e308": (_urdf_edit(r'<axis xyz="[^"]*"', '<axis xyz="1e308 1e308 0"'), None),
    "axis zero": (_urdf_edit(r'<axis xyz="[^"]*"', '<axis xyz="0 0 0"'), None),
    "origin NaN": (_urdf_edit(r'<origin xyz="[^"]*"', '<origin xyz="nan 0 0"'), None),
    "mesh scale 1e-300": (_urdf_edit(r'<mesh filename="([^"]*)"/>', r'<mesh filename="\1" scale="1e-300 1e-300 1e-300"/>'), None),
    "mesh scale 1e300": (_urdf_edit(r'<mesh filename="([^"]*)"/>', r'<mesh filename="\1" scale="1e300 1 1"/>'), None),
    "coordinates 1e30": (_obj_edit("v 1e30 0 0\nv 1e30 1 0\nv 1e30 0 1\nf 1 2 3\n"), None),
    "mesh of one point": (_all_objs("v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n"), None),
    "empty OBJ": (_obj_edit(""), None),
    "garbage OBJ": (_obj_edit("this is not a mesh\n\x00\x01"), None),
    "NaN vertex": (_obj_edit("v nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n"), None),
    "mesh path is a FIFO": (_fifo, None),
    "mesh path missing": (_urdf_edit(r'filename="textured_objs/original-0\.obj"', 'filename="textured_objs/none.obj"'), None),
    "mesh path escapes the folder": (_urdf_edit(r'filename="textured_objs/original-0\.obj"', 'filename="../../etc/passwd.obj"'), None),
    "malformed XML": (_urdf_edit(r"</robot>", "</robo"), None),
    "DOCTYPE entity": (_urdf_edit(r'<\?xml version="1.0" \?>', '<?xml version="1.0" ?><!DOCTYPE r [<!ENTITY a "b">]>'), None),
    "unknown joint type": (_urdf_edit(r'type="revolute"', 'type="planar"'), None),
    "mimic joint": (_urdf_edit(r"</joint>", '<mimic joint="joint_1"/></joint>'), None),
    "kinematic loop": (_urdf_edit(r'<parent link="base"/>', '<parent link="link_0"/>'), None),
    "5000 links": (_many_links(5000), None),
    "2000 visuals on a link": (_many_visuals(2000), None),
    "mapping renames a part": (None, _mapping({"base": ["link_1"], "screen": ["link_0"]}, {"lid": "joint_0"})),
    "mapping names a ghost link": (None, _mapping({"base": ["link_1"], "lid": ["ghost"]}, {"lid": "joint_0"})),
    "mapping closed value outside limits": (None, _mapping({"base": ["link_1"], "lid": ["link_0"]},
                                                           {"lid": {"joint": "joint_0", "closed": 9.0}})),
    "wrong model_cat": (lambda f: (f / "meta.json").write_text(json.dumps({"model_cat": "Microwave"})), None),
    "unknown semantic label": (lambda f: (f / "semantics.txt").write_text("link_0 hinge keyboard_cover\n"
                                                                          "link_1 free laptop_base\n"), None),
}


def classify(out: Path, mapping_path: Path | None, source: Path, env: dict) -> tuple[str, str]:
    args = [sys.executable, "-m", "datagen.cli", "render", "--category", "laptop", "--source", str(source),
            "--out", str(out), *TINY]
    if mapping_path is not None:
        args += ["--mapping", str(mapping_path)]
    start = time.perf_counter()
    try:
        result = subprocess.run(args, capture_output=True, text=True, timeout=TIMEOUT, env=env)
    except subprocess.TimeoutExpired:
        return "timeout", f"> {TIMEOUT} s"
    seconds = time.perf_counter() - start
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    if result.returncode == 2 and len(lines) == 1 and lines[0].startswith("Error:"):
        return "refused", f"{seconds:.1f} s: {lines[0][:140]}"
    if result.returncode == 0:
        verify = subprocess.run([sys.executable, "-m", "datagen.cli", "verify", str(out), "--no-progress"],
                                capture_output=True, text=True, timeout=TIMEOUT, env=env)
        if verify.returncode == 0:
            return "rendered", f"{seconds:.1f} s"
        return "bad-success", (verify.stdout + verify.stderr).strip().splitlines()[0][:140]
    if result.returncode < 0 or result.returncode > 128:
        return "crash", f"exit {result.returncode}"
    return "traceback", f"exit {result.returncode}: {(lines or [''])[-1][:140]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--only", help="run the mutants whose name contains this")
    args = parser.parse_args()
    env = {**os.environ}
    counts: Counter = Counter()
    for k, (name, (edit, mapping)) in enumerate(MUTANTS.items()):
        if args.only and args.only not in name:
            continue
        case = args.out / f"m{k:02d}"
        source = case / "src"
        folder = write_partnet_asset(source / "asset")
        if edit is not None:
            edit(folder)
        mapping_path = None
        if mapping is not None:
            mapping_path = case / "map.json"
            mapping_path.write_text(json.dumps(mapping))
        outcome, detail = classify(case / "data", mapping_path, source, env)
        counts[outcome] += 1
        print(f"{outcome:12s} {name:40s} {detail}", flush=True)
    print("counts:", dict(sorted(counts.items())))


if __name__ == "__main__":
    main()
