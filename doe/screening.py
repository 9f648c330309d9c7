"""Screening analysis of two-level designs, the mirror of the screening plans.

``main_effects`` and ``interaction_effects`` estimate effects from a coded
two-level design; ``lenth`` judges them without an error estimate (saturated
designs such as Plackett-Burman), following Lenth (1989), "Quick and easy
analysis of unreplicated factorials", Technometrics 31(4):469-473.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Sequence

import numpy as np
from scipy import stats


def _check(coded: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    coded = np.asarray(coded, float)
    y = np.asarray(y, float)
    if coded.ndim != 2 or y.ndim != 1 or len(coded) != len(y):
        raise ValueError(f"coded must be (runs, factors) and y (runs,). Got {coded.shape} and {y.shape}.")
    if not np.all(np.isfinite(y)):
        raise ValueError("y must be finite: drop failed runs before screening.")
    return coded, y


def main_effects(coded: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Effect of each factor: mean response at +1 minus mean response at -1 (two-level points only)."""
    coded, y = _check(coded, y)
    effects = []
    for j in range(coded.shape[1]):
        hi, lo = y[coded[:, j] > 0.5], y[coded[:, j] < -0.5]
        effects.append(hi.mean() - lo.mean() if len(hi) and len(lo) else np.nan)
    return np.array(effects)


def interaction_effects(coded: np.ndarray, y: np.ndarray) -> dict[tuple[int, int], float]:
    """Two-factor interaction effects from the product columns (aliased in resolution III designs)."""
    coded, y = _check(coded, y)
    out = {}
    for a, b in combinations(range(coded.shape[1]), 2):
        column = coded[:, a] * coded[:, b]
        hi, lo = y[column > 0.5], y[column < -0.5]
        out[(a, b)] = hi.mean() - lo.mean() if len(hi) and len(lo) else np.nan
    return out


@dataclass
class LenthResult:
    effects: np.ndarray
    pse: float
    margin_of_error: float
    simultaneous_margin: float
    t_ratios: np.ndarray
    active: np.ndarray  # |effect| > margin of error


def lenth(effects: Sequence[float], level: float = 0.95) -> LenthResult:
    """Lenth's pseudo standard error and margins of error for m effect estimates.

    s0 = 1.5 median|c|; PSE = 1.5 median{|c| : |c| < 2.5 s0}; ME = t(1-(1-level)/2, m/3) PSE;
    SME uses the Bonferroni-like gamma = (1 + level^(1/m))/2.
    """
    c = np.asarray(effects, float)
    m = len(c)
    if m < 3:
        raise ValueError(f"Lenth's method needs at least 3 effects. Got {m}.")
    s0 = 1.5 * np.median(np.abs(c))
    small = np.abs(c)[np.abs(c) < 2.5 * s0]
    pse = 1.5 * np.median(small) if len(small) else s0
    dof = m / 3.0
    me = stats.t.ppf(1 - (1 - level) / 2, dof) * pse
    gamma = (1 + level ** (1.0 / m)) / 2
    sme = stats.t.ppf(gamma, dof) * pse
    with np.errstate(divide="ignore", invalid="ignore"):
        t = c / pse
    return LenthResult(c, float(pse), float(me), float(sme), t, np.abs(c) > me)


def half_normal_quantiles(m: int) -> np.ndarray:
    """Half-normal plot positions for m ordered |effects|: Phi^-1(0.5 + 0.5 (i - 0.5)/m)."""
    i = np.arange(1, m + 1)
    return stats.norm.ppf(0.5 + 0.5 * (i - 0.5) / m)
