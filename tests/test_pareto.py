"""Weighted sweeps reach the convex part of a known front; NSGA-II also its non-convex part."""
import numpy as np
import pytest

from optim.pareto import knee_index, nsga2, utopia_index, weighted_sweep


def schaffer(X):  # convex front f2 = (sqrt(f1) - 2)^2 for x in [0, 2]
    x = X[:, 0]
    return np.column_stack([x ** 2, (x - 2) ** 2])


def concave(X):  # non-convex front f2 = 1 - f1^2 at x2 = 0
    return np.column_stack([X[:, 0], 1 - X[:, 0] ** 2 + X[:, 1]])


def test_weighted_sweep_traces_a_convex_front():
    front = weighted_sweep(schaffer, [-1.0], [3.0], n_weights=11)
    f = front.pareto_F
    np.testing.assert_allclose(f[:, 1], (np.sqrt(f[:, 0]) - 2) ** 2, atol=1e-5)
    assert len(np.unique(np.round(f[:, 0], 3))) >= 9 and f[:, 0].min() < 1e-6 and f[:, 1].min() < 1e-6


def test_weighted_sum_misses_a_non_convex_front_and_nsga2_does_not():
    sweep = weighted_sweep(concave, [0.0, 0.0], [1.0, 1.0], n_weights=21)
    interior_sweep = (sweep.pareto_F[:, 0] > 0.05) & (sweep.pareto_F[:, 0] < 0.95)
    assert not interior_sweep.any()  # only the two ends of the front
    ga = nsga2(concave, [0.0, 0.0], [1.0, 1.0], pop_size=40, generations=80, seed=1)
    f = ga.pareto_F
    interior = (f[:, 0] > 0.1) & (f[:, 0] < 0.9)
    assert interior.sum() >= 10
    np.testing.assert_allclose(f[interior, 1], 1 - f[interior, 0] ** 2, atol=0.02)


def test_nsga2_is_reproducible_with_a_seed():
    a = nsga2(schaffer, [-1.0], [3.0], pop_size=20, generations=20, seed=3)
    b = nsga2(schaffer, [-1.0], [3.0], pop_size=20, generations=20, seed=3)
    np.testing.assert_array_equal(a.F, b.F)


def test_knee_and_utopia_on_a_known_front():
    f = np.array([[0.0, 1.0], [0.1, 0.4], [0.3, 0.25], [1.0, 0.0]])
    assert knee_index(f) == 1
    assert utopia_index(f) == 2


def test_the_sweep_gradient_is_scipys_forward_difference_from_one_batch():
    """Each L-BFGS-B step asks the objectives once for k + 1 points, not k + 1 times for one: the same
    gradient scipy's finite differences give (steps turned back inside the bounds), the same optimum."""
    from scipy.optimize import minimize
    from scipy.optimize._numdiff import approx_derivative  # what L-BFGS-B uses without a jac

    from optim.pareto import _weighted_with_gradient

    calls = []

    def F(X):
        calls.append(len(X))
        return np.column_stack([(X[:, 0] - 0.3) ** 2 + np.sin(3 * X[:, 1]), (X[:, 1] + 0.2) ** 2 + X[:, 0] * X[:, 1]])

    lower, upper, w = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.4, 0.6])
    f = _weighted_with_gradient(F, w, lower, upper)
    for x in (np.array([0.2, -0.7]), np.array([1.0, 1.0]), np.array([-1.0, 0.0])):  # inside, at the bounds
        value, gradient = f(x)
        one = lambda z: float(F(z[None, :])[0] @ w)  # noqa: E731
        assert value == pytest.approx(one(x), rel=1e-12)
        assert gradient == pytest.approx(approx_derivative(one, x, method="2-point", bounds=(lower, upper)), rel=1e-6)
    calls.clear()
    batched = minimize(f, np.array([0.9, -0.9]), jac=True, method="L-BFGS-B", bounds=list(zip(lower, upper)))
    assert set(calls) == {3} and len(calls) == batched.nfev
    plain = minimize(lambda z: float(F(z[None, :])[0] @ w), np.array([0.9, -0.9]), method="L-BFGS-B",
                     bounds=list(zip(lower, upper)))
    assert batched.x == pytest.approx(plain.x, abs=1e-6)


def test_a_limit_penalises_only_where_its_prediction_exceeds_it_and_counts_once():
    """optim.objectives: eps of a target, plus PENALTY times the relative excess over a constraint's limit;
    a limit given twice (two targets at its condition) is one limit."""
    from types import SimpleNamespace

    from optim.objectives import PENALTY, Limit, Objectives, Target

    class Line:
        def __init__(self, a, b):
            self.a, self.b = a, b

        def predict(self, X):
            return self.a + self.b * X[:, 0]

    models = {"y@c": SimpleNamespace(factors=["x"], model=Line(2.0, 1.0)),
              "w@c": SimpleNamespace(factors=["x"], model=Line(1.0, 1.0))}
    obj = Objectives(["x"], models, [Target("y@c", 2.0, 0.2)], [Limit("w@c", 1.5)] * 2)
    X = np.array([[-1.0], [0.0], [0.5], [1.0]])
    assert np.allclose(obj.eps(X)[:, 0], [0.5, 0.0, 0.25, 0.5])
    assert np.allclose(obj.penalty(X), [0.0, 0.0, 0.0, PENALTY * 0.5 / 1.5])
    f1 = obj.problems()["f1"](X)[:, 0]
    assert np.allclose(f1, [0.5, 0.0, 0.25, 0.5 + PENALTY / 3])


def test_the_plausible_set_holds_the_truth_where_a_quadratic_bends_through_a_kink():
    """y1 = 2 + min(a, b) (a strength set by the weaker of two bond strengths) fitted by a quadratic on a
    5 x 5 grid (Q^2 0.95), y2 = 2 + b by a line, Delta 2 %, 400 hidden points at random: every hidden point
    stays compatible with both targets (the fit's own uncertainty of its mean, without the leave-one-out
    error, left 11.5 % of them out), and the exact y2 still pins b to a few % of its range."""
    from types import SimpleNamespace

    from dem_cal.calibration import sobol_box
    from optim.objectives import Objectives, Target
    from surrogates import PolynomialSurface

    rng = np.random.default_rng(3)
    grid = np.linspace(-1.0, 1.0, 5)
    x = np.array([[a, b] for a in grid for b in grid])

    def responses(X):
        return 2.0 + np.minimum(X[:, 0], X[:, 1]), 2.0 + X[:, 1]

    y1, y2 = responses(x)
    models = {"y1": SimpleNamespace(factors=["a", "b"], model=PolynomialSurface("quadratic").fit(
                  x, y1 + rng.normal(0, 0.005, len(x)))),
              "y2": SimpleNamespace(factors=["a", "b"], model=PolynomialSurface("linear").fit(
                  x, y2 + rng.normal(0, 0.005, len(x))))}

    def problem(hidden):
        h1, h2 = (float(v[0]) for v in responses(hidden[None, :]))
        return Objectives(["a", "b"], models, [Target("y1", h1, 0.02 * h1), Target("y2", h2, 0.02 * h2)])

    hidden = rng.uniform(-1.0, 1.0, (400, 2))
    assert all(problem(h).compatible(h[None, :], 0.95).all() for h in hidden)
    box = sobol_box(2, 4096, 7)
    for h in ([0.2, 0.6], [0.6, 0.2], [-0.5, 0.5]):
        inside = problem(np.array(h)).compatible(box, 0.95).all(axis=1)
        assert np.ptp(box[inside, 1]) / 2 < 0.1
