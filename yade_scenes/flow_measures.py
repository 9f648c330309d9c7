"""Bulk-flow estimators of the flow device (pure numpy; the scene and the tests share them).

- ``mass_flow_rate``: slope of discharged mass against time over the steady
  part, taken as the window between two fractions of the final discharged mass
  (default 20 % and 80 %: the start-up transient and the emptying tail are
  left out), by least squares.
- ``surface_profile``: the free surface of a bed as the top of the highest
  particle in each bin along the bed.
- ``repose_sigmoid``: the method's estimator; fit h(x) = h0 + A / (1 + exp(-(x - x0)/s))
  to the surface and take the slope at the inflection point, atan(|A| / (4 s)).
  h0 and A are linear once x0 and s are fixed, so the fit is a grid search over
  (x0, s) with linear least squares inside, then a finer grid: no starting guess,
  no optimiser that can wander off.
- ``repose_linear``: a plain straight-line fit over the part of the surface
  between 15 % and 85 % of its height range.
"""
import math

import numpy as np


def mass_flow_rate(times, masses, low=0.2, high=0.8):
    """(rate kg/s, window start s, window end s) of the steady part of a discharge curve."""
    t = np.asarray(times, float)
    m = np.asarray(masses, float)
    final = m[-1] if len(m) else 0.0
    if final <= 0:
        return float("nan"), float("nan"), float("nan")
    keep = (m >= low * final) & (m <= high * final)
    if keep.sum() < 3:
        return float("nan"), float("nan"), float("nan")
    slope = np.polyfit(t[keep], m[keep], 1)[0]
    return float(slope), float(t[keep][0]), float(t[keep][-1])


def surface_profile(x, top, x_min, x_max, bin_width):
    """Bin centres and free-surface height (highest particle top per bin); empty bins are dropped."""
    edges = np.arange(x_min, x_max + 1e-12, bin_width)
    centres, heights = [], []
    x = np.asarray(x, float)
    top = np.asarray(top, float)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (x >= lo) & (x < hi)
        if sel.any():
            centres.append(0.5 * (lo + hi))
            heights.append(top[sel].max())
    return np.asarray(centres), np.asarray(heights)


def _sigmoid_lsq(x, h, x0, s):
    g = 1.0 / (1.0 + np.exp(-np.clip((x - x0) / s, -60, 60)))
    design = np.column_stack([np.ones_like(x), g])
    coef, *_ = np.linalg.lstsq(design, h, rcond=None)
    resid = h - design @ coef
    return float(resid @ resid), coef


def repose_sigmoid(x, h):
    """(angle rad, parameters dict) of the sigmoid fit; the angle is the slope at the inflection point."""
    x = np.asarray(x, float)
    h = np.asarray(h, float)
    if len(x) < 5:
        return float("nan"), {}
    span = x.max() - x.min()
    dx = span / max(len(x) - 1, 1)
    best = (math.inf, None, None, None)
    x0_grid = np.linspace(x.min(), x.max(), 41)
    s_grid = np.geomspace(dx / 4, span, 40)
    for _ in range(3):  # coarse grid, then two refinements around the best point
        for x0 in x0_grid:
            for s in s_grid:
                sse, coef = _sigmoid_lsq(x, h, x0, s)
                if sse < best[0]:
                    best = (sse, x0, s, coef)
        _, x0b, sb, _ = best
        step = x0_grid[1] - x0_grid[0]
        x0_grid = np.linspace(x0b - step, x0b + step, 21)
        s_grid = np.geomspace(sb / 1.5, sb * 1.5, 21)
    sse, x0, s, (h0, amp) = best
    angle = math.atan(abs(amp) / (4.0 * s))
    r2 = 1.0 - sse / float(((h - h.mean()) ** 2).sum()) if len(h) > 1 and h.std() > 0 else float("nan")
    return angle, {"h0_m": float(h0), "amplitude_m": float(amp), "x0_m": float(x0), "width_m": float(s), "r2": r2}


def repose_linear(x, h, low=0.15, high=0.85):
    """Angle (rad) of a straight line fitted to the surface between two fractions of its height range."""
    x = np.asarray(x, float)
    h = np.asarray(h, float)
    if len(x) < 3:
        return float("nan")
    lo, hi = h.min() + low * np.ptp(h), h.min() + high * np.ptp(h)
    keep = (h >= lo) & (h <= hi)
    if keep.sum() < 3:
        return float("nan")
    return float(math.atan(abs(np.polyfit(x[keep], h[keep], 1)[0])))


class WallRebound:
    """How far rocks travel back from the wall after they first reach it: the stream's spread after the wall.

    A rock "reaches" the wall when its centre comes within ``band`` of it; from
    then on, for ``window`` seconds, its largest distance from the wall is kept.
    A rock that leaves the wall (and the floor, and the other rocks) with more
    of its speed travels further back, so the median over the first rocks to
    arrive (the stream's front, before a heap builds up at the wall) grows
    with restitution, which mass flow and repose angle hardly feel (the
    thesis's finding).  Two simpler measures were tried first and did not rank
    restitution in the dense stream: the ratio of outbound to inbound speed
    through a gate in front of the wall, and where the rocks first land.
    """

    def __init__(self, wall_x, band, window):
        self.wall_x = wall_x
        self.band = band
        self.window = window
        self.arrived = {}  # body -> (time of arrival, largest distance from the wall since)

    def update(self, ids, x, time=0.0):
        for i, xi in zip(ids, x):
            distance = self.wall_x - xi
            if i in self.arrived:
                t0, far = self.arrived[i]
                if time - t0 <= self.window and distance > far:
                    self.arrived[i] = (t0, distance)
            elif distance < self.band:
                self.arrived[i] = (time, distance)

    def median_distance(self, first=None):
        ordered = [d for _, d in sorted(self.arrived.values())]
        ordered = ordered[:first] if first else ordered
        return float(np.median(ordered)) if ordered else float("nan")
