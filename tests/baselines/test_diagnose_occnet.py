"""scripts/diagnose_occnet.py: an OccNet's IoU with its own views' code and with another
instance's; runs on the smoke OccNet-F and prints IoUs in [0, 100]."""

import re

from click.testing import CliRunner

from tests.script_loader import load_script


def test_it_scores_own_and_another_instances_code(smoke_run):
    data, run = smoke_run
    result = CliRunner().invoke(load_script("diagnose_occnet").main, ["--checkpoint", str(run / "checkpoint.pt"), "--data", str(data),
                                                 "--split", "train", "--samples", "4"])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("occnet-f, 4 train samples, 2 view(s)")
    own = float(re.search(r"own views' code +(\d+\.\d\d)", result.output).group(1))
    other = float(re.search(r"another instance's code +(\d+\.\d\d)", result.output).group(1))
    assert 0 <= own <= 100 and 0 <= other <= 100
    assert len(re.findall(r"\b0\.\d \d+\.\d", result.output)) == 6  # one IoU per level


def test_one_instance_has_no_other_code(smoke_run):
    data, run = smoke_run
    result = CliRunner().invoke(load_script("diagnose_occnet").main, ["--checkpoint", str(run / "checkpoint.pt"), "--data", str(data),
                                                 "--split", "test", "--samples", "2"])
    assert result.exit_code == 0, result.output
    assert "another instance's code     n/a (one instance)" in result.output
