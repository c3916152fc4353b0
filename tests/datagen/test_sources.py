"""Source assets (datagen/sources.py): finding them, PartNet-Mobility folders mapped by the table
in manifests/sources/, and URDFs rendered with a category derived from them."""

import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from datagen.categories import category_from_table, get_category
from datagen.cli import main
from datagen.sources import derive_category, partnet_mapping, source_assets
from datagen.urdf import AssetError
from datagen.verify import verify_dataset

from .partnet_fixture import write_partnet_asset

TINY = ["--poses", "2", "--views", "2", "--resolution", "48x36", "--no-progress", "--workers", "1"]


def arm_urdf(links: int = 15) -> str:
    """A serial arm: a box base, then ``links`` cylinders on alternating revolute/continuous joints."""
    lines = ['<robot name="test arm">', '<link name="base_link"><visual><geometry><box size="0.2 0.2 0.05"/>'
             "</geometry></visual></link>"]
    for k in range(links):
        lines.append(f'<link name="seg{k}"><visual><origin xyz="0 0 0.03"/><geometry>'
                     f'<cylinder radius="0.02" length="0.06"/></geometry></visual></link>')
        parent = "base_link" if k == 0 else f"seg{k - 1}"
        kind = "continuous" if k % 3 == 2 else "revolute"
        limit = '<limit lower="-1.0" upper="1.2" effort="1" velocity="1"/>' if kind == "revolute" else ""
        axis = "0 0 1" if k % 2 == 0 else "0 1 0"
        lines.append(f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="seg{k}"/>'
                     f'<origin xyz="0 0 {0.025 if k == 0 else 0.06}"/><axis xyz="{axis}"/>{limit}</joint>')
    lines.append("</robot>")
    return "\n".join(lines)


def wheeled_urdf() -> str:
    """A wheeled robot: a chassis, a fixed sensor mast (folds into the base), four continuous wheels."""
    lines = ['<robot name="rover">',
             '<link name="chassis"><visual><geometry><box size="0.4 0.25 0.1"/></geometry></visual></link>',
             '<link name="mast"><visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.01" length="0.2"/>'
             "</geometry></visual></link>",
             '<joint name="mast_fixed" type="fixed"><parent link="chassis"/><child link="mast"/>'
             '<origin xyz="0.1 0 0.05"/></joint>']
    for k, (x, y) in enumerate([(0.15, 0.14), (0.15, -0.14), (-0.15, 0.14), (-0.15, -0.14)]):
        lines += [f'<link name="wheel{k}"><visual><origin rpy="1.5708 0 0"/><geometry>'
                  f'<cylinder radius="0.06" length="0.04"/></geometry></visual></link>',
                  f'<joint name="wheel{k}_spin" type="continuous"><parent link="chassis"/><child link="wheel{k}"/>'
                  f'<origin xyz="{x} {y} -0.03"/><axis xyz="0 1 0"/></joint>']
    lines.append("</robot>")
    return "\n".join(lines)


# ------------------------------------------------------------------------ finding assets
def test_source_is_a_file_an_asset_folder_or_a_folder_of_them(tmp_path):
    one = write_partnet_asset(tmp_path / "many" / "100")
    write_partnet_asset(tmp_path / "many" / "101", index=1)
    (tmp_path / "many" / "notes").mkdir()
    assert source_assets(one) == [one]
    assert source_assets(one / "mobility.urdf") == [one / "mobility.urdf"]
    assert source_assets(tmp_path / "many") == [tmp_path / "many" / "100", tmp_path / "many" / "101"]
    with pytest.raises(ValueError, match="found no URDF"):
        source_assets(tmp_path / "many" / "notes")
    (tmp_path / "x.obj").write_text("")
    with pytest.raises(ValueError, match=r"expected a \.urdf file or a folder"):
        source_assets(tmp_path / "x.obj")


# ------------------------------------------------------------------------ PartNet-Mobility
@pytest.mark.parametrize("swap", [False, True])
def test_partnet_folders_map_by_their_semantic_labels(tmp_path, swap):
    folder = write_partnet_asset(tmp_path / "asset", swap=swap)
    mapping = partnet_mapping(folder, get_category("laptop"))
    screen, body = ("link_1", "link_0") if swap else ("link_0", "link_1")
    assert mapping["parts"] == {"base": [body], "lid": [screen]}
    assert mapping["joints"] == {"lid": {"joint": f"joint_{screen[-1]}", "closed": "lower"}}
    assert (mapping["up"], mapping["front"]) == ("+z", "-x")


