import pytest

from datagen.categories import ManifestError, category_names, get_category, load_category

GOOD = """
name = "thing"
generator = "laptop"
parts = ["base", "lid"]
[orientation]
up = "+y"
front = "+z"
[[joints]]
name = "lid"
type = "revolute"
parent = "base"
child = "lid"
unit = "deg"
range = [0, 90]
canonical = 45
[camera]
distance = [1.2, 2.0]
elevation_deg = [0, 40]
azimuth_deg = [-90, 90]
[splits]
train = 3
test = 1
"""


def test_shipped_categories_load():
    assert "laptop" in category_names()
    laptop = get_category("laptop")
    assert laptop.parts == ("base", "lid") and laptop.train_instances == 47 and laptop.test_instances == 5
    assert get_category("oven").train_instances == 26 and get_category("eyeglasses").test_instances == 5


def test_unknown_category_lists_the_valid_ones():
    with pytest.raises(ValueError, match="Unknown category 'toaster'. Valid values are: .*laptop"):
        get_category("toaster")


def test_good_manifest_and_units(tmp_path):
    path = tmp_path / "thing.toml"
    path.write_text(GOOD)
    c = load_category(path)
    assert c.joints[0].native_range(0, 3) == pytest.approx((0, 1.5707963))
    assert c.camera_distance == (1.2, 2.0)


@pytest.mark.parametrize("old, new, message", [
    ('type = "revolute"', 'type = "ball"', r"field 'joints\[0\].type': expected one of revolute, prismatic, got 'ball'"),
    ("range = [0, 90]", "range = [90, 0]", r"field 'joints\[0\].range': expected two numbers"),
    ('unit = "deg"', 'unit = "m"', r"field 'joints\[0\].unit': expected one of deg, rad, fraction"),
    ('child = "lid"', 'child = "door"', r"field 'joints\[0\].child': expected 'lid'"),
    ('up = "+y"', 'up = "+z"', r"field 'orientation.front': expected an axis other than up"),
    ("train = 3", "train = -1", r"field 'splits.train'"),
    ("distance = [1.2, 2.0]", "distance = [0, 2.0]", r"field 'camera.distance'"),
    ('name = "thing"', "", r"field 'name': expected a category name, missing"),
    ("[splits]", "[splits", r"not valid TOML"),
])
def test_bad_manifest_names_file_and_field(tmp_path, old, new, message):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(old, new))
    with pytest.raises(ManifestError, match=message) as info:
        load_category(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_a_profile_takes_its_settings_for_the_fits_view_count_and_names_a_bad_table(tmp_path):
    from datagen.categories import profile_for_views

    table = {"batch_size": 8, "lr": 1e-3, "model": {"widths": [16, 32], "norm": "group"},
             "by_views": {"1": {"batch_size": 16, "model": {"norm": "batch"}}, "4": {"lr": 5e-4}}}
    assert profile_for_views(table, 1) == {"batch_size": 16, "lr": 1e-3, "model": {"widths": [16, 32], "norm": "batch"}}
    assert profile_for_views(table, 4) == {"batch_size": 8, "lr": 5e-4, "model": {"widths": [16, 32], "norm": "group"}}
    # a count with no entry, or no count at all: the profile's own values, without the table
    assert profile_for_views(table, 2) == profile_for_views(table, None) == {k: v for k, v in table.items()
                                                                             if k != "by_views"}
    assert table["batch_size"] == 8 and table["model"]["norm"] == "group"  # the caller's dict is left alone
    for bad, field in (({"by_views": 3}, "'by_views'"), ({"by_views": {"one": {"lr": 1}}}, "'by_views.one'"),
                       ({"by_views": {"0": {"lr": 1}}}, "'by_views.0'"), ({"by_views": {"1": 5}}, "'by_views.1'")):
        with pytest.raises(ValueError, match=f"p.toml: field {field}: expected"):
            profile_for_views(bad, 1, "p.toml")
