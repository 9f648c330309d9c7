"""Coded <-> natural units: -1 is a factor's low bound, +1 its high bound.

A log-scaled factor is linear in log10 between its bounds, so a CCD centre
point of a strength spanning 1-100 MPa sits at 10 MPa, not 50.5 MPa.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class FactorSpace:
    """Names, bounds (natural units) and log flags of the factors, in column order."""

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    log: tuple[bool, ...]

    @classmethod
    def from_lists(cls, names: Sequence[str], low: Sequence[float], high: Sequence[float],
                   log: Sequence[bool] | None = None) -> "FactorSpace":
        log = log if log is not None else [False] * len(names)
        lo, hi = np.asarray(low, float), np.asarray(high, float)
        if not (len(names) == len(lo) == len(hi) == len(log)):
            raise ValueError("names, low, high and log must have one entry per factor.")
        if np.any(~(hi > lo)):
            raise ValueError(f"Every high bound must exceed its low bound. Got low={lo.tolist()}, high={hi.tolist()}.")
        if np.any(np.asarray(log) & (lo <= 0)):
            raise ValueError("A log-scaled factor needs a low bound > 0.")
        return cls(tuple(names), tuple(lo.tolist()), tuple(hi.tolist()), tuple(bool(x) for x in log))

    def _transformed_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lo, hi, lg = np.asarray(self.low), np.asarray(self.high), np.asarray(self.log)
        tlo = np.where(lg, np.log10(np.where(lg, lo, 1.0)), lo)
        thi = np.where(lg, np.log10(np.where(lg, hi, 1.0)), hi)
        return tlo, thi, lg


def to_natural(space: FactorSpace, coded: np.ndarray) -> np.ndarray:
    """Map coded values (rows of runs) to natural units."""
    tlo, thi, lg = space._transformed_bounds()
    t = (tlo + thi) / 2.0 + np.asarray(coded, float) * (thi - tlo) / 2.0
    t[..., lg] = 10.0 ** t[..., lg]
    return t


def to_coded(space: FactorSpace, natural: np.ndarray) -> np.ndarray:
    """Map natural values to coded units (inverse of :func:`to_natural`)."""
    tlo, thi, lg = space._transformed_bounds()
    x = np.asarray(natural, float)
    t = np.where(lg, np.log10(np.where(lg, x, 1.0)), x)
    return (t - (tlo + thi) / 2.0) / ((thi - tlo) / 2.0)
