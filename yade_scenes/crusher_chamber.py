"""Cone crusher chamber geometry and mantle kinematics (numpy only; no YADE).

Profiles are the liners' surfaces of revolution as (r, z) points (m) in the crusher frame: z up
along the main shaft, the mantle's profile in the mantle's own frame at zero tilt.  The mantle
nutates: its axis passes through a pivot point on the main shaft at height ``pivot_z`` and leans
by the nutation angle gamma towards the azimuth omega t (the eccentric speed), so the close side
turns round the chamber once per eccentric revolution.  The throw is OSS - CSS at the discharge;
the close side setting is the smallest distance between the liners at the close side.  Also the
two signal measures the section scene reports (a dominant frequency, a fitted slope).
"""
import csv
import math
import os

import numpy as np
from scipy.optimize import brentq  # a bracketed root in about ten gap evaluations

from clump_templates import read_stl


class ChamberError(ValueError):
    """A chamber that cannot be built from the parameters: says why."""


class ProfileError(ChamberError):
    """A profile file that cannot be a liner: says which file, line and why."""


def read_profile(path):
    """(n, 2) array of (r, z) in m from a CSV with a header ``r_m,z_m`` (or ``r_mm,z_mm``).

    Lines starting with ``#`` are comments.  At least two points, radii >= 0, z strictly
    increasing or strictly decreasing along the file (a liner is a graph r(z)), all finite.
    """
    try:
        with open(path, newline="") as f:
            lines = [(k, line) for k, line in enumerate(f, 1) if line.strip() and not line.lstrip().startswith("#")]
    except OSError as exc:
        raise ProfileError("profile %s: cannot be read (%s)" % (path, exc.strerror or exc)) from None
    if not lines:
        raise ProfileError("profile %s: no header and no points" % path)
    header_line, header = lines[0][0], [c.strip() for c in next(csv.reader([lines[0][1]]))]
    scales = {("r_m", "z_m"): 1.0, ("r_mm", "z_mm"): 1e-3}
    if tuple(header[:2]) not in scales or len(header) != 2:
        raise ProfileError("profile %s line %d: the header must be 'r_m,z_m' or 'r_mm,z_mm'; got %r"
                           % (path, header_line, ",".join(header)))
    scale = scales[tuple(header)]
    points = []
    for k, line in lines[1:]:
        cells = [c.strip() for c in next(csv.reader([line]))]
        if len(cells) != 2:
            raise ProfileError("profile %s line %d: two values expected (r, z); got %d" % (path, k, len(cells)))
        try:
            r, z = float(cells[0]), float(cells[1])
        except ValueError:
            raise ProfileError("profile %s line %d: not numbers: %r" % (path, k, line.strip())) from None
        if not (math.isfinite(r) and math.isfinite(z)):
            raise ProfileError("profile %s line %d: values must be finite; got %r" % (path, k, line.strip()))
        if r < 0:
            raise ProfileError("profile %s line %d: a radius cannot be negative (%g)" % (path, k, r))
        points.append((r * scale, z * scale))
    if len(points) < 2:
        raise ProfileError("profile %s: at least two points are needed; got %d" % (path, len(points)))
    pts = np.array(points)
    dz = np.diff(pts[:, 1])
    if not (np.all(dz > 0) or np.all(dz < 0)):
        bad = int(np.flatnonzero(dz * np.sign(dz[0]) <= 0)[0]) if dz[0] != 0 else 0
        raise ProfileError("profile %s: z must increase (or decrease) strictly from point to point; it does not "
                           "after point %d (z = %g m)" % (path, bad + 1, pts[bad, 1]))
    return pts[np.argsort(pts[:, 1])]


