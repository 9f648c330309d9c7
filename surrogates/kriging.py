"""Kriging (a Gaussian process) over coded factors: the surrogate beside the polynomial.

One kernel for every response: a constant times an anisotropic RBF (one length scale per factor, 0.01-100
in coded units) plus a white-noise nugget that absorbs the seed scatter of the runs; y is normalised, and
the hyper-parameters are fitted from four starts (scikit-learn's marginal-likelihood optimiser).
Its leave-one-out refits start from the full fit's optimum, once: four random starts per refit cost four
times as much and may land each left-out set in another basin than the model being judged.
"""
from __future__ import annotations

import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel


def kriging(n_factors: int) -> GaussianProcessRegressor:
    """An unfitted Kriging model of ``n_factors`` coded factors."""
    kernel = (ConstantKernel(1.0) * RBF(length_scale=np.ones(n_factors), length_scale_bounds=(1e-2, 1e2))
              + WhiteKernel(1e-3))
    return GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=3, random_state=0)


def loo_prediction(model: GaussianProcessRegressor, X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each run's prediction by the Kriging ``model`` (fitted on X, y) refitted without that run, its
    hyper-parameters re-optimised from the fitted ones."""
    keep = ~np.eye(len(y), dtype=bool)
    with warnings.catch_warnings():  # a start at (or near) the optimum ends L-BFGS-B's line search at once
        warnings.simplefilter("ignore", ConvergenceWarning)
        return np.array([GaussianProcessRegressor(kernel=model.kernel_, normalize_y=True, n_restarts_optimizer=0)
                         .fit(X[k], y[k]).predict(X[i:i + 1])[0] for i, k in enumerate(keep)])
