"""Lap statistics: the Wilson score interval the result tables print."""

import pytest

from awesomedog_gym.metrics import wilson_interval


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=5e-4) and hi == pytest.approx(0.7634, abs=5e-4)
    lo, hi = wilson_interval(0, 10)  # not empty at 0 successes, unlike the normal approximation
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-4)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=5e-4)
    assert (
        wilson_interval(117, 130, z=1.0)[1] - wilson_interval(117, 130, z=1.0)[0]
        < wilson_interval(117, 130)[1] - wilson_interval(117, 130)[0]
    )  # a smaller z, a narrower interval


@pytest.mark.parametrize("successes, n", [(1, 0), (-1, 10), (11, 10), (True, 10)])
def test_wilson_interval_refuses_impossible_counts(successes, n):
    with pytest.raises(ValueError, match="wilson_interval needs"):
        wilson_interval(successes, n)
