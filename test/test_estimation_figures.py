"""The estimation figures (``contact_aware_bringup.estimation``) on samples whose answers are
known: share within a factor 2, interval coverage, the stiff end against the truth and how far
the stiff end lies above the estimate."""
import math

import numpy as np
import pytest

from contact_aware_bringup.estimation import _band_figures, _truth_of, pooled


def test_band_figures_of_known_samples():
    inf = math.inf
    k = np.array([100.0, 200.0, inf, 400.0])     # estimates; truth 100 N/m throughout
    var = np.array([25.0, 100.0, inf, 1600.0])   # sd 5, 10, inf, 40
    f = _band_figures({"panda_link7/band_low": (k, var, np.full(4, 100.0))})
    assert f["band_samples"] == 4
    assert f["within2"] == pytest.approx(0.5)          # ratios 1, 2 in; inf, 4 out
    assert f["coverage"] == pytest.approx(0.25)        # only |100 - 100| <= 2 x 5
    assert f["stiff_end_safe"] == pytest.approx(1.0)   # every stiff end >= the truth (rigid too)
    assert f["stiff_end_ratio"] == pytest.approx(1.1)  # (K + 2 sd) / K of 1.1, 1.1, 1.2
    tot = pooled([dict(f), dict(f, stiff_end_ratio=1.3)])
    assert tot["median_stiff_end_ratio"] == pytest.approx(1.2)
    assert tot["within2"] == pytest.approx(0.5)


def test_a_measured_contact_is_judged_by_the_nearest_truth_on_its_link_and_object():
    p = lambda *x: np.array(x, float)  # noqa: E731
    truth = [("panda_link7", "band_low", p(0, 0, 0.50), p(1, 0, 0), 3.0, 150.0),
             ("panda_link7", "band_low", p(0, 0, 0.60), p(1, 0, 0), 5.0, 900.0),
             ("panda_link6", "band_low", p(0, 0, 0.55), p(1, 0, 0), 7.0, 400.0)]
    measured = ("panda_link7", "band_low", p(0, 0, 0.58), p(1, 0, 0), 4.2, math.nan)
    assert _truth_of(measured, truth)[5] == 900.0                            # the nearer of link 7's two
    assert _truth_of(("panda_hand",) + measured[1:], truth) is None          # a link the band does not touch
    assert _truth_of(measured[:1] + ("band_high",) + measured[2:], truth) is None  # another object
