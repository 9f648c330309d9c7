"""Polynomial response surfaces in coded units, as a scikit-learn estimator.

``PolynomialSurface(terms=...)`` builds its model terms (``linear``,
``interaction``, ``quadratic`` or an explicit list such as ``["a", "b",
"a*b", "a^2"]``), fits them by least squares (scikit-learn's
``LinearRegression``), and keeps the numbers a response-surface user judges a
model by: coefficients with standard errors and p-values, R^2, adjusted R^2,
predicted R^2 (Q^2 from PRESS, through the hat matrix), RMSE, and prediction
intervals.  ``selection="backward"`` drops terms by p-value and
``selection="aic"`` by Akaike's criterion n ln(SSE/n) + 2p, both keeping the
hierarchy (a term stays while a higher term containing it stays).
``response_transform="log"`` fits ln y instead (a strength, stiffness or force
that spans a factor of several over the box is often closer to a polynomial in
its logarithm, and its scatter closer to constant there): the statistics are
those of the fit of ln y, ``predict`` returns exp of it (the median), and
``q2_natural_`` is Q^2 of the leave-one-out predictions back on the scale of y,
the number to compare the two fits by.  ``response_transform="logit"`` fits ln(y / (1 - y)) of a share
in (0, 1) (the share of bonds broken in tension: a sigmoid in ln(strength ratio), which the logit turns into
a near-linear function of log-coded strengths, where a polynomial in y bends through 0 and 1).
"""
from __future__ import annotations

from itertools import combinations
from typing import Sequence

import numpy as np
from scipy import stats
from scipy.special import expit, logit
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.linear_model import LinearRegression
from sklearn.utils.validation import check_is_fitted, check_X_y

# response transforms: (forward y -> model scale, back, the y the forward takes)
TRANSFORMS = {None: (np.asarray, np.asarray, lambda y: True),
              "log": (np.log, np.exp, lambda y: bool(np.all(y > 0))),
              "logit": (logit, expit, lambda y: bool(np.all((y > 0) & (y < 1))))}
TRANSFORM_DOMAIN = {"log": "y > 0", "logit": "0 < y < 1"}
SCALE_NAMES = {"none": "y", "log": "ln y", "logit": "logit y"}  # what a stored fit's "transform" was fitted on

Term = tuple[int, ...]  # factor indices, repeated for powers: (0, 0) is a^2, (0, 1) is a*b, () the intercept

_TERM_SETS = ("linear", "interaction", "quadratic")


def standard_terms(n_factors: int, kind: str) -> list[Term]:
    """Intercept plus the terms of a standard model of ``n_factors`` factors."""
    if kind not in _TERM_SETS:
        raise ValueError(f"The 'terms' parameter of PolynomialSurface must be one of {_TERM_SETS} or a list "
                         f"of term strings. Got {kind!r} instead.")
    terms: list[Term] = [()] + [(i,) for i in range(n_factors)]
    if kind in ("interaction", "quadratic"):
        terms += list(combinations(range(n_factors), 2))
    if kind == "quadratic":
        terms += [(i, i) for i in range(n_factors)]
    return terms


def parse_terms(specs: Sequence[str], names: Sequence[str]) -> list[Term]:
    """``["a", "a*b", "b^2"]`` -> terms over ``names`` (the intercept is always included)."""
    index = {n: i for i, n in enumerate(names)}
    terms: list[Term] = [()]
    for spec in specs:
        factors: list[int] = []
        for part in spec.replace(" ", "").split("*"):
            name, _, power = part.partition("^")
            if name not in index:
                raise ValueError(f"Term {spec!r} names {name!r}, which is not a factor. Factors: {list(names)}.")
            factors += [index[name]] * (int(power) if power else 1)
        term = tuple(sorted(factors))
        if term not in terms:
            terms.append(term)
    return terms


def term_name(term: Term, names: Sequence[str]) -> str:
    if not term:
        return "1"
    out = []
    for i in sorted(set(term)):
        power = term.count(i)
        out.append(names[i] + (f"^{power}" if power > 1 else ""))
    return "*".join(out)


def design_matrix(X: np.ndarray, terms: Sequence[Term]) -> np.ndarray:
    X = np.asarray(X, float)
    return np.column_stack([np.prod(X[:, list(t)], axis=1) if t else np.ones(len(X)) for t in terms])


def _contains(big: Term, small: Term) -> bool:
    rest = list(big)
    for i in small:
        if i not in rest:
            return False
        rest.remove(i)
    return True


