"""Sobol sensitivity indices of a surrogate over the coded box, with SALib.

Saltelli's sampling (``SALib.sample.sobol``) and Jansen/Saltelli estimators
(``SALib.analyze.sobol``): first-order S1 and total ST indices with confidence
half-widths.  Costs N (k + 2) evaluations of the surrogate, not of YADE.
Reference: Saltelli et al. (2010), Comput. Phys. Commun. 181:259-270.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import sobol as sobol_sample


def sobol_indices(predict: Callable[[np.ndarray], np.ndarray], names: Sequence[str], n: int = 1024,
                  seed: int = 0, bounds: Sequence[tuple[float, float]] | None = None) -> dict:
    """S1, ST and their 95 % confidence half-widths per factor (coded box [-1, 1] unless ``bounds``)."""
    names = list(names)
    if len(names) < 2:
        return {"S1": {names[0]: 1.0}, "ST": {names[0]: 1.0}, "S1_conf": {names[0]: 0.0},
                "ST_conf": {names[0]: 0.0}} if names else {}
    problem = {"num_vars": len(names), "names": names, "bounds": [list(b) for b in (bounds or [(-1.0, 1.0)] * len(names))]}
    X = sobol_sample.sample(problem, n, calc_second_order=False, seed=seed)
    Y = np.asarray(predict(X), float)
    if np.ptp(Y) == 0:
        zeros = {k: 0.0 for k in names}
        return {"S1": zeros, "ST": zeros, "S1_conf": zeros, "ST_conf": zeros}
    res = sobol_analyze.analyze(problem, Y, calc_second_order=False, seed=seed)
    return {key: dict(zip(names, np.asarray(res[key], float).tolist())) for key in ("S1", "ST", "S1_conf", "ST_conf")}
