"""Band edits of spectra, hand-computed."""

import numpy as np
import pytest

from spec2shape.apps.editing import Band, band_pass, edit_spectrum, low_pass

LAM = np.arange(1.0, 31.0)  # λi = i, k = 30


def test_zero_edit_is_identity_and_a_copy():
    out = edit_spectrum(LAM, [])
    np.testing.assert_array_equal(out, LAM)
    out[0] = 99
    assert LAM[0] == 1.0


def test_paper_edits_hand_computed():
    lp = edit_spectrum(LAM, [low_pass(30, 12, 0.5)])
    np.testing.assert_array_equal(lp[:12], 0.5 * LAM[:12])
    np.testing.assert_array_equal(lp[12:], LAM[12:])
    bp = edit_spectrum(LAM, [band_pass(30, 12, 2.0)])
    assert band_pass(30).start == 19
    np.testing.assert_array_equal(bp[18:], 2.0 * LAM[18:])
    np.testing.assert_array_equal(bp[:18], LAM[:18])


def test_overlapping_bands_multiply_and_batches_work():
    batch = np.stack([LAM, 2 * LAM])
    out = edit_spectrum(batch, [(2, 4, 2.0), Band(4, 5, 3.0)], order="keep")
    np.testing.assert_array_equal(out[1, :6], 2 * np.array([1, 4, 6, 24, 15, 6]))


def test_order_policies():
    spec = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(edit_spectrum(spec, [(3, 3, 0.5)]), [1.0, 1.5, 2.0])
    np.testing.assert_array_equal(edit_spectrum(spec, [(3, 3, 0.5)], order="keep"), [1, 2, 1.5])
    with pytest.raises(ValueError, match="decreasing"):
        edit_spectrum(spec, [(3, 3, 0.5)], order="error")


@pytest.mark.parametrize(
    "band, message",
    [
        ((0, 3, 1.0), "1-based"),
        ((2, 31, 1.0), "k = 30"),
        ((1, 2, 0.0), "gain"),
        ((1, 2, float("nan")), "gain"),
    ],
)
def test_bad_bands_are_named(band, message):
    with pytest.raises(ValueError, match=message):
        edit_spectrum(LAM, [band])


def test_check_edit_measures_the_realised_share_of_each_band():
    from spec2shape.apps.editing import check_edit

    unedited = LAM.copy()
    edited = LAM.copy()
    edited[:12] *= 1.04  # low band asked × 0.8, moved up: the wrong direction
    edited[18:] *= 1.18  # high band asked × 1.2, realised 90 % of the change
    low, high = check_edit(edited, unedited, [low_pass(30, 12, 0.8), band_pass(30, 12, 1.2)])
    assert low.verdict == "wrong direction" and low.realised == pytest.approx(1.04)
    assert low.share == pytest.approx(-0.2)
    assert high.verdict == "honoured" and high.share == pytest.approx(0.9)
    assert "NOT honoured" in low.describe()
    weak, over = check_edit(edited, unedited, [(1, 12, 1.5), (19, 30, 1.1)])
    assert (weak.verdict, over.verdict) == ("too weak", "overshoot")
    assert check_edit(edited, unedited, [(1, 30, 1.0)]) == []  # a gain of 1 is no edit