def test_partnet_assets_of_another_category_are_refused(tmp_path):
    folder = write_partnet_asset(tmp_path / "asset", model_cat="Microwave")
    with pytest.raises(AssetError, match=r"meta\.json: model_cat is 'Microwave', not a laptop"):
        partnet_mapping(folder, get_category("laptop"))


def test_partnet_labels_that_match_no_part_are_refused(tmp_path):
    folder = write_partnet_asset(tmp_path / "asset", labels={"lid": "keyboard_cover"})
    with pytest.raises(AssetError, match=r"semantics\.txt: link 'link_0' is labelled 'keyboard_cover'"):
        partnet_mapping(folder, get_category("laptop"))


def test_partnet_oven_maps_too(tmp_path):
    folder = write_partnet_asset(tmp_path / "oven", category="oven")
    mapping = partnet_mapping(folder, get_category("oven"))
    assert mapping["parts"] == {"body": ["link_1"], "door": ["link_0"]}


def test_render_skips_and_reports_assets_of_another_category(tmp_path):
    write_partnet_asset(tmp_path / "src" / "a", index=0)
    write_partnet_asset(tmp_path / "src" / "b", index=1, model_cat="Refrigerator")
    out = tmp_path / "data"
    result = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--test-instances", "0", "--on-broken", "skip", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["broken_assets"]) == 1 and "model_cat is 'Refrigerator'" in manifest["broken_assets"][0]
    assert manifest["splits"]["laptop"]["train"] == ["train_00000"]
    stopped = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                        "--test-instances", "0", "--out", str(tmp_path / "d2"), *TINY])
    assert stopped.exit_code == 2 and "model_cat is 'Refrigerator'" in stopped.output


def test_a_mapping_that_renames_the_categorys_parts_is_refused(tmp_path):
    write_partnet_asset(tmp_path / "src" / "a")
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"up": "+z", "front": "-x", "parts": {"base": ["link_1"], "screen": ["link_0"]},
                                   "joints": {"lid": "joint_0"}}))
    result = CliRunner().invoke(main, ["render", "--category", "laptop", "--source", str(tmp_path / "src"),
                                       "--mapping", str(mapping), "--test-instances", "0",
                                       "--out", str(tmp_path / "d"), *TINY])
    assert result.exit_code == 2
    assert "expected the parts base, lid (in that order), got base, screen" in result.output


# ------------------------------------------------------------------------ derived categories
def test_derived_category_of_an_arm(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(arm_urdf(15))
    table = derive_category(urdf)
    category = category_from_table(table, urdf)
    assert category.name == "test_arm" and category.parts[0] == "base" and len(category.parts) == 16
    assert [j.name for j in category.joints] == [f"j{k}" for k in range(15)]
    continuous = category.joints[2]
    assert continuous.range == pytest.approx((-np.pi, np.pi)) and continuous.canonical == 0.0
    assert category.joints[0].range == (-1.0, 1.2) and category.joints[0].canonical == -1.0
    assert (category.up, category.front) == ("+z", "+x")


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["arm", "rover"])
def test_any_urdf_renders_and_verifies_with_no_category(tmp_path, robot):
    urdf = tmp_path / f"{robot}.urdf"
    urdf.write_text(arm_urdf(15) if robot == "arm" else wheeled_urdf())
    out = tmp_path / "data"
    result = CliRunner().invoke(main, ["render", "--source", str(urdf), "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    (name,) = manifest["categories"]
    info = manifest["categories"][name]
    assert info["derived"]["derived_from"] == str(urdf)
    assert len(info["parts"]) == (16 if robot == "arm" else 5)
    report = verify_dataset(out)
    assert report.ok, report.summary()
    with h5py.File(out / manifest["shards"][0]["path"], "r") as f:
        inst = f["train_00000"]
        assert inst["views/mask"][()].mean() > 0.01
        assert inst["canonical/occ_labels"][()].mean() > 0.001
        assert set(np.unique(inst["views/part_ids"][()])) > {0, 1}


def test_no_category_and_no_source_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(main, ["render", "--out", str(tmp_path / "d")])
    assert result.exit_code == 2 and "give --category, --recipe or --source" in result.output
