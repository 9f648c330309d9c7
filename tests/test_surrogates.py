"""Polynomial surfaces: exact recovery, honest intervals, low Q^2 when overfitted, clear errors."""
import numpy as np
import pytest
from scipy.special import expit
from sklearn.base import clone

import doe
from surrogates import PolynomialSurface


def ccd(k=3):
    return doe.central_composite([f"x{i}" for i in range(k)], alpha="rotatable", center=4).coded


def truth(x):
    return 2.0 + 1.5 * x[:, 0] - 0.7 * x[:, 1] + 0.4 * x[:, 0] * x[:, 2] - 0.9 * x[:, 1] ** 2


def test_recovers_a_known_quadratic_exactly_without_noise():
    x = ccd()
    model = PolynomialSurface("quadratic", factor_names=["a", "b", "c"]).fit(x, truth(x))
    coef = dict(zip(model.term_names_, model.coef_))
    assert coef["1"] == pytest.approx(2.0) and coef["a"] == pytest.approx(1.5)
    assert coef["a*c"] == pytest.approx(0.4) and coef["b^2"] == pytest.approx(-0.9)
    assert coef["c^2"] == pytest.approx(0.0, abs=1e-10)
    assert model.r2_ == pytest.approx(1.0) and model.q2_ == pytest.approx(1.0)


def test_prediction_intervals_cover_noisy_truth():
    rng = np.random.default_rng(1)
    x = np.vstack([ccd()] * 3)
    model = PolynomialSurface("quadratic").fit(x, truth(x) + rng.normal(0, 0.1, len(x)))
    new = doe.latin_hypercube(["a", "b", "c"], 200, seed=2).coded
    obs = truth(new) + rng.normal(0, 0.1, len(new))
    _, lo, hi = model.predict_interval(new, level=0.95)
    coverage = np.mean((obs >= lo) & (obs <= hi))
    assert 0.9 <= coverage <= 0.99
    assert model.sigma_ == pytest.approx(0.1, rel=0.3)


def test_q2_exposes_an_overfitted_model():
    rng = np.random.default_rng(3)
    x = doe.latin_hypercube(["a", "b", "c"], 11, seed=3).coded
    y = x[:, 0] + rng.normal(0, 0.5, len(x))
    over = PolynomialSurface("quadratic").fit(x, y)  # 10 terms on 11 runs
    plain = PolynomialSurface("linear").fit(x, y)
    assert over.r2_ > 0.7 and over.r2_ > plain.r2_  # the fit looks better...
    assert over.q2_ < 0.0 and over.q2_ < plain.q2_  # ...and predicts worse than the mean


def test_backward_selection_keeps_the_true_terms_and_the_hierarchy():
    rng = np.random.default_rng(4)
    x = np.vstack([ccd()] * 2)
    model = PolynomialSurface("quadratic", factor_names=["a", "b", "c"], selection="backward").fit(
        x, truth(x) + rng.normal(0, 0.05, len(x)))
    assert {"a", "b", "c", "a*c", "b^2"} <= set(model.term_names_)  # c stays: a*c holds it
    assert "c^2" not in model.term_names_ and "a*b" not in model.term_names_


def test_aic_selection_drops_the_noise_terms():
    rng = np.random.default_rng(5)
    x = np.vstack([ccd()] * 2)
    y = truth(x) + rng.normal(0, 0.05, len(x))
    full = PolynomialSurface("quadratic", factor_names=["a", "b", "c"]).fit(x, y)
    model = PolynomialSurface("quadratic", factor_names=["a", "b", "c"], selection="aic").fit(x, y)
    assert {"a", "b", "c", "a*c", "b^2"} <= set(model.term_names_)
    assert len(model.term_names_) < len(full.term_names_) and model.aic_ < full.aic_


