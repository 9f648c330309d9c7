"""HPGR machine parts that need no YADE: the floating roll's law, roll geometry, pressure maps.

Kept apart from the scene so that tests check them without a simulation, and
so the scene reads as the machine.  Axes as in the scene: x across the gap
(fixed roll at x < 0, floating roll at x > 0), y along the roll axis, z up;
the neutral line (the line joining the roll centres) lies at z = 0.
"""
import math

import numpy as np


class FloatingRoll:
    """m x'' = -c x' - k (x - x0) - F0 + f(t), with stop bars at x >= 0.

    ``x`` is the floating roll's displacement from the stop bars (the gap is
    ``start_gap + x``), ``f`` the particle force pushing it open.  The step is
    semi-implicit Euler, the scheme of YADE's NewtonIntegrator: v += a dt,
    x += v dt.  At the stop bars the roll stops (the bars take the rest of the
    force) until the particle force pushes it off again.
    """

    def __init__(self, mass_kg, damping_N_s_m, stiffness_N_m, preload_N, rest_offset_m=0.0, stop_bars=True):
        if not (mass_kg > 0 and stiffness_N_m >= 0 and damping_N_s_m >= 0):
            raise ValueError("the floating roll needs m > 0, k >= 0, c >= 0")
        self.m, self.c, self.k, self.F0, self.x0 = mass_kg, damping_N_s_m, stiffness_N_m, preload_N, rest_offset_m
        self.stop_bars = stop_bars

    @property
    def natural_frequency_hz(self):
        return math.sqrt(self.k / self.m) / (2 * math.pi)

    @property
    def damping_ratio(self):
        return self.c / (2 * math.sqrt(self.k * self.m)) if self.k > 0 else float("inf")

    def hydraulic_force(self, x, v):
        """Force of the spring, dashpot and preload on the roll, pushing it shut (N, positive closes)."""
        return self.c * v + self.k * (x - self.x0) + self.F0

    def step(self, x, v, f, dt):
        """(new velocity, new position, on the stop bars) after one time step under particle force ``f``."""
        a = (f - self.hydraulic_force(x, v)) / self.m
        v_new = v + a * dt
        x_new = x + v_new * dt
        if self.stop_bars and x_new < 0.0:
            return -x / dt, 0.0, True
        return v_new, x_new, False

    def step_response(self, force_N, t):
        """Analytic x(t) of the free roll (no stop bars, x0 = 0, F0 = 0) under a force step at t = 0, at rest."""
        w0 = math.sqrt(self.k / self.m)
        z = self.damping_ratio
        x_inf = force_N / self.k
        t = np.asarray(t, float)
        if z < 1:
            wd = w0 * math.sqrt(1 - z * z)
            return x_inf * (1 - np.exp(-z * w0 * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t)))
        if z == 1:
            return x_inf * (1 - np.exp(-w0 * t) * (1 + w0 * t))
        r1, r2 = -w0 * (z - math.sqrt(z * z - 1)), -w0 * (z + math.sqrt(z * z - 1))
        return x_inf * (1 + (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r1 - r2))


class Machine:
    """Dimensions derived once from the parameters (m); the floating roll's law scaled to the modelled width
    (raises ValueError for a slice wider than the roll)."""

    def __init__(self, p):
        self.R = p["roll_diameter_m"] / 2
        self.b = p["roll_width_m"]
        self.u = p["roll_speed_m_s"]
        self.s0 = p["start_gap_m"]
        self.edges = p["edges"]
        self.w = p["slice_width_m"] if self.edges == "slice" else self.b
        if self.w > self.b:
            raise ValueError("slice_width_m %.4g is wider than the roll (%.4g m)" % (self.w, self.b))
        self.scale = self.w / self.b
        self.law = FloatingRoll(p["floating_roll_mass_kg"] * self.scale, p["damping_N_s_m"] * self.scale,
                                             p["spring_stiffness_N_m"] * self.scale, p["preload_force_N"] * self.scale,
                                             p["spring_rest_offset_m"], stop_bars=True)
        self.omega = self.u / self.R
        self.x_fixed = -(self.R + self.s0 / 2)
        self.x_float0 = self.R + self.s0 / 2
        self.flake_half_height = 0.5 * p["size_m"]  # the flake is sampled within half a rock size of the line

    def half_width(self, z, gap):
        return wedge_half_width(z, self.R, gap)


