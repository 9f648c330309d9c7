"""Pragmatic congruence and the calibration errors of the method (Quist 2017).

For responses j (at conditions i), with lab reference y_ref and mean ybar:

* congruence holds when |y_ref - y_sim| <= Delta_j for every j;
* the normalised error is eps_j(x) = |1 - yhat_j(x) / ybar_j|;
* f1(x) = sqrt(sum_j eps_j^2) combines them as an L2 norm, and
  f(x) = sum_j w_j eps_j with sum w_j = 1 as a weighted sum.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np


def tolerance(reference: Sequence[float], kind: str, value: float | None = None, k: float = 2.0) -> float:
    """Delta_j: ``absolute`` (value in the response's unit), ``relative`` (value x |mean|) or
    ``replicates`` (k standard deviations of the lab replicates; k = 2 by default)."""
    ref = np.asarray(reference, float)
    if kind == "absolute":
        if value is None or value <= 0:
            raise ValueError(f"An absolute tolerance needs a value > 0. Got {value!r}.")
        return float(value)
    if kind == "relative":
        if value is None or value <= 0:
            raise ValueError(f"A relative tolerance needs a value > 0. Got {value!r}.")
        return float(value * abs(ref.mean()))
    if kind == "replicates":
        if len(ref) < 2:
            raise ValueError(f"A tolerance from replicates needs two or more lab values. Got {len(ref)}.")
        return float(k * ref.std(ddof=1))
    raise ValueError(f"kind must be 'absolute', 'relative' or 'replicates'. Got {kind!r}.")


def congruent(y_ref: np.ndarray, y_sim: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Per response: |y_ref - y_sim| <= Delta."""
    return np.abs(np.asarray(y_ref, float) - np.asarray(y_sim, float)) <= np.asarray(delta, float)


def normalised_error(y_hat: np.ndarray, y_bar: np.ndarray) -> np.ndarray:
    """eps = |1 - yhat / ybar|, elementwise (last axis: responses)."""
    y_bar = np.asarray(y_bar, float)
    if np.any(y_bar == 0):
        raise ValueError("The normalised error needs non-zero lab means ybar.")
    return np.abs(1.0 - np.asarray(y_hat, float) / y_bar)


def l2_error(eps: np.ndarray) -> np.ndarray:
    """f1 = sqrt(sum_j eps_j^2) over the last axis."""
    return np.sqrt(np.sum(np.square(eps), axis=-1))


def weighted_error(eps: np.ndarray, weights: Sequence[float]) -> np.ndarray:
    """f = sum_j w_j eps_j with the weights normalised to sum 1."""
    w = np.asarray(weights, float)
    if np.any(w < 0) or not w.sum() > 0:
        raise ValueError(f"Weights must be >= 0 with a positive sum. Got {w.tolist()}.")
    return np.asarray(eps, float) @ (w / w.sum())


def pareto_mask(objectives: np.ndarray) -> np.ndarray:
    """True for the non-dominated rows of an (n, m) array of objectives to minimise."""
    f = np.asarray(objectives, float)
    keep = np.ones(len(f), bool)
    for i in range(len(f)):
        if keep[i]:
            dominated = np.all(f[i] <= f, axis=1) & np.any(f[i] < f, axis=1)
            keep &= ~dominated
    return keep