def profile_from_stl(path, ring_tolerance=2e-4):
    """(n, 2) array of (r, z) in m of an STL liner: an open surface of revolution about the z axis, in m.

    An STL holds no unit and no axis, so dem-cal reads it in m about z: its vertices must lie on
    rings (one radius per height, within ``ring_tolerance`` m), and the profile is the rings' (r, z).
    """
    try:
        triangles = read_stl(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ProfileError("profile %s: not a readable STL (%s)" % (path, exc)) from None
    v = np.unique(np.round(triangles.reshape(-1, 3), 9), axis=0)
    if not np.all(np.isfinite(v)):
        raise ProfileError("profile %s: the STL has non-finite vertices" % path)
    r, z = np.hypot(v[:, 0], v[:, 1]), v[:, 2]
    if r.max() > 5.0:
        raise ProfileError("profile %s: radius up to %g, which as metres is no cone crusher; dem-cal reads an STL "
                           "in m (was it written in mm?)" % (path, r.max()))
    levels, ring = np.unique(np.round(z, 6), return_inverse=True)
    points = []
    for k, zk in enumerate(levels):
        rk = r[ring == k]
        if rk.max() - rk.min() > ring_tolerance:
            raise ProfileError("profile %s: not a surface of revolution about the z axis: at z = %g m the vertices' "
                               "radii run from %g to %g m (an open liner surface is expected, its vertices on rings)"
                               % (path, zk, rk.min(), rk.max()))
        points.append((float(rk.mean()), float(zk)))
    if len(points) < 2:
        raise ProfileError("profile %s: the STL's vertices lie at %d height(s); a liner needs two or more"
                           % (path, len(points)))
    return np.array(points)


def write_profile(path, points, comment):
    """Write (r, z) points (m) as a profile CSV with a ``#`` comment line."""
    with open(path, "w") as f:
        f.write("# %s\nr_m,z_m\n" % comment)
        for r, z in points:
            f.write("%.6f,%.6f\n" % (r, z))


def radius_at(profile, z):
    """r(z) of a profile by linear interpolation (nan outside its height)."""
    return np.interp(z, profile[:, 1], profile[:, 0], left=np.nan, right=np.nan)


def tilt(points_xyz, pivot_z, gamma, azimuth):
    """Rotate points (n x 3) about the horizontal axis through (0, 0, pivot_z) so that the part below the
    pivot moves towards ``azimuth`` by the angle ``gamma`` (the mantle leaning to its close side)."""
    e = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])  # towards the close side
    k = np.array([-e[1], e[0], 0.0])  # rotation axis, horizontal, normal to e
    p = np.asarray(points_xyz, float) - (0.0, 0.0, pivot_z)
    c, s = math.cos(-gamma), math.sin(-gamma)
    rotated = p * c + np.cross(k, p) * s + np.outer(p @ k, k) * (1 - c)  # Rodrigues
    return rotated + (0.0, 0.0, pivot_z)


def mantle_surface(profile, theta):
    """Points (n x 3) of the mantle's surface of revolution at zero tilt (profile points x azimuths ``theta``)."""
    r, z = profile[:, 0], profile[:, 1]
    return np.column_stack([np.outer(r, np.cos(theta)).ravel(), np.outer(r, np.sin(theta)).ravel(),
                            np.repeat(z, len(theta))])


def revolution_triangles(profile, theta):
    """Triangles (n x 3 x 3) of the surface of revolution of a profile over the azimuths ``theta``; the
    degenerate ones (on the axis) left out."""
    grid = mantle_surface(profile, theta).reshape(len(profile), len(theta), 3)
    a, b, c, d = grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]
    tris = np.stack([np.stack([a, b, c], -2), np.stack([a, c, d], -2)], 2).reshape(-1, 3, 3)
    area = np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    return tris[area > 1e-12]


def distance_to_polyline(points_rz, polyline):
    """Distance of (r, z) points to a polyline (m), point by point."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(((points_rz[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab ** 2).sum(-1)[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points_rz[:, None, :] - nearest, axis=-1).min(axis=1)


def gap_at(mantle, concave, pivot_z, gamma, close_azimuth, azimuth, window=0.004, z_range=None):
    """Smallest distance (m) between the tilted mantle and the concave in the vertical half-plane at ``azimuth``.

    The mantle's surface, tilted towards ``close_azimuth``, is sampled densely; its points within
    ``window`` rad of the half-plane are taken in (r, z) and their distances to the concave's
    profile measured.  ``z_range`` limits the heights looked at (the discharge, for the CSS).
    """
    refined = refine(mantle, 200)
    # a small tilt moves a point round the axis by less than 0.1 rad: sample the mantle near the half-plane
    theta = azimuth + np.linspace(-0.1, 0.1, 201)
    pts = tilt(mantle_surface(refined, theta), pivot_z, gamma, close_azimuth)
    az = np.arctan2(pts[:, 1], pts[:, 0])
    near = np.abs(np.angle(np.exp(1j * (az - azimuth)))) < window
    rz = np.column_stack([np.hypot(pts[near, 0], pts[near, 1]), pts[near, 2]])
    if z_range is not None:
        rz = rz[(rz[:, 1] >= z_range[0]) & (rz[:, 1] <= z_range[1])]
    if len(rz) == 0:
        raise ValueError("no mantle point near azimuth %.3f rad: the tilt %.3g rad is too large" % (azimuth, gamma))
    return float(distance_to_polyline(rz, refine(concave, 150)).min())


def refine(profile, n):
    """The profile resampled at n heights (linear), so distances see the straight pieces between points."""
    z = np.linspace(profile[0, 1], profile[-1, 1], n)
    return np.column_stack([np.interp(z, profile[:, 1], profile[:, 0]), z])


def nutation_for_throw(mantle, concave, pivot_z, throw_m):
    """The nutation angle (rad) whose open side minus close side setting equals ``throw_m``."""
    def excess(gamma):
        return gap_at(mantle, concave, pivot_z, gamma, 0.0, math.pi) - gap_at(mantle, concave, pivot_z, gamma, 0.0, 0.0) - throw_m

    if excess(0.05) < 0:
        raise ValueError("a throw of %g m needs a nutation above 0.05 rad: check the pivot height" % throw_m)
    return brentq(excess, 0.0, 0.05, xtol=1e-12)


def mantle_lift_for_css(mantle, concave, pivot_z, gamma, css_m, lift_range=(-0.05, 0.05)):
    """How far (m) to raise the mantle (hydroset) so that the close side setting is ``css_m``.

    Raising the mantle into a chamber that narrows downwards closes the gap; solved by bisection.
    """
    def css(lift):
        return gap_at(mantle + (0.0, lift), concave, pivot_z, gamma, 0.0, 0.0)

    lo, hi = lift_range
    if not (css(lo) >= css_m >= css(hi)):
        raise ValueError("no mantle height in %s m gives a CSS of %g m (%.4g to %.4g m reachable)"
                         % (lift_range, css_m, css(lo), css(hi)))
    return brentq(lambda lift: css(lift) - css_m, lo, hi, xtol=1e-12)


def dominant_frequency(t, y, f_lo=0.5, f_hi=200.0):
    """Frequency (Hz) of the largest peak of a detrended signal's periodogram (least-squares sines on a
    fine grid, so a record of a few periods still places the peak well)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if len(t) < 8 or np.ptp(t) <= 0:
        return float("nan")
    y = y - np.polyval(np.polyfit(t, y, 1), t)
    freqs = np.linspace(f_lo, min(f_hi, 0.5 / np.median(np.diff(t))), 4000)
    arg = 2 * math.pi * freqs[:, None] * t[None]
    power = (np.cos(arg) @ y) ** 2 + (np.sin(arg) @ y) ** 2
    return float(freqs[int(np.argmax(power))])


