"""scripts/framing_check.py: the "small" photo it makes of a render."""

import numpy as np

from tests.script_loader import load_script


def test_the_small_photo_holds_the_object_at_half_size_off_centre_on_a_flat_background():
    rgb = np.zeros((72, 96, 3), np.uint8) + np.array([10, 200, 30], np.uint8)  # background
    mask = np.zeros((72, 96), bool)
    mask[20:52, 24:72] = True
    rgb[mask] = (250, 250, 250)
    photo, where = load_script("framing_check").small_off_centre(rgb, mask)
    assert photo.shape == (144, 192, 3) and where.shape == (144, 192)
    rows, cols = np.nonzero(where)
    assert (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1) == (72 + 10, 72 + 26, 16 + 12, 16 + 36)
    assert (photo[84:96, 30:50] == 250).all()  # the object inside (its edge blends as the shrinking filters)
    assert (photo[~where] == (10, 200, 30)).all()  # the render's background colour, flat
