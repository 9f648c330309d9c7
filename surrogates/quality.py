"""How well a surrogate predicts what it was not fitted on: Q^2, k-fold CV, lack of fit, Kriging beside it.

Q^2 = 1 - PRESS / SST on the response's own scale is the calibration's gate; for a polynomial it comes from
the leave-one-out predictions of its hat matrix, for Kriging from refitting without each run (the
hyper-parameters re-optimised each time, from the fitted ones: a leave-one-out with fixed
hyper-parameters reads looser).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import stats
from sklearn.model_selection import KFold, cross_val_predict

from surrogates.kriging import kriging, loo_prediction
from surrogates.polynomial import TRANSFORMS, PolynomialSurface, pure_error
from surrogates.sensitivity import sobol_indices


def q2(y: np.ndarray, y_cv: np.ndarray) -> float:
    """1 - PRESS / SST of cross-validated predictions ``y_cv`` of ``y`` (nan when y does not vary)."""
    sst = float(((y - y.mean()) ** 2).sum())
    return 1 - float(((y - y_cv) ** 2).sum()) / sst if sst > 0 else float("nan")


def lack_of_fit(X: np.ndarray, y: np.ndarray, fitted: np.ndarray, n_params: int) -> dict | None:
    """F test of lack of fit against pure error from replicated points (None without replicates)."""
    ss_pe, df_pe = pure_error(X, y)
    df_lof = len({tuple(row) for row in np.round(X, 9)}) - n_params
    if df_pe <= 0 or df_lof <= 0 or ss_pe <= 0:
        return None
    ss_lof = float(((y - fitted) ** 2).sum()) - ss_pe
    f = (ss_lof / df_lof) / (ss_pe / df_pe)
    return {"F": f, "df_lof": df_lof, "df_pe": df_pe, "p_value": float(stats.f.sf(f, df_lof, df_pe))}


def quality(model, X: np.ndarray, y: np.ndarray, factors: Sequence[str], folds: int) -> dict:
    """R^2, adjusted R^2, Q^2 (PRESS), RMSE, k-fold CV RMSE, lack of fit, Kriging's LOO Q^2 beside a
    polynomial, the leave-one-out predictions and the Sobol indices of a fitted ``model`` of (X, y)."""
    n = len(y)
    out: dict = {"runs": n, "factors": list(factors)}
    if isinstance(model, PolynomialSurface):
        m = model
        scale = TRANSFORMS[m.response_transform][0]  # the scale the model was fitted on
        # r2, adj_r2, rmse, coefficients: of the fit on its own scale; q2: on the response's scale, the gate's
        out.update({"terms": m.term_names_, "coef": m.coef_.tolist(), "stderr": m.stderr_.tolist(),
                    "p_values": m.p_values_.tolist(), "r2": m.r2_, "adj_r2": m.adj_r2_, "q2": m.q2_natural_,
                    "transform": m.response_transform or "none", "rmse": m.rmse_,
                    "pure_error_sigma": m.pure_error_sigma_, "pure_error_dof": m.pure_error_dof_,
                    "lack_of_fit": lack_of_fit(X, scale(y), scale(m.predict(X)), len(m.terms_))})
        k = min(folds, n)
        if n - n // k > len(m.terms_):
            cv = cross_val_predict(PolynomialSurface(m.terms_as_strings(), factor_names=list(factors),
                                                     response_transform=m.response_transform), X, y,
                                   cv=KFold(k, shuffle=True, random_state=0))
            out["cv_rmse"] = float(np.sqrt(np.mean((cv - y) ** 2)))
        loo = m.loo_prediction_
    else:
        loo = loo_prediction(model, X, y)
        out.update({"q2": q2(y, loo), "r2": float(model.score(X, y))})
    out["loo_prediction"] = loo.tolist()
    out["observed"] = y.tolist()
    out["fitted"] = model.predict(X).tolist()
    if isinstance(model, PolynomialSurface) and n >= 4:
        out["kriging_q2"] = q2(y, loo_prediction(kriging(len(factors)).fit(X, y), X, y))
    out["sobol"] = sobol_indices(model.predict, list(factors), n=512)
    return out