def slope(t, y):
    """Least-squares slope of y against t (nan with fewer than two distinct times)."""
    return float(np.polyfit(t, y, 1)[0]) if len(t) >= 2 and np.ptp(t) > 0 else float("nan")


def mass_percentile(sizes, masses, q):
    """Size (m) that the fraction q of the mass passes: pieces sorted by size, the cumulative mass interpolated
    (nan without pieces)."""
    sizes, masses = np.asarray(sizes, float), np.asarray(masses, float)
    if not len(sizes):
        return float("nan")
    order = np.argsort(sizes)
    return float(np.interp(q, np.cumsum(masses[order]) / masses.sum(), sizes[order]))


def load_profile(value, chambers_dir):
    """A shipped chamber profile's name (in ``chambers_dir``) or a path: CSV, or an STL liner in m."""
    path = value if os.path.isabs(value) else os.path.join(chambers_dir, value)
    return profile_from_stl(path) if path.lower().endswith(".stl") else read_profile(path)


class Kinematics:
    """The chamber's geometry and the mantle's motion: the nutation angle that gives the throw, the lift that
    gives the close side setting, the axis and the gaps at any azimuth (raises ChamberError)."""

    def __init__(self, p, chambers_dir):
        self.mantle0 = load_profile(p["mantle_profile"], chambers_dir)
        self.concave = load_profile(p["concave_profile"], chambers_dir)
        self.pivot = np.array([0.0, 0.0, p["pivot_height_m"]])
        self.omega = 2 * math.pi * p["eccentric_frequency_Hz"]
        try:
            self.gamma = nutation_for_throw(self.mantle0, self.concave, p["pivot_height_m"], p["throw_m"])
            self.lift = mantle_lift_for_css(self.mantle0, self.concave, p["pivot_height_m"], self.gamma, p["css_m"])
        except ValueError as exc:
            raise ChamberError("chamber: %s" % exc)
        self.mantle = self.mantle0 + (0.0, self.lift)
        top = self.mantle[-1]
        self.mantle_capped = np.vstack([self.mantle, (0.002, top[1] + 0.6 * top[0])])  # a ~30 degree cone cap
        self.phi = p["sector_angle_rad"]
        self.share = self.phi / (2 * math.pi)  # the sector's share of the machine
        self.start = p["mantle_start_s"]
        tip = tilt(np.array([self.pivot + (0.0, 0.0, 1.0)]), self.pivot[2], self.gamma, 0.0)[0] - self.pivot
        self.a0 = (float(tip[0]), float(tip[2]))  # the axis leaning away from a close side at azimuth 0

    def close_azimuth(self, t):
        return self.omega * max(0.0, t - self.start)

    def axis(self, psi):
        """The mantle's axis (unit, upwards) when its close side is at azimuth ``psi`` (the lean at 0, turned)."""
        return np.array([self.a0[0] * math.cos(psi), self.a0[0] * math.sin(psi), self.a0[1]])

    def gaps(self, psi, gamma=None):
        """(close side, open side) settings (m) of the mantle tilted towards ``psi`` (by ``gamma``, or as set)."""
        gamma = self.gamma if gamma is None else gamma
        z_range = (self.concave[0, 1], self.mantle[0, 1] + 0.002)
        return (gap_at(self.mantle, self.concave, self.pivot[2], gamma, psi, psi, z_range=z_range),
                gap_at(self.mantle, self.concave, self.pivot[2], gamma, psi, psi + math.pi, z_range=z_range))