def roll_facet_vertices(radius_m, y0, y1, segments):
    """Quads (4 vertices, relative to the roll centre) of a cylinder about y between y0 and y1."""
    a = np.linspace(0.0, 2 * math.pi, segments + 1)
    # the polygon's mid-chord at the true radius on average: scale the vertices by the mean chord distance
    r = radius_m * (a[1] / 2) / math.sin(a[1] / 2)
    quads = []
    for a0, a1 in zip(a[:-1], a[1:]):
        p0 = (r * math.cos(a0), r * math.sin(a0))
        p1 = (r * math.cos(a1), r * math.sin(a1))
        quads.append([(p0[0], y0, p0[1]), (p1[0], y0, p1[1]), (p1[0], y1, p1[1]), (p0[0], y1, p0[1])])
    return quads


def wedge_half_width(z, radius_m, gap_m):
    """Half the distance between the roll surfaces at height z above the neutral line (m)."""
    z = np.minimum(np.abs(z), radius_m)
    return gap_m / 2 + radius_m - np.sqrt(radius_m ** 2 - z ** 2)


class PressureMap:
    """Normal and shear stress on a roll's surface, binned over angle x width and averaged over snapshots.

    The angle is measured from the neutral line, positive towards the feed;
    the normal stress is compressive positive; the shear stress is positive
    along the surface's motion (the bed drags the roll forward) and negative
    where the roll drives the bed.
    """

    def __init__(self, radius_m, width_m, angle_bin_rad, width_bins, angle_range_rad=(-math.pi / 2, math.pi / 2)):
        self.R, self.width = radius_m, width_m
        self.angles = np.arange(angle_range_rad[0], angle_range_rad[1] + 1e-12, angle_bin_rad)
        self.widths = np.linspace(0.0, width_m, width_bins + 1)
        shape = (len(self.angles) - 1, width_bins)
        self.normal = np.zeros(shape)
        self.shear = np.zeros(shape)
        self.snapshots = 0
        self.unmapped_N = 0.0
        self.force_sum = np.zeros(2)  # the contact forces themselves (x, z), for the integral check
        self.drive_torque_sum = 0.0  # -sum of r tau over the contacts: the torque that holds the roll's speed

    def add(self, centre_xz, side, points, forces, axial_y0=0.0):
        """One snapshot: contact points (n x 3, m) and forces on the roll (n x 3, N).

        ``side`` is +1 for the roll left of the gap (its surface at the nip
        faces +x and moves down), -1 for the right one.
        """
        self.snapshots += 1
        if len(points) == 0:
            return
        points, forces = np.asarray(points, float), np.asarray(forces, float)
        rx, rz = points[:, 0] - centre_xz[0], points[:, 2] - centre_xz[1]
        r = np.hypot(rx, rz)
        n = np.column_stack([rx / r, rz / r])  # outward normal in (x, z)
        t = np.column_stack([n[:, 1], -n[:, 0]]) * side  # direction of the surface motion (omega x r)
        fxz = forces[:, [0, 2]]
        self.force_sum += fxz.sum(axis=0)
        sigma = -(fxz * n).sum(axis=1)
        tau = (fxz * t).sum(axis=1)
        self.drive_torque_sum -= float((r * tau).sum())
        theta = np.arctan2(rz, side * rx)
        ia = np.digitize(theta, self.angles) - 1
        iw = np.clip(np.digitize(points[:, 1] - axial_y0, self.widths) - 1, 0, len(self.widths) - 2)
        ok = (ia >= 0) & (ia < len(self.angles) - 1)
        self.unmapped_N += float(np.abs(fxz[~ok]).sum())
        np.add.at(self.normal, (ia[ok], iw[ok]), sigma[ok])
        np.add.at(self.shear, (ia[ok], iw[ok]), tau[ok])

    def segment_area(self):
        return self.R * np.diff(self.angles)[:, None] * np.diff(self.widths)[None, :]

    def stresses(self):
        """(normal, shear) mean stresses per segment (Pa)."""
        k = max(self.snapshots, 1)
        area = self.segment_area()
        return self.normal / area / k, self.shear / area / k

    def total_force_xz(self, side):
        """Mean force (x, z) on the roll rebuilt from the binned stresses x segment areas (N).

        Uses each segment's mid-angle normal and tangent: compared with
        ``force_sum / snapshots`` (the contacts themselves) it checks the map.
        """
        normal, shear = self.stresses()
        mid = 0.5 * (self.angles[:-1] + self.angles[1:])
        area = self.segment_area()
        nx, nz = side * np.cos(mid), np.sin(mid)  # outward normal at the segment's mid-angle
        tx, tz = side * nz, -side * nx
        fn = (normal * area).sum(axis=1)
        fs = (shear * area).sum(axis=1)
        return np.array([(-fn * nx + fs * tx).sum(), (-fn * nz + fs * tz).sum()])

    def drive_torque(self):
        """Mean drive torque at the snapshots (N m): ``contacts`` (sum of -r tau), and rebuilt from the binned
        shear stresses, -R tau A per segment, summed where the roll drives the bed (tau < 0, ``driving``) and
        where the bed drives the roll (tau > 0, ``given_back``, negative). A normal stress has no arm about
        the axis: the torque is the net of the two shear zones either side of the neutral angle."""
        _, shear = self.stresses()
        parts = -self.R * shear * self.segment_area()
        return {"contacts": self.drive_torque_sum / max(self.snapshots, 1),
                "rebuilt_from_map": float(parts.sum()), "driving": float(parts[parts > 0].sum()),
                "given_back": float(parts[parts < 0].sum())}

    def angle_profile(self):
        """(mid-angles, width-mean normal stress, width-mean shear stress)."""
        normal, shear = self.stresses()
        mid = 0.5 * (self.angles[:-1] + self.angles[1:])
        return mid, normal.mean(axis=1), shear.mean(axis=1)

    def width_profile(self):
        """(mid-widths, normal stress averaged over the loaded angles (Pa)): the edge effect across the width."""
        normal, _ = self.stresses()
        loaded = normal.sum(axis=1) > 0
        mid = 0.5 * (self.widths[:-1] + self.widths[1:])
        if not loaded.any():
            return mid, np.zeros(len(mid))
        return mid, normal[loaded].mean(axis=0)


