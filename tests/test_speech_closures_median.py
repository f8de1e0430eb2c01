"""The take's level threshold takes numpy's median without numpy.ma: the same number for any levels."""

from __future__ import annotations

import numpy as np
import pytest

from diviseme.speech.closures import _median


@pytest.mark.parametrize("size", [1, 2, 3, 4, 7, 10, 301, 1000])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_when_levels_are_taken_the_median_of_then_it_is_numpys_exactly(size, dtype):
    levels = (np.random.default_rng(size).normal(-35.0, 12.0, size)).astype(dtype)
    ours, numpys = _median(levels), np.median(levels)
    assert ours == numpys and np.asarray(ours).dtype == np.asarray(numpys).dtype


def test_when_levels_hold_silence_or_nan_then_the_median_is_numpys():
    silent = np.array([-np.inf, -40.0, -np.inf, -20.0])
    assert _median(silent) == np.median(silent) == -np.inf
    odd = np.array([-np.inf, -30.0, -10.0])
    assert _median(odd) == np.median(odd) == -30.0
    assert np.isnan(_median(np.array([1.0, np.nan, 2.0])))
