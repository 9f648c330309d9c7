"""Uniaxial compression (UCS) of a bonded-particle rock cylinder between kinematic grips.

Spec sheet (``ucs.json`` is the machine-readable copy with units, defaults and ranges):

* Specimen: a cylinder of diameter ``diameter_m`` and height ``height_m``
  (axis z; ISRM asks for a height of 2-2.5 diameters), of fraction particles of
  mean radius ``sphere_radius_m`` with a uniform spread of +-``sphere_radius_spread``,
  densely packed by YADE's ``randomDensePack`` and cached per geometry and seed.
* Bonds: ``bond_model`` (bonds.py): ``jcfpm`` or ``moment``, made in the first
  step between every pair within ``interaction_range`` times the sum of radii,
  stress-free, strengths scaled per bond from ``bond_strength_distribution``;
  a broken bond leaves a Hertz-Mindlin contact (``poisson_ratio``, ``restitution``).
* Loading (specimen.py): the top and bottom particle layers are grips, the
  bottom one fixed, the top one driven down at ``loading_rate_m_s`` after a
  ramp; the test ends when the axial force falls below ``stop_force_fraction``
  of its peak, or at ``max_strain`` x height (``no_breakage``).
* Strains: axial, the grips' approach over the height between them; lateral,
  the mean radial displacement over the initial radius of the particles on the
  mantle (within 1.5 mean radii of it) in the middle third of the height,
  away from the grips' end restraint.

Responses: UCS = peak force / (pi D^2 / 4) (Pa); the specimen's Young's modulus
and Poisson's ratio (``specimen_``: not the contact parameters) from the linear part of the loading branch (axial stress between
``fit_window_low`` and ``fit_window_high`` of the peak): E = d sigma / d eps_a,
nu = d eps_l / d eps_a with shortening and lateral expansion counted positive; the bonds broken in tension and in shear; the failure
mode from the broken bonds' directions: ``axial_crack_share`` is the share of
broken bonds whose axis lies within 30 degrees of horizontal (cracks opening
across it run along the load: axial splitting) and ``failure_mode`` (a
diagnostic) says ``axial_splitting`` when more than half of them do, else
``shear_band``; the fragments at the end.  Series ``stress_strain`` and
``bond_breaks``.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))  # the yade launcher sets __file__ to itself
import scene_kit  # noqa: E402
from scene_kit import O, SceneFailure  # noqa: E402

import numpy as np  # noqa: E402
from yade import pack  # noqa: E402

import specimen  # noqa: E402

AXIAL_CRACK_DEG = 30.0  # a broken bond whose axis is within this of horizontal opened an axial crack


def lateral_strain(ids, r0):
    """Mean radial displacement of the mantle particles ``ids`` over their initial radii ``r0``."""
    r = np.array([math.hypot(O.bodies[i].state.pos[0], O.bodies[i].state.pos[1]) for i in ids])
    return float(np.mean((r - r0) / r0))


def axial_crack_share(pairs):
    """Share of the broken bonds (pairs of body ids) whose axis is within AXIAL_CRACK_DEG of horizontal."""
    if not pairs:
        return float("nan")
    d = np.array([np.array(O.bodies[b].state.pos) - np.array(O.bodies[a].state.pos) for a, b in pairs])
    tilt = np.degrees(np.arcsin(np.clip(np.abs(d[:, 2]) / np.linalg.norm(d, axis=1), 0.0, 1.0)))
    return float(np.mean(tilt <= AXIAL_CRACK_DEG))


def simulate(ctx):
    return specimen.specimen_series(ctx, lambda seed: test_cylinder(ctx, seed), "ucs_Pa")


def test_cylinder(ctx, seed):
    """One cylinder, packed and bonded with ``seed``, loaded to failure."""
    p = ctx.params
    radius, half_h = p["diameter_m"] / 2.0, p["height_m"] / 2.0
    shape = pack.inCylinder((0, 0, -half_h), (0, 0, half_h), radius)
    sp, cached = specimen.dense_packing(ctx, {"scene": "ucs", "diameter_m": p["diameter_m"],
                                              "height_m": p["height_m"]},
                                        shape, math.pi * radius ** 2 * p["height_m"], seed)
    cyl = specimen.Specimen(ctx, sp, -half_h, half_h, 4 * p["height_m"], seed)
    made = set(cyl.bonder.intact())
    mantle = [b.id for b in cyl.spheres if abs(b.state.pos[2]) < p["height_m"] / 6.0
              and math.hypot(b.state.pos[0], b.state.pos[1]) > radius - 1.5 * cyl.r_mean]
    if len(mantle) < 3:
        raise SceneFailure("bad_params", "too few particles on the mantle at mid-height: lower sphere_radius_m")
    r0 = np.array([math.hypot(O.bodies[i].state.pos[0], O.bodies[i].state.pos[1]) for i in mantle])
    z_top = float(np.mean([O.bodies[i].state.pos[2] for i in cyl.top]))
    z_bottom = float(np.mean([O.bodies[i].state.pos[2] for i in cyl.bottom]))
    gauge = z_top - z_bottom
    area = math.pi * radius ** 2
    disp_limit = p["max_strain"] * p["height_m"]
    rows, stop_reason = cyl.load(disp_limit, lambda: (lateral_strain(mantle, r0),))
    t, disp, force, eps_l = (np.array(c) for c in zip(*rows))
    eps_a, sigma = disp / gauge, force / area
    ctx.add_series("stress_strain", ["time_s", "axial_strain", "lateral_strain", "axial_stress_Pa"],
                   list(zip(t, eps_a, eps_l, sigma)))
    major, largest = cyl.fragments()  # checks the bonds first
    cyl.break_series()
    broken = sorted(made - set(cyl.bonder.intact()))
    i_peak = int(np.argmax(sigma))
    ucs = float(sigma[i_peak])
    lo, hi = p["fit_window_low"] * ucs, p["fit_window_high"] * ucs
    young = specimen.linear_slope(eps_a[: i_peak + 1], sigma[: i_peak + 1], lo, hi)
    window = (sigma[: i_peak + 1] >= lo) & (sigma[: i_peak + 1] <= hi)
    # compression shortens (eps_a > 0) and the mantle moves out (eps_l > 0): nu = d eps_l / d eps_a
    nu = (float(np.polyfit(eps_a[: i_peak + 1][window], eps_l[: i_peak + 1][window], 1)[0])
          if window.sum() >= 3 else float("nan"))
    share = axial_crack_share(broken)
    responses = {
        "ucs_Pa": ucs,
        "specimen_young_modulus_Pa": young,
        "specimen_poisson_ratio": nu,
        "peak_force_N": float(force[i_peak]),
        "axial_strain_at_peak": float(eps_a[i_peak]),
        **cyl.bond_responses(),
        "axial_crack_share": share,
        "major_fragments": major,
        "largest_fragment_fraction": largest,
        "simulated_time_s": O.time,
    }
    return cyl.outcome(stop_reason, responses, {"packing_cached": cached, "mantle_particles": len(mantle),
                                                "gauge_length_m": gauge,
                                                "failure_mode": "axial_splitting" if share > 0.5 else "shear_band"},
                       disp_limit)

if __name__ == "__main__":
    scene_kit.main(simulate)