def peak_angle(angles, normal):
    """Angle of the largest width-mean normal stress (rad)."""
    return float(angles[int(np.argmax(normal))]) if np.any(normal > 0) else float("nan")


def shear_reversal_angle(angles, normal, shear):
    """Angle where the shear stress changes sign nearest the pressure peak, by linear interpolation (rad).

    Searched over the loaded segments only (normal stress above 5 % of its peak).
    """
    if not np.any(normal > 0):
        return float("nan")
    loaded = np.flatnonzero(normal > 0.05 * normal.max())
    a, s = angles[loaded], shear[loaded]
    peak = angles[int(np.argmax(normal))]
    best = float("nan")
    for i in range(len(a) - 1):
        if s[i] == 0 or s[i] * s[i + 1] < 0 and loaded[i + 1] == loaded[i] + 1:
            x = a[i] - s[i] * (a[i + 1] - a[i]) / (s[i + 1] - s[i]) if s[i] != s[i + 1] else a[i]
            if not math.isfinite(best) or abs(x - peak) < abs(best - peak):
                best = float(x)
    return best


def plug_flow_mass_flow(flake_density_kg_m3, gap_m, width_m, speed_m_s):
    """Plug-flow throughput (1 - eps) rho_s s b R omega = rho_flake s b u (kg/s)."""
    return flake_density_kg_m3 * gap_m * width_m * speed_m_s


def torres_casali(diameter_m, length_m, pressure_Pa, feed_density_kg_m3, gap_m, speed_m_s, flake_density_kg_m3):
    """Torres & Casali (2009) HPGR model in SI: nip angle, throughput, force, power, specific energy.

    Eq. 6 (inter-particle compression angle from the gap and the feed and
    flake densities), 7 (plug flow), 8 (F = RP D L / 2, RP the operating
    pressure on the projected area), 10 (P = 2 F sin(a/2) U), 11, 12 (critical
    size) and 15 (height of the compression zone).
    """
    D, s0, rho_a, delta = diameter_m, gap_m, feed_density_kg_m3, flake_density_kg_m3
    cos_a = ((s0 + D) + math.sqrt((s0 + D) ** 2 - 4 * s0 * delta * D / rho_a)) / (2 * D)
    a = math.acos(cos_a)
    mass_flow = plug_flow_mass_flow(delta, s0, length_m, speed_m_s)
    force = pressure_Pa * D * length_m / 2
    power = 2 * force * math.sin(a / 2) * speed_m_s
    return {"nip_angle_rad": a, "mass_flow_kg_s": mass_flow, "force_N": force, "power_W": power,
            "specific_energy_J_kg": power / mass_flow, "critical_size_m": s0 + D * (1 - cos_a),
            "compression_height_m": D / 2 * math.sin(a)}
