"""``datagen render`` from the command line: resume after kill -9, bad input."""

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from datagen.cli import main

from .conftest import dataset_arrays

TINY = ["--category", "box_lid", "--poses", "2", "--views", "2", "--instances", "3", "--test-instances", "1",
        "--resolution", "64x48", "--no-progress"]


def _render(args):
    return CliRunner().invoke(main, ["render", *args])


def test_cli_render_writes_a_dataset(box_lid_manifests, tmp_path):
    result = _render([*TINY, "--out", str(tmp_path / "d")])
    assert result.exit_code == 0, result.output
    assert "16 views" in result.output
    assert (tmp_path / "d" / "manifest.json").exists()


@pytest.mark.parametrize("args, message", [
    (["--category", "toaster"], "Unknown value toaster. Valid values are: all, box_lid"),
    (["--category", "box_lid", "--poses", "0"], "--poses"),
    (["--category", "box_lid", "--views", "-1"], "--views"),
    (["--category", "box_lid", "--instances", "-2"], "--instances"),
    (["--category", "box_lid", "--resolution", "320by240"], "expected WIDTHxHEIGHT"),
    (["--category", "box_lid", "--shard", "4/4"], "expected 0 <= i < N"),
    (["--recipe", "nonexistent"], "Unknown recipe 'nonexistent'"),
    (["--category", "box_lid", "--renderer", "sapien", "--antialias"], "antialias is a pyrender option"),
    ([], "give --category, --recipe or --source"),
])
def test_bad_input_exits_2_and_writes_nothing(box_lid_manifests, tmp_path, args, message):
    out = tmp_path / "d"
    result = _render([*args, "--out", str(out), "--no-progress"])
    assert result.exit_code == 2
    assert message in result.output
    assert not out.exists()


def test_unwritable_output_is_a_clean_error(box_lid_manifests, tmp_path):
    if os.geteuid() == 0:
        target = "/proc/datagen-out"  # root ignores permission bits; /proc refuses new folders
    else:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        target = str(locked / "d")
    result = _render([*TINY, "--out", target])
    assert result.exit_code == 2
    assert "Error:" in result.output and "Traceback" not in result.output


def test_rerun_removes_partial_files_a_kill_left_beside_a_complete_shard(box_lid_manifests, tmp_path):
    # a kill after a shard's rename into place, before its instance files are deleted, leaves them
    out = tmp_path / "d"
    assert _render([*TINY, "--out", str(out)]).exit_code == 0
    shard = out / "box_lid" / "train" / "shard-00000.h5"
    before = shard.read_bytes()
    stale = [shard.with_name(f"{shard.name}.partial-train_00002-99999"), shard.with_name(f"{shard.name}.partial-99999")]
    for path in stale:
        path.write_bytes(b"left by a killed run")
    other = shard.with_name("notes.partial-1")  # not a partial file of a shard: kept
    other.write_text("mine")
    result = _render([*TINY, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert not [path for path in stale if path.exists()]
    assert shard.read_bytes() == before and other.read_text() == "mine"


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])  # 2: killed with instance files of the test shard about
def test_kill_9_then_rerun_gives_the_uninterrupted_dataset(box_lid_manifests, tmp_path, workers):
    killed = tmp_path / "killed"
    # 3 train instances fill shard 0; 4 test instances keep shard 1 busy when we kill
    command = [sys.executable, "-m", "datagen.cli", "render", *TINY, "--test-instances", "4", "--workers", workers,
               "--out", str(killed)]
    process = subprocess.Popen(command, env=os.environ.copy(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while time.time() < deadline and not list(killed.rglob("shard-*.h5")):
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert list(killed.rglob("shard-*.h5")), process.stderr.read().decode()
    assert not (killed / "manifest.json").exists()

    resumed = _render([*TINY, "--test-instances", "4", "--out", str(killed)])
    assert resumed.exit_code == 0, resumed.output
    assert "1 already complete" in resumed.output, "complete shards from the killed run must be kept"
    clean = tmp_path / "clean"
    assert _render([*TINY, "--test-instances", "4", "--out", str(clean)]).exit_code == 0
    a, b = dataset_arrays(killed), dataset_arrays(clean)
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not list(killed.rglob("*.partial-*"))


def _source_folder(root):
    """Two good box_lid assets and one with malformed XML, as a --source folder."""
    from datagen.procedural import build_instance, write_asset

    for index in range(2):
        write_asset(build_instance("box_lid", index), root / f"good_{index}")
    broken = root / "broken_asset"
    write_asset(build_instance("box_lid", 5), broken)
    urdf = next(broken.glob("*.urdf"))
    urdf.write_text(urdf.read_text().replace("</robot>", ""))
    return root


def test_broken_source_asset_stops_by_default_and_writes_nothing(box_lid_manifests, tmp_path):
    source = _source_folder(tmp_path / "src")
    out = tmp_path / "d"
    result = _render([*TINY[:2], "--poses", "1", "--views", "1", "--instances", "1", "--test-instances", "1",
                      "--resolution", "32x24", "--no-progress", "--source", str(source), "--out", str(out)])
    assert result.exit_code == 2
    assert "broken_asset" in result.output and "Traceback" not in result.output
    assert not out.exists()


def test_broken_source_asset_can_be_skipped_and_is_reported(box_lid_manifests, tmp_path):
    source = _source_folder(tmp_path / "src")
    out = tmp_path / "d"
    result = _render([*TINY[:2], "--poses", "1", "--views", "1", "--instances", "1", "--test-instances", "1",
                      "--resolution", "32x24", "--no-progress", "--source", str(source), "--out", str(out),
                      "--on-broken", "skip"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["broken_assets"]) == 1 and manifest["broken_assets"][0].startswith("broken_asset:")
    assert manifest["totals"]["views"] == 2


@pytest.fixture
def tiny_disk(tmp_path):
    """A 3 MB tmpfs (needs root, as on CI and developer machines here)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


def test_full_disk_is_a_clean_error_and_no_shard_is_claimed(box_lid_manifests, tiny_disk):
    out = tiny_disk / "d"
    result = _render(["--category", "box_lid", "--poses", "4", "--views", "4", "--instances", "2",
                      "--test-instances", "1", "--resolution", "160x120", "--no-progress", "--workers", "1",
                      "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "the disk is full: " in result.output and "needed about" in result.output
    assert "Traceback" not in result.output
    assert not (out / "manifest.json").exists()
    assert not list(out.rglob("*.partial-*"))
    for shard in out.rglob("shard-*.h5"):  # any shard that made it must be complete
        with h5py.File(shard, "r") as f:
            assert f.attrs["complete"]
