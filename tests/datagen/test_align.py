"""``datagen align`` (datagen/align.py) recovers a source's conventions from its geometry."""

import json

from click.testing import CliRunner

from datagen.align import AlignConfig, align_source, orientations
from datagen.categories import get_category
from datagen.cli import main
from datagen.sources import load_partnet_table, partnet_mapping

from .partnet_fixture import write_partnet_asset


def test_there_are_24_proper_axis_aligned_orientations():
    pairs = orientations()
    assert len(pairs) == len(set(pairs)) == 24


def test_align_agrees_with_the_partnet_table_and_finds_a_flipped_joint(tmp_path):
    write_partnet_asset(tmp_path / "src" / "a", index=3, swap=True, offset=-0.5)
    write_partnet_asset(tmp_path / "src" / "b", index=4, closed="upper", offset=0.6)
    document = align_source(AlignConfig("laptop", str(tmp_path / "src"), str(tmp_path / "out"), samples=768,
                                        references=3, sheet=False), log=lambda m: None)
    table = load_partnet_table()
    a, b = document["assets"]["a"], document["assets"]["b"]
    assert (a["up"], a["front"]) == (table["up"], table["front"]) == ("+z", "-x")
    assert a["joints"]["lid"]["closed"] == table["categories"]["laptop"]["joints"]["lid"]["closed"] == "lower"
    assert a["parts"] == partnet_mapping(tmp_path / "src" / "a", get_category("laptop"))["parts"]
    assert (b["up"], b["front"], b["joints"]["lid"]["closed"]) == ("+z", "-x", "upper")
    for name in ("a", "b"):
        score = document["scores"][name]
        assert score["guesses"] == 48 and not score["flagged"] and score["margin"] > 3
    assert json.loads((tmp_path / "out" / "alignment.json").read_text()) == json.loads(json.dumps(document))


def test_align_cli_writes_a_mapping_render_accepts_and_a_sheet(tmp_path):
    write_partnet_asset(tmp_path / "src" / "only", index=5, closed="upper", offset=0.3)
    out = tmp_path / "align"
    result = CliRunner().invoke(main, ["align", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--out", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "only: up +z, front -x, closed lid: upper" in result.output
    assert (out / "alignment_sheet.png").stat().st_size > 1000
    rendered = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                         "--mapping", str(out / "alignment.json"), "--test-instances", "0",
                                         "--poses", "1", "--views", "1", "--resolution", "32x24", "--no-progress",
                                         "--workers", "1", "--out", str(tmp_path / "data")])
    assert rendered.exit_code == 0, rendered.output


def test_align_names_an_unknown_category(tmp_path):
    result = CliRunner().invoke(main, ["align", "--category", "toaster", "--source", str(tmp_path)])
    assert result.exit_code == 2 and "Unknown value toaster" in result.output
