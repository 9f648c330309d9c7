"""Weighted-sum sweeps and NSGA-II over vector objectives, and the points a user picks.

An objective here is any ``F(X) -> (n, m)`` of coded points ``X`` (n, k) in a
box.  ``weighted_sweep`` minimises sum_j w_j F_j for weights across the
simplex (scipy, multi-start) and returns the attainable set and its Pareto
subset; ``nsga2`` runs pymoo's NSGA-II on the same objectives as a
cross-check (a weighted sum cannot reach the non-convex parts of a front).
"""
from __future__ import annotations

import math

from dataclasses import dataclass
from typing import Callable

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem
from pymoo.optimize import minimize as pymoo_minimize
from scipy.optimize import minimize
from scipy.stats import qmc

from optim.congruence import pareto_mask

ObjectiveVector = Callable[[np.ndarray], np.ndarray]  # coded points (rows) -> objective values (rows)


@dataclass
class Front:
    """Evaluated points X (coded), their objectives F, and which are Pareto-optimal."""

    method: str
    X: np.ndarray
    F: np.ndarray
    optimal: np.ndarray

    @property
    def pareto_X(self) -> np.ndarray:
        return self.X[self.optimal]

    @property
    def pareto_F(self) -> np.ndarray:
        return self.F[self.optimal]


def simplex_weights(m: int, n: int, seed: int = 0) -> np.ndarray:
    """n weight vectors on the m-simplex: evenly spaced for m = 2, quasi-random otherwise."""
    if m == 1:
        return np.ones((1, 1))
    if m == 2:
        w = np.linspace(0.0, 1.0, n)
        return np.column_stack([w, 1 - w])
    # the first n points of the sequence (what .random(n) gives), drawn as a power of two to keep
    # scipy from warning about balance on every calibration
    u = qmc.Sobol(m, rng=np.random.default_rng(seed)).random_base2(max(0, math.ceil(math.log2(n))))[:n]
    e = -np.log(np.clip(u, 1e-12, 1.0))  # exponential spacings -> uniform on the simplex
    return e / e.sum(axis=1, keepdims=True)


_STEP = math.sqrt(np.finfo(float).eps)  # scipy's forward-difference step (relative)


def _weighted_with_gradient(F: ObjectiveVector, w: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """x -> (w.F(x), its forward-difference gradient) from one call of F on x and its k steps.

    The steps are scipy's own for L-BFGS-B (sqrt(eps) max(1, |x|), turned back inside the bounds), so the
    search is the one scipy would make; F sees one batch of k + 1 points instead of k + 1 calls of one
    point each, which is where a surrogate's prediction spends its time.
    """
    def value_and_gradient(x: np.ndarray) -> tuple[float, np.ndarray]:
        h = _STEP * np.where(x >= 0, 1.0, -1.0) * np.maximum(1.0, np.abs(x))
        h = np.where((x + h > upper) | (x + h < lower), -h, h)
        X = np.vstack([x, x + np.diag(h)])
        values = F(X) @ w
        return float(values[0]), (values[1:] - values[0]) / (X[1:].diagonal() - x)

    return value_and_gradient



def weighted_sweep(F: ObjectiveVector, lower: np.ndarray, upper: np.ndarray, n_weights: int = 21,
                   starts: int = 4, seed: int = 0) -> Front:
    """Minimise w.F(x) for each weight vector; the optima form the attainable set."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    k = len(lower)
    m = F(((lower + upper) / 2)[None, :]).shape[1]
    x0s = qmc.scale(qmc.LatinHypercube(d=k, rng=np.random.default_rng(seed)).random(starts), lower, upper)
    xs = []
    for w in simplex_weights(m, n_weights, seed):
        best = None
        for x0 in x0s:
            res = minimize(_weighted_with_gradient(F, w, lower, upper), x0, jac=True, method="L-BFGS-B",
                           bounds=list(zip(lower, upper)))
            if best is None or res.fun < best.fun:
                best = res
        xs.append(best.x)
    X = np.array(xs)
    values = F(X)
    return Front("weighted_sum", X, values, pareto_mask(values))


class _Problem(Problem):
    def __init__(self, F: ObjectiveVector, lower: np.ndarray, upper: np.ndarray, m: int):
        super().__init__(n_var=len(lower), n_obj=m, xl=lower, xu=upper)
        self._F = F

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = self._F(x)


def nsga2(F: ObjectiveVector, lower: np.ndarray, upper: np.ndarray, pop_size: int = 40, generations: int = 60,
          seed: int = 0) -> Front:
    """pymoo's NSGA-II (Deb et al. 2002) on the same objectives; returns its final non-dominated set."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    m = F(((lower + upper) / 2)[None, :]).shape[1]
    res = pymoo_minimize(_Problem(F, lower, upper, m), NSGA2(pop_size=pop_size), ("n_gen", generations),
                         seed=seed, verbose=False)
    X = np.atleast_2d(res.X)
    values = F(X)
    return Front("nsga2", X, values, pareto_mask(values))


def knee_index(F: np.ndarray) -> int:
    """The Pareto point farthest from the line (2 objectives) or plane through the normalised extremes.

    For more than two objectives, the point of largest distance below the hyperplane
    sum(f_norm) = 1 (the same idea, Das 1999).
    """
    f = np.asarray(F, float)
    span = f.max(axis=0) - f.min(axis=0)
    span[span == 0] = 1.0
    g = (f - f.min(axis=0)) / span
    return int(np.argmax(1.0 - g.sum(axis=1)))


def utopia_index(F: np.ndarray) -> int:
    """The point nearest to the ideal point (each objective at its minimum), objectives normalised."""
    f = np.asarray(F, float)
    span = f.max(axis=0) - f.min(axis=0)
    span[span == 0] = 1.0
    g = (f - f.min(axis=0)) / span
    return int(np.argmin(np.sqrt((g ** 2).sum(axis=1))))
