"""Brazilian tensile test of a bonded-particle rock disc.

Spec sheet (the declaration beside this file, ``brazilian.json``, is the
machine-readable copy with units, defaults and allowed ranges):

* Specimen: a disc of diameter ``diameter_m`` and thickness ``thickness_m``
  (axis along y), flattened at top and bottom over a loading arc of
  ``2 * flat_half_angle_rad`` (a flat disc does not roll; docs/yade_notes.md).  Fraction
  particles have mean radius ``sphere_radius_m`` with a uniform spread of
  +-``sphere_radius_spread`` (relative), densely packed by YADE's ``randomDensePack``
  and cached per geometry and seed.
* Bonds: ``bond_model`` (bonds.py): ``jcfpm`` (no moments) or ``moment`` (a
  parallel-bond-style bond of radius ``bond_radius_ratio`` x min(R1, R2)
  carrying bending and twisting moments); stress-free at creation, strengths
  are stresses on the bond section.  Every pair closer than
  ``interaction_range`` times the sum of radii is bonded in the first step;
  then the range drops to 1 and no new bond forms.  Each bond's strengths are
  scaled by one factor from ``bond_strength_distribution`` (mean 1,
  coefficient of variation ``bond_strength_cv``).  A broken bond leaves a
  Hertz-Mindlin contact (``poisson_ratio``, ``restitution``).
* Loading: the top and bottom particle layers (``grip_layers`` mean diameters)
  are grips moved kinematically: the bottom one is fixed, the top one moves
  down at ``loading_rate_m_s`` after a linear ramp over ``ramp_steps`` steps.
* End: the force falls below ``stop_force_fraction`` of the peak (the disc
  failed; ``stop_reason = post_peak_drop``) or the platen displacement reaches
  ``max_strain * diameter_m`` (``displacement_limit``; recorded as the failure
  class ``no_breakage``).

Responses: peak force F (N); tensile strength 2F/(pi D t) (Pa); stiffness k
(N/m), the slope of force against platen displacement between
``fit_window_low`` and ``fit_window_high`` of the peak on the loading branch;
apparent Young's modulus from the transverse diameter expansion (see
``apparent_young_modulus``); broken-bond fraction; particle and bond counts;
simulated and wall time.  Crack checks (a valid test splits the disc along
the loaded diameter, from its centre): the share of broken bonds within
|x| < D/6 of the loaded diameter, the same for the first 10 % of the breaks
and their median distance from the centre over R, and the fragments the disc
ends in (connected by intact bonds; major: >= 10 % of its mass).  Series
``force_displacement`` and ``bond_breaks`` (time and place of every break).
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

FIRST_BREAKS = 0.1        # the share of the breaks, earliest first, that show where the failure started


def apparent_young_modulus(slope_n_per_m, thickness_m, poisson_ratio):
    """E from the slope dF/d(dD_h) of force against transverse diameter expansion.

    Plane-stress point-load solution of the disc (Hertz 1883; Timoshenko &
    Goodier, Theory of Elasticity, 1970, sect. 41) integrated along the
    horizontal diameter: dD_h = F (4 - pi + pi*nu) / (pi E t), hence
    E = slope (4 - pi + pi*nu) / (pi t).  The transverse expansion stays finite
    for point loads, so the small flats barely matter.
    """
    return slope_n_per_m * (4.0 - math.pi + math.pi * poisson_ratio) / (math.pi * thickness_m)


def crack_checks(events, radius):
    """Where the bonds broke (x: across the loaded diameter, z: along it) and where the failure started."""
    if not events:
        return {"crack_band_share": float("nan"), "first_breaks_band_share": float("nan"),
                "first_breaks_centre_distance_ratio": float("nan")}
    x = np.array([e[1] for e in events])
    z = np.array([e[3] for e in events])
    band = np.abs(x) < radius / 3.0  # |x| < D/6
    first = slice(0, max(1, int(round(FIRST_BREAKS * len(events)))))
    return {"crack_band_share": float(band.mean()), "first_breaks_band_share": float(band[first].mean()),
            "first_breaks_centre_distance_ratio": float(np.median(np.hypot(x[first], z[first])) / radius)}


def simulate(ctx):
    return specimen.specimen_series(ctx, lambda seed: test_disc(ctx, seed), "tensile_strength_Pa")


def test_disc(ctx, seed):
    """One disc, packed and bonded with ``seed``, loaded to failure."""
    p = ctx.params
    radius = p["diameter_m"] / 2.0
    half_t = p["thickness_m"] / 2.0
    z_flat = radius * math.cos(p["flat_half_angle_rad"])
    shape = pack.inCylinder((0, -half_t, 0), (0, half_t, 0), radius) & pack.inAlignedBox(
        (-radius, -half_t, -z_flat), (radius, half_t, z_flat))
    sp, cached = specimen.dense_packing(ctx, {"scene": "brazilian", "diameter_m": p["diameter_m"],
                                              "thickness_m": p["thickness_m"],
                                              "flat_half_angle_rad": p["flat_half_angle_rad"]},
                                        shape, math.pi * radius ** 2 * p["thickness_m"], seed)
    disc = specimen.Specimen(ctx, sp, -z_flat, z_flat, 4 * radius, seed)
    r_mean = disc.r_mean
    # particles at both ends of the horizontal diameter measure its expansion
    band = max(1.5 * r_mean, 0.2 * radius)
    left = [b.id for b in disc.spheres if abs(b.state.pos[2]) < band and b.state.pos[0] < -radius + 2.5 * r_mean]
    right = [b.id for b in disc.spheres if abs(b.state.pos[2]) < band and b.state.pos[0] > radius - 2.5 * r_mean]
    if not left or not right:
        raise SceneFailure("bad_params", "no particle at an end of the horizontal diameter: lower sphere_radius_m")

    def width():
        return float(np.mean([O.bodies[i].state.pos[0] for i in right]) - np.mean([O.bodies[i].state.pos[0]
                                                                                   for i in left]))

    width0 = width()
    disp_limit = p["max_strain"] * p["diameter_m"]
    rows, stop_reason = disc.load(disp_limit, lambda: (width() - width0,))
    ctx.add_series("force_displacement", ["time_s", "platen_displacement_m", "force_N", "transverse_expansion_m"],
                   rows)
    major, largest = disc.fragments()  # checks the bonds first
    disc.break_series()
    _, disp, force, expansion = (np.array(c) for c in zip(*rows))
    i_peak = int(np.argmax(force))
    peak = float(force[i_peak])
    lo, hi = p["fit_window_low"] * peak, p["fit_window_high"] * peak
    k = specimen.linear_slope(disp[: i_peak + 1], force[: i_peak + 1], lo, hi)
    k_exp = specimen.linear_slope(expansion[: i_peak + 1], force[: i_peak + 1], lo, hi)
    responses = {
        "peak_force_N": peak,
        "tensile_strength_Pa": 2.0 * peak / (math.pi * p["diameter_m"] * p["thickness_m"]),
        "stiffness_N_m": k,
        "apparent_young_modulus_Pa": apparent_young_modulus(k_exp, p["thickness_m"], p["assumed_poisson_ratio"]),
        **disc.bond_responses(),
        **crack_checks(disc.bonder.events, radius),
        "major_fragments": major,
        "largest_fragment_fraction": largest,
        "displacement_at_peak_m": float(disp[i_peak]),
        "simulated_time_s": O.time,
    }
    return disc.outcome(stop_reason, responses, {"packing_cached": cached}, disp_limit)

if __name__ == "__main__":
    scene_kit.main(simulate)
