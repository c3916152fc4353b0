"""scripts/fixed_shape.py on a smoke model: it takes a benchmark fit's per-part levels, and a test
split of one instance (the tiny dataset's) is refused, since no fixed shape can be compared."""

import json

from click.testing import CliRunner

from tests.script_loader import load_script


def test_it_meshes_at_a_fits_part_levels_and_refuses_a_test_split_of_one_instance(smoke_run, tiny_dataset,
                                                                                 tmp_path):
    levels = tmp_path / "part_levels.json"
    levels.write_text(json.dumps({"for": {}, "result": {"part_levels": [0.3, 0.2]}}))
    result = CliRunner().invoke(load_script("fixed_shape").main, [
        "--model", str(smoke_run), "--data", str(tiny_dataset), "--candidates", "1", "--profile", "smoke",
        "--part-levels", str(levels)])
    assert "part levels [0.3, 0.2]" in result.output
    assert "(2 samples)" in result.output  # the model itself was scored
    assert result.exit_code == 2 and "the laptop test split needs samples of at least two instances" in result.output
