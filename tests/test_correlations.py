"""Beverloo fit and the Zhou et al. (2002) repose correlation."""
import math

import numpy as np
import pytest

from dem_cal.correlations import beverloo_fit, beverloo_rate, zhou_repose_angle


@pytest.mark.parametrize("depth", [None, 0.1])
def test_beverloo_fit_recovers_c_and_k(depth):
    outlets = np.array([0.02, 0.03, 0.04, 0.05, 0.06])
    rates = beverloo_rate(outlets, 0.58, 1.5, 1500.0, 0.005, depth)
    noise = 1 + np.array([0.01, -0.01, 0.005, 0.0, -0.005])
    fit = beverloo_fit(outlets, rates * noise, 1500.0, 0.005, depth)
    assert fit.C == pytest.approx(0.58, rel=0.05) and fit.k == pytest.approx(1.5, abs=0.15)
    assert fit.exponent == (1.5 if depth else 2.5)


def test_beverloo_fit_needs_three_outlet_sizes():
    with pytest.raises(ValueError, match="three or more"):
        beverloo_fit([0.02, 0.02, 0.03], [1.0, 1.1, 2.0], 1500.0, 0.005)


def test_zhou_correlation_reproduces_its_worked_example():
    # mu_s = 0.2, mu_r = 1 mm (0.1 d), d = 10 mm gives about 19.7 degrees (Zhou et al. 2002, Powder Technol. 125, 45)
    assert math.degrees(zhou_repose_angle(0.2, 0.2, 1e-3, 1e-3, 0.01)) == pytest.approx(19.7, abs=0.05)