def pure_error(X: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """(sum of squares, degrees of freedom) of y about the mean of its replicated rows of X: the scatter
    between runs at one point (seeds), whatever the model."""
    groups: dict = {}
    for key, value in zip(map(tuple, np.round(np.asarray(X, float), 9)), np.asarray(y, float)):
        groups.setdefault(key, []).append(value)
    ss = float(sum(((np.array(v) - np.mean(v)) ** 2).sum() for v in groups.values()))
    return ss, len(y) - len(groups)


class PolynomialSurface(RegressorMixin, BaseEstimator):
    """Least-squares polynomial in coded factors with the statistics of response-surface methodology."""

    def __init__(self, terms: str | Sequence[str] = "quadratic", factor_names: Sequence[str] | None = None,
                 selection: str | None = None, alpha_to_remove: float = 0.05, response_transform: str | None = None):
        self.terms = terms
        self.factor_names = factor_names
        self.selection = selection
        self.alpha_to_remove = alpha_to_remove
        self.response_transform = response_transform

    def _names(self, n: int) -> list[str]:
        names = list(self.factor_names) if self.factor_names is not None else [f"x{i}" for i in range(n)]
        if len(names) != n:
            raise ValueError(f"factor_names has {len(names)} names for {n} columns of X.")
        return names

    def fit(self, X, y) -> "PolynomialSurface":
        if self.selection not in (None, "backward", "aic"):
            raise ValueError(f"The 'selection' parameter of PolynomialSurface must be None, 'backward' or 'aic'. "
                             f"Got {self.selection!r} instead.")
        if not 0 < self.alpha_to_remove < 1:
            raise ValueError(f"The 'alpha_to_remove' parameter must be in (0, 1). Got {self.alpha_to_remove!r}.")
        if self.response_transform not in TRANSFORMS:
            raise ValueError(f"The 'response_transform' parameter of PolynomialSurface must be None, 'log' or "
                             f"'logit'. Got {self.response_transform!r} instead.")
        X, y = check_X_y(X, y, y_numeric=True)
        natural = y
        if self.response_transform is not None:
            forward, _, takes = TRANSFORMS[self.response_transform]
            if not takes(y):
                raise ValueError(f"A {self.response_transform} response transform needs "
                                 f"{TRANSFORM_DOMAIN[self.response_transform]}. Got y in [{y.min():g}, {y.max():g}].")
            y = forward(y)
        self.n_features_in_ = X.shape[1]
        names = self._names(X.shape[1])
        terms = (standard_terms(X.shape[1], self.terms) if isinstance(self.terms, str)
                 else parse_terms(self.terms, names))
        self._fit_terms(X, y, terms)
        while self.selection is not None:
            removable = [k for k, t in enumerate(self.terms_) if t and not any(
                o != t and _contains(o, t) for o in self.terms_)]
            if not removable:
                break
            if self.selection == "backward":
                worst = max(removable, key=lambda k: self.p_values_[k])
                if not self.p_values_[worst] > self.alpha_to_remove:
                    break
                self._fit_terms(X, y, [t for k, t in enumerate(self.terms_) if k != worst])
                continue
            current = self.aic_
            kept = list(self.terms_)
            trials = {k: [t for j, t in enumerate(kept) if j != k] for k in removable}
            scores = {}
            for k, reduced in trials.items():
                self._fit_terms(X, y, reduced)
                scores[k] = self.aic_
            best = min(scores, key=scores.get)
            if scores[best] < current:
                self._fit_terms(X, y, trials[best])
            else:
                self._fit_terms(X, y, kept)
                break
        self.term_names_ = [term_name(t, names) for t in self.terms_]
        ss_pe, self.pure_error_dof_ = pure_error(X, y)
        self.pure_error_sigma_ = float(np.sqrt(ss_pe / self.pure_error_dof_)) if self.pure_error_dof_ > 0 else np.nan
        with np.errstate(divide="ignore", invalid="ignore"):
            loo = y - (y - design_matrix(X, self.terms_) @ self.coef_) / np.clip(1 - self.leverage_, 1e-12, None)
        self.loo_prediction_ = self._back(loo)
        observed = natural
        sst = float(((observed - observed.mean()) ** 2).sum())
        self.q2_natural_ = (1 - float(((observed - self.loo_prediction_) ** 2).sum()) / sst
                            if sst > 0 and np.isfinite(self.press_) else np.nan)
        return self

    def _back(self, z: np.ndarray) -> np.ndarray:
        """Model scale -> the scale of y."""
        return TRANSFORMS[self.response_transform][1](z)

    def _fit_terms(self, X: np.ndarray, y: np.ndarray, terms: list[Term]) -> None:
        A = design_matrix(X, terms)
        n, p = A.shape
        if n < p:
            raise ValueError(f"{p} model terms need at least {p} runs. Got {n}: choose fewer terms or augment "
                             f"the design.")
        model = LinearRegression(fit_intercept=False).fit(A, y)
        resid = y - model.predict(A)
        dof = n - p
        sse = float(resid @ resid)
        sst = float(((y - y.mean()) ** 2).sum())
        xtx_inv = np.linalg.pinv(A.T @ A)
        leverage = np.einsum("ij,jk,ik->i", A, xtx_inv, A)
        sigma2 = sse / dof if dof > 0 else np.nan
        with np.errstate(divide="ignore", invalid="ignore"):
            press_resid = resid / (1.0 - leverage)
            stderr = np.sqrt(np.diag(xtx_inv) * sigma2)
            t = model.coef_ / stderr
        press = float(press_resid @ press_resid) if np.all(leverage < 1 - 1e-10) else np.inf
        self.terms_ = list(terms)
        self.coef_ = model.coef_
        self.stderr_ = stderr
        self.p_values_ = 2 * stats.t.sf(np.abs(t), dof) if dof > 0 else np.full(p, np.nan)
        self.dof_resid_ = dof
        self.sigma_ = float(np.sqrt(sigma2)) if dof > 0 else np.nan
        self.r2_ = 1 - sse / sst if sst > 0 else np.nan
        self.adj_r2_ = 1 - (sse / dof) / (sst / (n - 1)) if dof > 0 and sst > 0 else np.nan
        self.q2_ = 1 - press / sst if sst > 0 else np.nan
        self.rmse_ = float(np.sqrt(sse / n))
        self.aic_ = n * np.log(max(sse, 1e-300) / n) + 2 * p
        self.press_ = press
        self.leverage_ = leverage
        self._xtx_inv = xtx_inv

    def terms_as_strings(self) -> list[str]:
        """The fitted terms in the form the ``terms`` parameter takes (to refit the same model)."""
        check_is_fitted(self, "coef_")
        return [name for name in self.term_names_ if name != "1"]

    def _checked(self, X) -> np.ndarray:
        """X as a float array of the fitted width: the check of scikit-learn's ``validate_data`` without its
        cost per call (an optimiser's finite differences call ``predict`` thousands of times)."""
        check_is_fitted(self, "coef_")
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has shape {X.shape}, but PolynomialSurface is fitted on {self.n_features_in_} "
                             f"factors: pass a 2-D array of {self.n_features_in_} columns.")
        if not np.isfinite(X).all():
            raise ValueError("X holds NaN or infinity; a prediction needs finite coded factors.")
        return X

    def predict(self, X) -> np.ndarray:
        return self._back(design_matrix(self._checked(X), self.terms_) @ self.coef_)

    def predict_std(self, X, replicates: int | None = None,
                    cross_validated: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(mean, standard deviation) of the prediction on the model's scale (ln y or logit y when transformed):
        of the fitted mean, or with ``replicates`` of the mean of that many new runs.  ``cross_validated``
        keeps the fitted mean's variance at least at the leave-one-out mean square error beyond the pure error
        (all of it without replicated points): the error of the model's form (a quadratic through a kink),
        which the fit's own uncertainty, exact only for the right form, does not hold.  A new mean adds the
        runs' own scatter over sqrt(replicates) and the model's lack of fit, which replicates do not
        average away: with two or more degrees of freedom of pure error (replicated points) the scatter is
        the pure error and the lack of fit what the residual variance holds beyond it; without, the whole
        residual variance counts as scatter.  The residual degrees of freedom (``dof_resid_``) make it a t
        variable."""
        A = design_matrix(self._checked(X), self.terms_)
        var = self.sigma_ ** 2 * np.einsum("ij,jk,ik->i", A, self._xtx_inv, A)
        if cross_validated and np.isfinite(self.press_):  # a saturated design has no leave-one-out error
            pure = self.pure_error_sigma_ ** 2 if self.pure_error_dof_ >= 2 else 0.0
            var = np.maximum(var, self.press_ / len(self.leverage_) - pure)
        if replicates:
            if self.pure_error_dof_ >= 2:
                scatter = self.pure_error_sigma_ ** 2
                var = var + max(0.0, self.sigma_ ** 2 - scatter) + scatter / replicates
            else:
                var = var + self.sigma_ ** 2 / replicates
        return A @ self.coef_, np.sqrt(var)

    def predict_interval(self, X, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Prediction and the ``level`` prediction interval of a new observation: (mean, low, high), on
        the scale of y."""
        mean, sd = self.predict_std(X, replicates=1)
        half = stats.t.ppf(1 - (1 - level) / 2, self.dof_resid_) * sd
        return self._back(mean), self._back(mean - half), self._back(mean + half)

    def mean_interval(self, X, level: float = 0.95, cross_validated: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The ``level`` interval of the model's mean response at each row of X (not of a new run), on the
        scale of y; ``cross_validated`` as in ``predict_std``."""
        mean, sd = self.predict_std(X, cross_validated=cross_validated)
        half = stats.t.ppf(1 - (1 - level) / 2, max(self.dof_resid_, 1)) * sd
        return self._back(mean - half), self._back(mean + half)

    def probability_within(self, X, low: float, high: float, replicates: int) -> np.ndarray:
        """P(low <= the mean of ``replicates`` new runs <= high) at each row of X, from the t variable of
        ``predict_std``, the bounds taken to the model's scale (with the log transform, of the geometric mean)."""
        mean, sd = self.predict_std(X, replicates)
        if self.response_transform == "log":
            low, high = np.log(max(low, 1e-300)), np.log(high)
        elif self.response_transform == "logit":
            low, high = logit(min(max(low, 0.0), 1.0)), logit(min(max(high, 0.0), 1.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            p = stats.t.cdf((high - mean) / sd, self.dof_resid_) - stats.t.cdf((low - mean) / sd, self.dof_resid_)
        return np.where(sd > 0, p, ((mean >= low) & (mean <= high)).astype(float))
