"""Degenerate and hostile assets end in one clear error naming the file, never a hang, a NaN deep
inside, or a render that verify then rejects (datagen/urdf.py limits, datagen/render/job.py checks)."""

from __future__ import annotations

import json
import os
import threading

import pytest
from click.testing import CliRunner

from datagen.cli import main
from datagen.urdf import AssetError, LoadLimits, load_articulated

from .partnet_fixture import write_partnet_asset
from .test_urdf import joint, link, mesh, robot, visual, write_urdf

BOX = '<box size="0.2 0.1 0.3"/>'
TINY = ["--poses", "1", "--views", "1", "--resolution", "32x24", "--no-progress", "--workers", "1"]


def _two_links(tmp_path, base_geometry=BOX, lid_geometry=BOX, axis=(0, 0, 1), limit=(0.0, 1.0)):
    return write_urdf(tmp_path, robot(link("body", visual(base_geometry)), link("lid", visual(lid_geometry)),
                                      joint("hinge", "revolute", "body", "lid", axis=axis, limit=limit)))


def _obj(path, vertices, faces):
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))


@pytest.mark.parametrize(("scale", "message"), [
    ("1e-300 1e-300 1e-300", r"expected scale= factors of magnitude within"),
    ("1e300 1 1", r"expected scale= factors of magnitude within"),
])
def test_extreme_mesh_scales_are_refused(tmp_path, scale, message):
    _obj(tmp_path / "m.obj", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)])
    urdf = _two_links(tmp_path, lid_geometry=mesh("m.obj").replace("/>", f' scale="{scale}"/>'))
    with pytest.raises(AssetError, match=message):
        load_articulated(urdf)


def test_far_away_coordinates_are_refused_naming_the_link(tmp_path):
    _obj(tmp_path / "far.obj", [(1e30, 0, 0), (1e30, 1, 0), (1e30, 0, 1)], [(0, 1, 2)])
    urdf = _two_links(tmp_path, lid_geometry=mesh("far.obj"))
    with pytest.raises(AssetError, match=r'link "lid": vertex coordinates reach 1e\+30 m'):
        load_articulated(urdf)


def test_a_huge_axis_is_normalised_not_overflowed(tmp_path):
    urdf = _two_links(tmp_path, axis=(1e308, 1e308, 0))
    obj = load_articulated(urdf)
    assert obj.joints[0].axis == pytest.approx([2 ** -0.5, 2 ** -0.5, 0])


def test_a_one_point_mesh_is_refused(tmp_path):
    _obj(tmp_path / "point.obj", [(0.1, 0.1, 0.1)] * 3, [(0, 1, 2)])
    urdf = _two_links(tmp_path, lid_geometry=mesh("point.obj"))
    with pytest.raises(AssetError, match=r'part "lid" \(links lid\): every triangle is degenerate'):
        load_articulated(urdf)


def test_absurd_limits_are_refused(tmp_path):
    urdf = _two_links(tmp_path, limit=(-1e308, 1.0))
    with pytest.raises(AssetError, match=r"expected limits within \+-10000"):
        load_articulated(urdf)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_mesh_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "pipe.obj")
    urdf = _two_links(tmp_path, lid_geometry=mesh("pipe.obj"))
    outcome = {}

    def load():
        try:
            load_articulated(urdf)
        except AssetError as error:
            outcome["error"] = str(error)

    thread = threading.Thread(target=load, daemon=True)
    thread.start()
    thread.join(10)
    assert not thread.is_alive(), "loading a FIFO blocked"
    assert "expected a regular file, got a FIFO (named pipe)" in outcome["error"]


def test_link_visual_and_triangle_limits_name_the_limit(tmp_path, monkeypatch):
    many = write_urdf(tmp_path / "many", robot(*(link(f"l{k}") for k in range(30))))
    monkeypatch.setenv("DATAGEN_LIMITS", "links=20")
    with pytest.raises(AssetError, match=r"30 links exceed the limit of 20 \(raise it with DATAGEN_LIMITS"):
        load_articulated(many)
    monkeypatch.setenv("DATAGEN_LIMITS", "visuals=3")
    crowded = write_urdf(tmp_path / "crowded", robot(link("body", *(visual(BOX) for _ in range(5)))))
    with pytest.raises(AssetError, match=r"5 <visual> elements exceed the limit of 3"):
        load_articulated(crowded)
    monkeypatch.setenv("DATAGEN_LIMITS", "triangles=20")
    with pytest.raises(AssetError, match=r"more than 20 triangles"):
        load_articulated(_two_links(tmp_path / "two"))
    monkeypatch.setenv("DATAGEN_LIMITS", "bogus=3")
    with pytest.raises(AssetError, match=r'DATAGEN_LIMITS: unknown limit "bogus"'):
        LoadLimits.from_environment()


def test_file_size_limit(tmp_path, monkeypatch):
    urdf = _two_links(tmp_path)
    monkeypatch.setenv("DATAGEN_LIMITS", "file_bytes=100")
    with pytest.raises(AssetError, match=r"bytes exceeds the limit of 100 bytes"):
        load_articulated(urdf)


def test_render_limit_option_reaches_the_loader(tmp_path):
    write_partnet_asset(tmp_path / "src" / "a")
    result = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--test-instances", "0", "--limit", "triangles=50", "--out",
                                       str(tmp_path / "d"), *TINY])
    assert result.exit_code == 2 and "more than 50 triangles" in result.output
    assert "DATAGEN_LIMITS" not in os.environ


def test_degenerate_assets_are_skipped_under_on_broken_skip(tmp_path):
    write_partnet_asset(tmp_path / "src" / "good")
    bad = write_partnet_asset(tmp_path / "src" / "bad", index=1)
    for obj in (bad / "textured_objs").glob("*.obj"):
        _obj(obj, [(0.0, 0.0, 0.0)] * 3, [(0, 1, 2)])  # every mesh collapses to one point
    out = tmp_path / "data"
    result = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--test-instances", "0", "--on-broken", "skip", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["broken_assets"]) == 1 and "every triangle is degenerate" in manifest["broken_assets"][0]


def test_degenerate_limits_are_refused_before_rendering(tmp_path):
    folder = write_partnet_asset(tmp_path / "src" / "stuck", offset=0.0)
    urdf = folder / "mobility.urdf"
    urdf.write_text(urdf.read_text().replace('upper="3.0"', 'upper="0.0"'))
    result = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--test-instances", "0", "--out", str(tmp_path / "d"), *TINY])
    assert result.exit_code == 2
    assert "stuck" in result.output and "leave none of the category's range" in result.output
    assert not (tmp_path / "d" / "manifest.json").exists()


def test_a_mapping_error_names_the_mapping_file_and_the_asset(tmp_path):
    write_partnet_asset(tmp_path / "src" / "10211")
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"parts": {"base": ["link_1"], "lid": ["ghost"]}, "joints": {"lid": "joint_0"}}))
    result = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--mapping", str(mapping), "--test-instances", "0",
                                       "--out", str(tmp_path / "d"), *TINY])
    assert result.exit_code == 2
    assert f"{mapping} (asset 10211): parts[\"lid\"]: link \"ghost\" is not in the URDF" in result.output
