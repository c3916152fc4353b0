"""A full disk ends in one line and exit status 1, with either worker count, whether the space runs
out before a shard starts or in the middle of HDF5's writes; only resumable state is left behind.

The renders run in a subprocess: once HDF5 has run out of space in a process, that process
cannot exit normally (the case the CLI handles), so it must not be pytest's own."""

import subprocess
import sys

import pytest

SCRIPT = """
import sys
import datagen.render.job as job
if sys.argv[1] == "mid-write":
    job.estimate_shard_bytes = lambda shard, config: 0  # skip the pre-flight check
from datagen.cli import main
main(sys.argv[2:], prog_name="datagen")
"""


@pytest.fixture
def tiny_disk(tmp_path):
    """A 3 MB tmpfs (needs root, as on CI and developer machines here)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
@pytest.mark.parametrize("when", ["pre-flight", "mid-write"])
def test_full_disk_is_one_line_and_exit_1(tiny_disk, workers, when):
    out = tiny_disk / "d"
    args = ["render", "--category", "laptop", "--poses", "8", "--views", "4", "--instances", "2",
            "--test-instances", "1", "--resolution", "160x120", "--no-progress", "--workers", workers,
            "--out", str(out)]
    result = subprocess.run([sys.executable, "-c", SCRIPT, when, *args], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 1, (result.returncode, result.stderr[-3000:])
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr[-3000:]
    assert lines[0].startswith("Error: the disk is full: ") and " bytes free at " in lines[0]
    assert "needed about " in lines[0]
    left = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert all(p == ".datagen/run.json" or p.endswith(".h5") for p in left), left
    assert not (out / "manifest.json").exists()
