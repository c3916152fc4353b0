"""Source assets in their category's conventions (datagen/conventions.py): a procedural laptop
written in PartNet-Mobility's conventions (root rotated, lid re-zeroed, axis flipped, links
renumbered, many OBJ pieces) renders exactly like the original."""

import json

import h5py
import numpy as np
import pytest

from datagen.categories import get_category
from datagen.config import OccupancyConfig, RenderConfig
from datagen.conventions import Convention, JointConvention, conform, parse_convention
from datagen.procedural import build_instance, write_asset
from datagen.render.job import run
from datagen.urdf import load_articulated
from datagen.verify import verify_dataset

from .partnet_fixture import write_partnet_asset

#: Float32 fields compared to 1e-4; float16 fields to one float16 step at 1 (2^-10) plus 1e-4.
TOLERANCE = 1e-4
HALF_STEP = 2.0 ** -10
#: Rasterisation may flip a pixel whose centre lies on a silhouette edge (geometry equal to
#: ~1e-8 m, not bitwise); at most this fraction of a view's pixels may differ in coverage.
EDGE_PIXELS = 0.002


def _config(source, mapping=None, **overrides):
    fields = dict(categories=("laptop",), poses=2, views=2, train_instances=1, test_instances=0, width=64,
                  height=48, source=str(source), mapping=None if mapping is None else str(mapping),
                  occupancy=OccupancyConfig(near=2000, uniform=1000, surface=500))
    fields.update(overrides)
    return RenderConfig(**fields)


