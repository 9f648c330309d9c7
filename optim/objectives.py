"""The calibration problem over fitted surrogates, as functions of coded factor values (pure numerics, no I/O).

The normalised errors eps_j(x) = |1 - yhat_j(x) / y_ref_j| of the calibrated targets, a penalty where a
constrained prediction exceeds its limit, the second objective f2 = w2 wall / max wall + (1 - w2) r(x), and
the probability that a verification's mean lands within every target's Delta.  The calibration stage
(``dem_cal.calibration.objectives``) builds one from a study and its fits; the algorithms of ``optim.pareto``
minimise its ``problems``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy import stats

from optim.congruence import l2_error, normalised_error

PENALTY = 1e3  # per unit of relative excess over a constraint's limit


@dataclass(frozen=True)
class Target:
    """A calibrated lab value: the surrogate predicting it (``key``, "response@condition"), y_ref and Delta."""
    key: str
    value: float
    delta: float


@dataclass(frozen=True)
class Limit:
    """A constraint: the prediction of surrogate ``key`` stays at or below ``max``."""
    key: str
    max: float


@dataclass(frozen=True)
class SecondObjective:
    """f2 = w2 * wall time / ``wall_scale`` + (1 - w2) * ``response`` (surrogate keys), one problem per w2."""
    wall: str
    response: str
    wall_scale: float
    w2: tuple[float, ...]


class Objectives:
    """Objective vectors of a calibration over ``factors`` (the columns of every X, coded in [-1, 1]).

    ``models`` maps a surrogate key to an object with ``factors`` (the names it reads) and a fitted
    ``model`` (``predict``; a polynomial's ``probability_within``, or a Gaussian process's
    ``predict(return_std=True)``, for the probability of congruence).
    """

    def __init__(self, factors: Sequence[str], models: Mapping[str, object], targets: Sequence[Target],
                 limits: Sequence[Limit] = (), second: SecondObjective | None = None):
        self.factors = list(factors)
        self.models = dict(models)
        self.targets = list(targets)
        self.limits = list(dict.fromkeys(limits))
        self.second = second
        self.y_bar = np.array([t.value for t in self.targets])
        self.deltas = np.array([t.delta for t in self.targets])
        self.labels = [f"eps[{t.key}]" for t in self.targets]
        self._columns = {k: [self.factors.index(f) for f in s.factors] for k, s in self.models.items()}

    def predict(self, key: str, X: np.ndarray) -> np.ndarray:
        """Surrogate ``key``'s prediction at the rows of X."""
        return self.models[key].model.predict(np.asarray(X)[:, self._columns[key]])

    def predictions(self, x: np.ndarray) -> np.ndarray:
        """The calibrated targets' predictions at one coded point (for finite differences)."""
        return np.array([self.predict(t.key, x[None, :])[0] for t in self.targets])

    def congruence_probability(self, X: np.ndarray, replicates: int) -> tuple[np.ndarray, np.ndarray]:
        """P(every calibrated target's verified mean lands within its Delta) at each row of X, and the
        probability per target (columns in the order of ``targets``), targets taken as independent.

        The mean of ``replicates`` verification runs is predicted with the surrogate's uncertainty plus the
        runs' own scatter: a polynomial's t variable from its residual sigma (which holds the seed scatter),
        on the scale it was fitted on (ln y for a log fit); a Gaussian process's normal one, nugget included."""
        per = []
        for t in self.targets:
            model, Xs = self.models[t.key].model, np.asarray(X)[:, self._columns[t.key]]
            low, high = t.value - t.delta, t.value + t.delta
            if hasattr(model, "probability_within"):
                per.append(model.probability_within(Xs, low, high, replicates))
                continue
            mean, sd = model.predict(Xs, return_std=True)
            with np.errstate(divide="ignore", invalid="ignore"):
                p = stats.norm.cdf((high - mean) / sd) - stats.norm.cdf((low - mean) / sd)
            per.append(np.where(sd > 0, p, (np.abs(mean - t.value) <= t.delta).astype(float)))
        per = np.column_stack(per)
        return np.prod(per, axis=1), per

    def compatible(self, X: np.ndarray, level: float) -> np.ndarray:
        """Whether each target's band y_ref +- Delta meets the ``level`` interval of its surrogate's mean at
        each row of X (columns in the order of ``targets``): a polynomial's with its leave-one-out error as
        the least uncertainty of its mean (``PolynomialSurface.predict_std``), a Gaussian process's normal
        one, nugget included.  However uncertain a surrogate, the point its mean passes through stays."""
        out = []
        for t in self.targets:
            model, Xs = self.models[t.key].model, np.asarray(X)[:, self._columns[t.key]]
            if hasattr(model, "mean_interval"):
                low, high = model.mean_interval(Xs, level)
            else:
                mean, sd = model.predict(Xs, return_std=True)
                half = stats.norm.ppf(1 - (1 - level) / 2) * sd
                low, high = mean - half, mean + half
            out.append((high >= t.value - t.delta) & (low <= t.value + t.delta))
        return np.column_stack(out)

    def eps(self, X: np.ndarray) -> np.ndarray:
        """The normalised errors eps_j at the rows of X (columns in the order of ``targets``)."""
        return normalised_error(np.column_stack([self.predict(t.key, X) for t in self.targets]), self.y_bar)

    def penalty(self, X: np.ndarray) -> np.ndarray:
        total = np.zeros(len(X))
        for limit in self.limits:
            excess = self.predict(limit.key, X) - limit.max
            total += PENALTY * np.clip(excess / max(abs(limit.max), 1e-12), 0, None)
        return total

    def f2(self, X: np.ndarray, w2: float) -> np.ndarray:
        s = self.second
        return w2 * self.predict(s.wall, X) / s.wall_scale + (1 - w2) * self.predict(s.response, X)

    def problems(self) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """Named objective vectors: (f1, f2) per w2 when a second objective is asked, else the eps_j."""
        if self.second:
            return {f"f1_f2_w2={w2:g}": (lambda X, w2=w2: np.column_stack(
                [l2_error(self.eps(X)) + self.penalty(X), self.f2(X, w2) + self.penalty(X)]))
                for w2 in self.second.w2}
        if len(self.targets) == 1:
            return {"f1": lambda X: l2_error(self.eps(X))[:, None] + self.penalty(X)[:, None]}
        return {"eps": lambda X: self.eps(X) + self.penalty(X)[:, None]}
