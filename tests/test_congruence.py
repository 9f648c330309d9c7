"""Congruence and error formulas against hand-computed values; the Pareto filter on known sets."""
import numpy as np
import pytest

from optim import congruent, l2_error, normalised_error, pareto_mask, tolerance, weighted_error


def test_tolerances():
    assert tolerance([8.8e6], "relative", 0.1) == pytest.approx(8.8e5)
    assert tolerance([1.0], "absolute", 0.3) == 0.3
    granite_e = [35.1, 37.4, 37.8, 33.7, 36.7]  # GPa, Rae et al. 2020
    assert tolerance(granite_e, "replicates") == pytest.approx(2 * np.std(granite_e, ddof=1))
    for args, words in [(([1.0], "replicates"), "two or more"), (([1.0], "relative", -1), "> 0"),
                        (([1.0], "sideways", 1), "kind must be")]:
        with pytest.raises(ValueError, match=words):
            tolerance(*args)


def test_errors_by_hand():
    eps = normalised_error([9.68e6, 30e9], [8.8e6, 36.1e9])
    np.testing.assert_allclose(eps, [0.1, 1 - 30 / 36.1])
    assert l2_error(eps) == pytest.approx(np.sqrt(0.1 ** 2 + (1 - 30 / 36.1) ** 2))
    assert weighted_error(eps, [3, 1]) == pytest.approx(0.75 * 0.1 + 0.25 * (1 - 30 / 36.1))
    assert congruent([8.8e6, 36.1e9], [9.68e6, 30e9], [8.8e5, 3e9]).tolist() == [True, False]
    with pytest.raises(ValueError, match="non-zero"):
        normalised_error([1.0], [0.0])
    with pytest.raises(ValueError, match="positive sum"):
        weighted_error(eps, [0, 0])


def test_pareto_filter_on_a_known_set():
    f = np.array([[1, 5], [2, 3], [3, 3], [4, 1], [2, 4], [5, 5], [1, 5]])
    assert pareto_mask(f).tolist() == [True, True, False, True, False, False, True]
