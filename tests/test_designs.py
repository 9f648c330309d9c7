"""Known properties of the design families (doe/), checked on the matrices."""
from itertools import combinations

import numpy as np
import pytest

import doe

FIVE = ["a", "b", "c", "d", "e"]
NINE = [f"x{i}" for i in range(9)]


@pytest.mark.parametrize("k,runs", [(3, 4), (7, 8), (9, 12), (11, 12), (15, 16)])
def test_plackett_burman_columns_are_balanced_and_orthogonal(k, runs):
    d = doe.plackett_burman([f"f{i}" for i in range(k)])
    assert d.coded.shape == (runs, k)
    assert np.all(d.coded.sum(axis=0) == 0)
    np.testing.assert_array_equal(d.coded.T @ d.coded, runs * np.eye(k))


def test_fractional_factorial_resolution_and_aliases_are_reported():
    d = doe.fractional_factorial(FIVE, generators="a b c ab ac")
    assert d.n_runs == 8
    assert d.info["resolution"] == 3
    assert sorted(d.info["defining_relation"]) == ["ABD", "ACE", "BCDE"]
    assert "a*b" in d.info["aliases"]["d"]
    d5 = doe.fractional_factorial(FIVE, resolution=5)
    assert d5.n_runs == 16 and d5.info["resolution"] == 5
    assert all(len(v) == 0 or all("*" in a for a in v) for k, v in d5.info["aliases"].items() if "*" not in k)


def test_full_factorial_levels():
    d = doe.full_factorial(["a", "b"], levels=[2, 3])
    assert d.n_runs == 6
    assert sorted(set(d.coded[:, 1])) == [-1.0, 0.0, 1.0]


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_rotatable_ccd_alpha_is_fourth_root_of_factorial_points(k):
    d = doe.central_composite([f"f{i}" for i in range(k)], alpha="rotatable", center=3)
    assert d.info["alpha"] == pytest.approx(2 ** (k / 4))
    assert d.n_runs == 2 ** k + 2 * k + 3
    axial = d.coded[np.array(d.point_kind) == "axial"]
    assert np.allclose(np.abs(axial).max(axis=1), d.info["alpha"])
    # rotatability: the fourth pure moment is three times the mixed one (Box & Hunter)
    x = d.coded[np.array(d.point_kind) != "center"]
    assert np.sum(x[:, 0] ** 4) == pytest.approx(3 * np.sum(x[:, 0] ** 2 * x[:, 1] ** 2))


def test_inscribed_and_faced_ccd_stay_in_the_cube():
    assert np.abs(doe.central_composite(FIVE[:3], face="inscribed").coded).max() == pytest.approx(1.0)
    faced = doe.central_composite(FIVE[:3], face="faced", center=1)
    assert faced.info["alpha"] == 1.0 and np.abs(faced.coded).max() == 1.0


def test_chosen_alpha():
    assert doe.central_composite(FIVE[:2], alpha=1.5).info["alpha"] == 1.5
    with pytest.raises(ValueError, match="alpha must be > 0"):
        doe.central_composite(FIVE[:2], alpha=-1.0)


def test_box_behnken_has_no_corners():
    d = doe.box_behnken(FIVE[:3], center=3)
    assert d.n_runs == 15
    assert np.all(np.sum(np.abs(d.coded) == 1, axis=1) <= 2)


@pytest.mark.parametrize("n", [5, 12, 30])
def test_latin_hypercube_has_one_point_per_stratum_and_is_seeded(n):
    d = doe.latin_hypercube(NINE, n, seed=4)
    unit = (d.coded + 1) / 2
    for j in range(unit.shape[1]):
        assert sorted(np.floor(unit[:, j] * n).astype(int)) == list(range(n))
    np.testing.assert_array_equal(d.coded, doe.latin_hypercube(NINE, n, seed=4).coded)
    assert not np.array_equal(d.coded, doe.latin_hypercube(NINE, n, seed=5).coded)


def test_optimised_lhs_is_more_uniform_than_plain():
    plain = doe.latin_hypercube(FIVE, 20, seed=1, optimization=None).info["centered_discrepancy"]
    optimised = doe.latin_hypercube(FIVE, 20, seed=1).info["centered_discrepancy"]
    assert optimised < plain


def test_augmenting_a_fraction_to_a_ccd_keeps_its_runs():
    base = doe.fractional_factorial(FIVE, resolution=5)
    ccd = doe.augment_to_ccd(base, alpha="rotatable", center=2)
    np.testing.assert_array_equal(ccd.coded[: base.n_runs], base.coded)
    assert ccd.n_runs == 16 + 10 + 2
    assert ccd.info["alpha"] == pytest.approx(16 ** 0.25)
    with pytest.raises(ValueError, match="two-level base"):
        doe.augment_to_ccd(doe.latin_hypercube(FIVE, 6))


def test_foldover_frees_main_effects_from_two_factor_interactions():
    pb = doe.plackett_burman(NINE[:7])  # 8 runs, saturated: mains fully aliased with 2FIs
    folded = doe.foldover(pb)
    assert folded.n_runs == 16
    x = folded.coded
    for i in range(7):
        for a, b in combinations(range(7), 2):
            assert x[:, i] @ (x[:, a] * x[:, b]) == 0
    x0 = pb.coded
    assert any(abs(x0[:, i] @ (x0[:, a] * x0[:, b])) == 8 for i in range(7) for a, b in combinations(range(7), 2))


def test_coding_round_trip_and_log_centre():
    space = doe.FactorSpace.from_lists(["s", "e"], [1e6, 0.1], [1e8, 0.5], [True, False])
    nat = doe.to_natural(space, np.array([[0.0, 0.0], [-1.0, 1.0]]))
    np.testing.assert_allclose(nat, [[1e7, 0.3], [1e6, 0.5]])
    np.testing.assert_allclose(doe.to_coded(space, nat), [[0, 0], [-1, 1]], atol=1e-12)
    with pytest.raises(ValueError, match="high bound must exceed"):
        doe.FactorSpace.from_lists(["s"], [2.0], [1.0])


@pytest.mark.parametrize("k, runs", [(4, 9), (5, 13), (6, 13)])
def test_definitive_screening_is_three_level_and_frees_main_effects_from_second_order_terms(k, runs):
    """2k+1 runs (2k+3 for odd k), one centre run, each factor at 0 in one fold-over pair, and main effects
    orthogonal to every two-factor interaction and quadratic effect."""
    d = doe.definitive_screening([f"f{i}" for i in range(k)])
    X = d.coded
    assert X.shape == (runs, k) and set(np.unique(X)) == {-1.0, 0.0, 1.0}
    assert d.point_kind.count("center") == 1 and d.info["center_points"] == 1
    assert all((X[:, j] == 0).sum() == 3 for j in range(k))
    assert np.allclose(X.T @ X, np.diag(np.diag(X.T @ X)))
    second = [X[:, a] * X[:, b] for a in range(k) for b in range(a, k)]
    assert np.allclose(X.T @ np.column_stack(second), 0.0)
    with pytest.raises(ValueError, match="Definitive screening design needs at least 3 factors"):
        doe.definitive_screening(["a", "b"])