def _instance(out):
    f = h5py.File(out / "laptop/train/shard-00000.h5", "r")
    return f, f["train_00000"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The procedural laptop 0 rendered through --source (its own folder, its own conventions)."""
    root = tmp_path_factory.mktemp("reference")
    write_asset(build_instance("laptop", 0, 0), root / "src" / "laptop_00000")
    run(_config(root / "src"), root / "data", progress=False)
    return root / "data"


def _compare(reference, other):
    fa, a = _instance(reference)
    fb, b = _instance(other)
    with fa, fb:
        for key in ("joint_lower", "joint_upper", "joint_canonical", "nocs_diagonal", "nocs_center"):
            np.testing.assert_allclose(b.attrs[key], a.attrs[key], atol=TOLERANCE, err_msg=key)
        np.testing.assert_allclose(b.attrs["nocs_rotation"], a.attrs["nocs_rotation"], atol=1e-9)
        for key in ("joint_values", "joint_pivot", "joint_axis", "joint_value", "object_pose"):
            np.testing.assert_allclose(b[f"poses/{key}"][()], a[f"poses/{key}"][()], atol=TOLERANCE, err_msg=key)
        for key in ("joint_pivot_cam", "joint_axis_cam", "extrinsics", "intrinsics"):
            np.testing.assert_allclose(b[f"views/{key}"][()], a[f"views/{key}"][()], atol=TOLERANCE, err_msg=key)
        np.testing.assert_allclose(b["poses/occ_points"][()], a["poses/occ_points"][()], atol=HALF_STEP + TOLERANCE)
        np.testing.assert_allclose(b["canonical/occ_points"][()], a["canonical/occ_points"][()],
                                   atol=HALF_STEP + TOLERANCE)
        for prefix in ("poses", "canonical"):
            labels_a, labels_b = a[f"{prefix}/occ_labels"][()], b[f"{prefix}/occ_labels"][()]
            assert labels_a.mean() > 0.05, "the reference shape must have inside points"
            assert (labels_a == labels_b).mean() > 0.999, prefix
        mask_a, mask_b = a["views/mask"][()], b["views/mask"][()]
        assert (mask_a != mask_b).mean() <= EDGE_PIXELS
        both = (mask_a > 0) & (mask_b > 0)
        assert both.sum() > 100
        np.testing.assert_array_equal(b["views/part_ids"][()][both], a["views/part_ids"][()][both])
        np.testing.assert_allclose(b["views/depth"][()][both], a["views/depth"][()][both], atol=TOLERANCE)
        for key in ("nocs", "naocs"):
            diff = np.abs(b[f"views/{key}"][()][both].astype(np.float64) - a[f"views/{key}"][()][both])
            assert diff.max() <= HALF_STEP + TOLERANCE, (key, diff.max())


@pytest.mark.slow
def test_a_partnet_shaped_laptop_renders_like_the_procedural_one(reference, tmp_path):
    """No mapping: the folder is recognised and mapped by manifests/sources/partnet_mobility.toml
    (+z up, -x front, lid closed at the lower limit of -0.7 rad, screen = link_1)."""
    write_partnet_asset(tmp_path / "src" / "10211", swap=True, offset=-0.7)
    run(_config(tmp_path / "src"), tmp_path / "data", progress=False)
    _compare(reference, tmp_path / "data")
    assert verify_dataset(tmp_path / "data").ok
    f, inst = _instance(tmp_path / "data")
    with f:
        conversion = json.loads(inst.attrs["conversion"])
    assert conversion["asset_up"] == "+z" and conversion["asset_front"] == "-x"
    assert conversion["joints"]["lid"]["native_zero"] == pytest.approx(-0.7)


@pytest.mark.slow
def test_a_flipped_axis_closed_at_the_upper_limit_renders_like_the_original(reference, tmp_path):
    """A hand-written mapping: lid axis reversed, closed at the upper limit (+0.4 rad)."""
    folder = write_partnet_asset(tmp_path / "src" / "asset", closed="upper", offset=0.4)
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"up": "+z", "front": "-x", "parts": {"base": ["link_1"], "lid": ["link_0"]},
                                   "joints": {"lid": {"joint": "joint_0", "closed": "upper"}}}))
    assert (folder / "semantics.txt").is_file()
    run(_config(tmp_path / "src", mapping), tmp_path / "data", progress=False)
    _compare(reference, tmp_path / "data")


def test_conform_re_zeroes_flips_and_rotates_exactly(tmp_path):
    laptop = get_category("laptop")
    folder = write_partnet_asset(tmp_path / "asset", closed="upper", offset=0.4, pieces=5)
    raw = load_articulated(folder, mapping={"parts": {"base": ["link_1"], "lid": ["link_0"]},
                                            "joints": {"lid": "joint_0"}})
    ours = conform(raw, laptop.up, laptop.front,
                   Convention("+z", "-x", {"lid": JointConvention(closed="upper")}))
    original = load_articulated(write_asset(build_instance("laptop", 0, 0), tmp_path / "ref"))
    assert (ours.joints[0].lower, ours.joints[0].upper) == pytest.approx((original.joints[0].lower,
                                                                          original.joints[0].upper))
    for value in (0.0, 0.3, 1.6, 2.9):
        a, b = ours.posed_part_meshes([value]), original.posed_part_meshes([value])
        for pa, pb in zip(a, b, strict=True):
            np.testing.assert_allclose(pa.bounds, pb.bounds, atol=1e-7)
            assert pa.volume == pytest.approx(pb.volume, rel=1e-6)
    # the raw asset at the same value is something else entirely (the test can fail)
    assert np.abs(raw.posed_mesh([0.0]).bounds - original.posed_mesh([0.0]).bounds).max() > 0.01


def test_a_category_range_beyond_the_limits_is_clipped_and_recorded(tmp_path):
    """A lid that opens only 100 deg: the laptop's 20-160 deg range is cut to 20-100 deg."""
    folder = write_partnet_asset(tmp_path / "src" / "short", offset=-0.2)
    urdf = folder / "mobility.urdf"
    text = urdf.read_text()
    span = float(np.radians(100.0))
    urdf.write_text(text.replace(f'upper="{-0.2 + 3.0!r}"', f'upper="{-0.2 + span!r}"'))
    assert urdf.read_text() != text
    out = tmp_path / "data"
    run(_config(tmp_path / "src", poses=4, views=1), out, progress=False)
    f, inst = _instance(out)
    with f:
        values = inst["poses/joint_values"][:, 0]
        assert np.all(values >= np.radians(20) - 1e-9) and np.all(values <= span + 1e-9)
        np.testing.assert_allclose(inst.attrs["joint_sample_range"], [[np.radians(20), span]], atol=1e-9)
        assert inst.attrs["joint_range_clipped"].tolist() == [True]
        assert inst.attrs["joint_canonical"][0] == pytest.approx(np.radians(90))
    assert verify_dataset(out).ok


def test_a_closed_value_outside_the_limits_is_refused_naming_asset_and_joint(tmp_path):
    folder = write_partnet_asset(tmp_path / "asset")
    raw = load_articulated(folder, mapping={"parts": {"base": ["link_1"], "lid": ["link_0"]},
                                            "joints": {"lid": "joint_0"}})
    with pytest.raises(ValueError, match=r'asset/mobility.urdf: joint "joint_0": closed value 5 is outside the joint\'s limits'):
        conform(raw, "+y", "+z", Convention(None, None, {"lid": JointConvention(closed=5.0)}))


@pytest.mark.parametrize(("mapping", "message"), [
    ({"up": "+q", "front": "+x"}, r'"up": expected one of'),
    ({"up": "+z"}, r'"up" and "front" go together'),
    ({"up": "+z", "front": "-z"}, r'"front": expected an axis other than up'),
    ({"joints": {"lid": {"joint": "j", "closed": "middle"}}}, r'joints\["lid"\]: "closed": expected'),
    ({"joints": {"lid": {"joint": "j", "opens": 2}}}, r'joints\["lid"\]: "opens": expected \+1 or -1'),
])
def test_bad_conventions_name_the_mapping_and_field(mapping, message):
    with pytest.raises(ValueError, match=message):
        parse_convention(mapping, "map.json")


def test_mapping_conventions_parse():
    convention = parse_convention({"up": "+z", "front": "-x", "joints": {
        "lid": {"joint": "joint_0", "closed": "upper"}, "door": {"joint": "j", "closed": 0.5, "opens": "-"},
        "plain": "joint_1"}}, "m")
    assert convention.joint("lid").sign == -1 and convention.joint("lid").zero(-1.0, 2.0) == 2.0
    assert convention.joint("door").sign == -1 and convention.joint("door").zero(0.0, 1.0) == 0.5
    assert convention.joint("plain").sign == 1 and convention.joint("plain").zero(-1.0, 1.0) == 0.0