def test_user_terms_and_estimator_api():
    x = ccd(2)
    model = PolynomialSurface(["a", "b", "a*b"], factor_names=["a", "b"]).fit(x, 1 + x[:, 0] * x[:, 1])
    assert model.term_names_ == ["1", "a", "b", "a*b"]
    assert clone(model).get_params()["terms"] == ["a", "b", "a*b"]
    np.testing.assert_allclose(model.predict([[1.0, 1.0]]), [2.0])
    with pytest.raises(ValueError, match="fitted on 2 factors"):
        model.predict([1.0, 1.0])
    with pytest.raises(ValueError, match="fitted on 2 factors"):
        model.predict_std([[1.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="NaN or infinity"):
        model.predict([[np.nan, 1.0]])


@pytest.mark.parametrize("kwargs,X,words", [
    ({"terms": "cubic"}, ccd(2), "'terms' parameter of PolynomialSurface must be one of"),
    ({"terms": ["a", "z"], "factor_names": ["a", "b"]}, ccd(2), "'z', which is not a factor"),
    ({"selection": "forward"}, ccd(2), "'selection' parameter"),
    ({"terms": "quadratic"}, ccd(3)[:5], "need at least 10 runs"),
])
def test_bad_parameters_say_what_and_how(kwargs, X, words):
    with pytest.raises(ValueError, match=words):
        PolynomialSurface(**kwargs).fit(X, np.arange(len(X), dtype=float))


def test_sobol_indices_of_the_ishigami_function():
    """Known answer (Ishigami & Homma 1990): S1 = (0.314, 0.442, 0), ST = (0.558, 0.442, 0.244)."""
    from SALib.test_functions import Ishigami

    from surrogates import sobol_indices

    res = sobol_indices(Ishigami.evaluate, ["a", "b", "c"], n=4096, seed=1, bounds=[(-np.pi, np.pi)] * 3)
    np.testing.assert_allclose(list(res["S1"].values()), [0.314, 0.442, 0.0], atol=0.03)
    np.testing.assert_allclose(list(res["ST"].values()), [0.558, 0.442, 0.244], atol=0.03)


def test_sobol_indices_of_a_fitted_surface():
    from surrogates import sobol_indices

    x = ccd(2)
    model = PolynomialSurface("linear").fit(x, 3 * x[:, 0])
    res = sobol_indices(model.predict, ["a", "b"], n=256)
    assert res["ST"]["a"] == pytest.approx(1.0, abs=0.02) and res["ST"]["b"] == pytest.approx(0.0, abs=0.02)


def test_a_log_fit_wins_on_a_power_law_with_multiplicative_scatter_and_its_probabilities_hold():
    """y = 8 exp(1.2 a - 0.5 b) with 8 % multiplicative scatter, a range of ~11x: a quadratic in ln y is exact
    in the mean, one in y is not, and Q^2 on the scale of y says so.  Over 400 repeated designs, the
    probability the log fit gives that the mean of 4 new runs lands in a band around its prediction
    averages to the frequency with which it does (within 0.03): the probabilities are calibrated."""
    rng = np.random.default_rng(5)
    x = np.vstack([doe.central_composite(["a", "b"], face="faced", center=3).coded] * 2)
    point = np.array([[0.3, -0.2]])
    median = 8.0 * np.exp(1.2 * 0.3 + 0.1)

    def draw(x, n=1):
        return 8.0 * np.exp(1.2 * x[:, 0] - 0.5 * x[:, 1])[:, None] * np.exp(rng.normal(0, 0.08, (len(x), n)))

    y = draw(x)[:, 0]
    plain = PolynomialSurface("quadratic").fit(x, y)
    logged = PolynomialSurface("quadratic", response_transform="log").fit(x, y)
    assert logged.q2_natural_ > plain.q2_natural_ and plain.q2_natural_ == pytest.approx(plain.q2_)
    assert logged.sigma_ == pytest.approx(0.08, rel=0.35)
    assert logged.predict(point)[0] == pytest.approx(median, rel=0.05)
    p, hit = [], []
    for _ in range(400):  # the band a target's Delta makes around where the fit puts it
        model = PolynomialSurface("quadratic", response_transform="log").fit(x, draw(x)[:, 0])
        low, high = model.predict(point)[0] * np.exp([-0.04, 0.06])
        p.append(model.probability_within(point, low, high, replicates=4)[0])
        mean = np.exp(np.log(draw(point, 4)).mean())
        hit.append(low <= mean <= high)
    assert np.mean(p) == pytest.approx(np.mean(hit), abs=0.03)
    with pytest.raises(ValueError, match="A log response transform needs y > 0"):
        PolynomialSurface("linear", response_transform="log").fit(x, y - 10.0)
    with pytest.raises(ValueError, match="must be None, 'log' or 'logit'"):
        PolynomialSurface("linear", response_transform="sqrt").fit(x, y)


def test_a_logit_fit_wins_on_a_share_that_saturates_and_its_probabilities_stay_in_the_unit_interval():
    """A share of breaks in one mode, expit(3 a - 3 b) with scatter 0.1 on the logit scale: it runs from
    0.0025 to 0.9975 over the box, a quadratic in y bends through it, a linear model in logit y is exact in
    the mean; Q^2 on the scale of y says so, the fit gets the coefficients back, and the probability of a
    band around a prediction is a probability.  A share of exactly 0 or 1 is refused by name."""
    rng = np.random.default_rng(11)
    x = np.vstack([doe.central_composite(["a", "b"], face="faced", center=1).coded] * 2)
    y = expit(3.0 * x[:, 0] - 3.0 * x[:, 1] + rng.normal(0, 0.1, len(x)))
    plain = PolynomialSurface("quadratic").fit(x, y)
    share = PolynomialSurface("linear", response_transform="logit").fit(x, y)
    assert share.q2_natural_ > 0.99 > plain.q2_natural_
    assert share.coef_ == pytest.approx([0.0, 3.0, -3.0], abs=0.1)
    assert share.predict(np.array([[1.0, -1.0]]))[0] == pytest.approx(expit(6.0), abs=1e-3)
    p = share.probability_within(np.array([[0.1, 0.0], [1.0, -1.0]]), 0.5, 1.0, replicates=2)
    assert 0.5 < p[0] < 1.0 and 0.99 < p[1] <= 1.0  # a share of 0.57 predicted, the band from 0.5 up
    with pytest.raises(ValueError, match="A logit response transform needs 0 < y < 1"):
        PolynomialSurface("linear", response_transform="logit").fit(x, np.where(y > 0.9, 1.0, y))


def test_replicated_points_give_the_run_scatter_and_the_lack_of_fit_stays_in_a_mean_of_new_runs():
    """A straight line fitted to a parabola with seeded noise of sd 0.1, each point run four times: the pure
    error recovers the noise's sd; the prediction of a mean of many new runs keeps the lack of fit (it
    does not shrink to the fit's own uncertainty), and with one new run it equals the residual's."""
    rng = np.random.default_rng(3)
    x = np.repeat(np.linspace(-1, 1, 9), 4)[:, None]
    y = x[:, 0] ** 2 + rng.normal(0, 0.1, len(x))
    m = PolynomialSurface("linear").fit(x, y)
    assert m.pure_error_dof_ == 27 and 0.07 < m.pure_error_sigma_ < 0.13
    assert m.sigma_ > 2 * m.pure_error_sigma_  # the parabola's curvature: lack of fit
    at = np.array([[0.0]])
    _, fitted_only = m.predict_std(at)
    _, one_run = m.predict_std(at, replicates=1)
    _, many_runs = m.predict_std(at, replicates=1000)
    lof = np.sqrt(m.sigma_ ** 2 - m.pure_error_sigma_ ** 2)
    assert one_run[0] == pytest.approx(np.sqrt(fitted_only[0] ** 2 + m.sigma_ ** 2))
    assert many_runs[0] == pytest.approx(np.sqrt(fitted_only[0] ** 2 + lof ** 2), rel=1e-3)
    # without replicated points the whole residual counts as scatter and averages away
    single = PolynomialSurface("linear").fit(x[::4], y[::4])
    assert single.pure_error_dof_ == 0
    _, fit0 = single.predict_std(at)
    assert single.predict_std(at, replicates=1000)[1][0] == pytest.approx(fit0[0], rel=1e-2)


def test_kriging_leave_one_out_predicts_each_run_without_it():
    """A smooth surface with one run spiked by 10: Kriging's leave-one-out predicts the other runs closely
    and the spiked one from its neighbours (it was left out), so Q^2 falls by the spike's weight."""
    from surrogates import kriging, q2
    from surrogates.kriging import loo_prediction

    X = doe.full_factorial(["a", "b"], 5).coded
    y = 2 + X[:, 0] + 0.5 * X[:, 1] ** 2
    smooth = loo_prediction(kriging(2).fit(X, y), X, y)
    assert np.abs(smooth - y).max() < 0.1 and q2(y, smooth) > 0.99
    spiked = y.copy()
    spiked[12] += 10  # the centre run
    model = kriging(2).fit(X, spiked)
    loo = loo_prediction(model, X, spiked)
    assert abs(loo[12] - y[12]) < 0.5 < abs(model.predict(X[12:13])[0] - y[12])  # the fit on all runs leans to it
    assert q2(spiked, loo) < 0.5
