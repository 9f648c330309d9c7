"""Published correlations the scenes are checked against (SI units).

- Beverloo: the discharge rate of a hopper, W = C rho_b sqrt(g) (D0 - k d)^2.5 for a
  circular orifice of diameter D0; for a slot of width W0 across a depth L (the flow
  device's outlet) the same argument gives W = C rho_b sqrt(g) L (W0 - k d)^1.5.
  ``beverloo_fit`` fits C and k from a sweep of outlet sizes by least squares.
- Hiramatsu & Oka (1966): the tensile strength of an irregular particle of size d crushed
  between platens by a force F, 2.8 F / (pi d^2) (``point_load_strength``).
- Zhou, Xu, Yu & Zulli (2002): repose angle of coarse spheres with rolling friction,
  phi = 68.61 mu_s,pp^0.27 mu_s,pw^0.22 mu_r,pp^0.06 mu_r,pw^0.12 d^-0.2 (degrees; d and
  the rolling friction lengths in mm).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit

G = 9.81


@dataclass(frozen=True)
class BeverlooFit:
    C: float
    k: float
    C_se: float
    k_se: float
    exponent: float
    rmse_kg_s: float

    def predict(self, outlet_m: np.ndarray, bulk_density_kg_m3: float, particle_m: float,
                depth_m: float | None = None) -> np.ndarray:
        return beverloo_rate(np.asarray(outlet_m, float), self.C, self.k, bulk_density_kg_m3, particle_m,
                             depth_m, self.exponent)


def beverloo_rate(outlet_m, C, k, bulk_density_kg_m3, particle_m, depth_m=None, exponent=None):
    """Beverloo mass flow rate (kg/s); a slot when ``depth_m`` is given, else a circular orifice."""
    exponent = exponent or (1.5 if depth_m else 2.5)
    free = np.clip(np.asarray(outlet_m, float) - k * particle_m, 0.0, None)
    return C * bulk_density_kg_m3 * math.sqrt(G) * (depth_m or 1.0) * free ** exponent


def beverloo_fit(outlet_m, rate_kg_s, bulk_density_kg_m3: float, particle_m: float,
                 depth_m: float | None = None) -> BeverlooFit:
    """Least-squares C and k (with standard errors) from rates measured at three or more outlet sizes."""
    x = np.asarray(outlet_m, float)
    y = np.asarray(rate_kg_s, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if len(np.unique(x)) < 3:
        raise ValueError(f"a Beverloo fit needs rates at three or more outlet sizes, got {len(np.unique(x))}")
    exponent = 1.5 if depth_m else 2.5

    def model(w, C, k):
        return beverloo_rate(w, C, k, bulk_density_kg_m3, particle_m, depth_m, exponent)

    (C, k), cov = curve_fit(model, x, y, p0=(0.6, 1.5), bounds=([0.0, -5.0], [10.0, x.min() / particle_m]))
    se = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else (math.nan, math.nan)
    rmse = float(np.sqrt(np.mean((model(x, C, k) - y) ** 2)))
    return BeverlooFit(float(C), float(k), float(se[0]), float(se[1]), exponent, rmse)


def zhou_repose_angle(mu_s_pp: float, mu_s_pw: float, mu_r_pp_m: float, mu_r_pw_m: float, d_m: float) -> float:
    """Zhou et al. (2002) repose angle (rad) of spheres; rolling friction as lengths (m)."""
    mm = 1e3
    deg = 68.61 * mu_s_pp ** 0.27 * mu_s_pw ** 0.22 * (mu_r_pp_m * mm) ** 0.06 * (mu_r_pw_m * mm) ** 0.12 \
        * (d_m * mm) ** -0.2
    return math.radians(deg)


def point_load_strength(force_n, size_m):
    """Hiramatsu & Oka (1966) strength 2.8 F / (pi d^2) of a particle of size d crushed by force F."""
    return 2.8 * np.asarray(force_n, float) / (np.pi * np.asarray(size_m, float) ** 2)
