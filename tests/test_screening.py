"""Screening analysis (doe.screening) against hand-computed effects and Lenth's worked logic."""
import numpy as np
import pytest

import doe
from doe.screening import half_normal_quantiles, interaction_effects, lenth, main_effects


def test_effects_of_a_known_polynomial():
    x = doe.full_factorial(["a", "b", "c"]).coded
    y = 5 + 3 * x[:, 0] - 2 * x[:, 1] + 1.5 * x[:, 0] * x[:, 1]
    np.testing.assert_allclose(main_effects(x, y), [6.0, -4.0, 0.0], atol=1e-12)
    inter = interaction_effects(x, y)
    assert inter[(0, 1)] == pytest.approx(3.0) and inter[(0, 2)] == pytest.approx(0.0)


def test_lenth_flags_the_two_real_effects_of_a_saturated_plackett_burman():
    x = doe.plackett_burman([f"f{i}" for i in range(11)]).coded  # 12 runs, 11 factors
    rng = np.random.default_rng(0)
    y = 10 + 4.0 * x[:, 2] - 3.0 * x[:, 7] + rng.normal(0, 0.2, len(x))
    res = lenth(main_effects(x, y))
    assert np.flatnonzero(res.active).tolist() == [2, 7]
    assert res.simultaneous_margin > res.margin_of_error > 0


def test_lenth_pse_by_hand():
    c = np.array([10.0, -0.5, 0.3, 0.2, -0.1, 0.4])
    s0 = 1.5 * np.median(np.abs(c))  # 1.5 * 0.35
    expected = 1.5 * np.median(np.abs(c)[np.abs(c) < 2.5 * s0])
    assert lenth(c).pse == pytest.approx(expected)
    with pytest.raises(ValueError, match="at least 3"):
        lenth([1.0, 2.0])


def test_half_normal_positions_are_increasing_and_positive():
    q = half_normal_quantiles(7)
    assert np.all(np.diff(q) > 0) and q[0] > 0


def test_failed_runs_must_be_dropped_first():
    with pytest.raises(ValueError, match="finite"):
        main_effects(np.ones((2, 1)), np.array([1.0, np.nan]))
