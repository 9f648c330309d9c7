"""Brazilian tensile test of a bonded-particle rock disc.

Spec sheet (the declaration beside this file, ``brazilian.json``, is the
machine-readable copy with units, defaults and allowed ranges):

* Specimen: a disc of diameter ``diameter_m`` and thickness ``thickness_m``
  (axis along y), flattened at top and bottom over a loading arc of
  ``2 * flat_half_angle_rad`` (a flat disc does not roll; YADE_NOTES).  Fraction
  particles have mean radius ``particle_radius_m`` with a uniform spread of
  +-``radius_spread`` (relative), densely packed by YADE's ``randomDensePack``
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
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))  # the yade launcher sets __file__ to itself
import scene_kit  # noqa: E402
from scene_kit import O, SceneFailure  # noqa: E402

import numpy as np  # noqa: E402
from yade import pack, utils  # noqa: E402
from yade.wrapper import ForceResetter, FrictMat, InsertionSortCollider, InteractionLoop, NewtonIntegrator  # noqa: E402

import bonds  # noqa: E402
import meta_particles  # noqa: E402

CHUNK_STEPS = 50          # steps between force samples and controller updates
HEALTH_EVERY_CHUNKS = 6   # health check every 300 steps
FIRST_BREAKS = 0.1        # the share of the breaks, earliest first, that show where the failure started
MAJOR_FRAGMENT = 0.1      # a fragment of at least this share of the disc's mass

def packing_cell_spheres(disc_volume_m3, particle_radius_m):
    """Spheres in the periodic cell that is packed once and repeated over the disc.

    About as many as the disc holds, between 500 and 2000: the cost of the
    packing grows with the cell, its periodic artefacts shrink with it.
    """
    estimate = 0.62 * disc_volume_m3 / (4.0 / 3.0 * math.pi * particle_radius_m ** 3)
    return int(min(2000, max(500, estimate)))


def apparent_young_modulus(slope_n_per_m, thickness_m, poisson_ratio):
    """E from the slope dF/d(dD_h) of force against transverse diameter expansion.

    Plane-stress point-load solution of the disc (Hertz 1883; Timoshenko &
    Goodier, Theory of Elasticity, 1970, sect. 41) integrated along the
    horizontal diameter: dD_h = F (4 - pi + pi*nu) / (pi E t), hence
    E = slope (4 - pi + pi*nu) / (pi t).  The transverse expansion stays finite
    for point loads, so the small flats barely matter.
    """
    return slope_n_per_m * (4.0 - math.pi + math.pi * poisson_ratio) / (math.pi * thickness_m)


def _linear_slope(x, y, lo, hi):
    """Least-squares slope of y(x) over the points with lo <= y <= hi."""
    x = np.asarray(x)
    y = np.asarray(y)
    sel = np.isfinite(x) & np.isfinite(y) & (y >= lo) & (y <= hi)
    if sel.sum() < 3 or np.ptp(x[sel]) <= 0:
        return float("nan")
    return float(np.polyfit(x[sel], y[sel], 1)[0])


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


def disc_fragments(bonder, spheres):
    """(major fragments, largest fragment's mass share) of the disc, from its intact-bond graph."""
    index = {b.id: k for k, b in enumerate(spheres)}
    labels = meta_particles.components(len(spheres), [(index[a], index[b]) for a, b in bonder.intact()])
    masses = np.bincount(labels, weights=[b.state.mass for b in spheres])
    share = masses / masses.sum()
    return int(np.sum(share >= MAJOR_FRAGMENT)), float(share.max())


def build_disc(ctx):
    p = ctx.params
    radius = p["diameter_m"] / 2.0
    half_t = p["thickness_m"] / 2.0
    z_flat = radius * math.cos(p["flat_half_angle_rad"])
    key = {"scene": "brazilian", "diameter_m": p["diameter_m"], "thickness_m": p["thickness_m"],
           "flat_half_angle_rad": p["flat_half_angle_rad"], "particle_radius_m": p["particle_radius_m"],
           "radius_spread": p["radius_spread"], "seed": ctx.seed,
           "cell_spheres": packing_cell_spheres(math.pi * radius ** 2 * p["thickness_m"], p["particle_radius_m"])}

    def build():
        shape = pack.inCylinder((0, -half_t, 0), (0, half_t, 0), radius) & pack.inAlignedBox(
            (-radius, -half_t, -z_flat), (radius, half_t, z_flat))
        return pack.randomDensePack(shape, radius=p["particle_radius_m"], rRelFuzz=p["radius_spread"],
                                    spheresInCell=key["cell_spheres"], returnSpherePack=True, seed=ctx.seed + 1)

    with ctx.timer("packing_s"):
        sp, cached = scene_kit.cached_pack(key, build)
    contact = O.materials.append(FrictMat(young=p["young_modulus_Pa"], poisson=p["poisson_ratio"],
                                          frictionAngle=p["friction_angle_rad"], density=p["density_kg_m3"]))
    bonder = bonds.Bonder(p["bond_model"], contact, p["young_modulus_Pa"], p["stiffness_ratio"],
                          p["friction_angle_rad"], p["density_kg_m3"], p["bond_tensile_strength_Pa"],
                          p["bond_shear_strength_Pa"], p["interaction_range"], p["bond_radius_ratio"])
    sp.toSimulation(material=bonder.bonding_material())
    return radius, half_t, z_flat, cached, bonder


def simulate(ctx):
    p = ctx.params
    radius, half_t, z_flat, cached, bonder = build_disc(ctx)
    spheres = [b for b in O.bodies]
    if len(spheres) < 20:
        raise SceneFailure("bad_params", "only %d particles fit the disc: lower particle_radius_m" % len(spheres))
    r_mean = float(np.mean([b.shape.radius for b in spheres]))
    grip = p["grip_layers"] * 2.0 * r_mean
    top = [b.id for b in spheres if b.state.pos[2] > z_flat - grip]
    bottom = [b.id for b in spheres if b.state.pos[2] < -z_flat + grip]
    # particles at both ends of the horizontal diameter measure its expansion
    band = max(1.5 * r_mean, 0.2 * radius)
    left = [b.id for b in spheres if abs(b.state.pos[2]) < band and b.state.pos[0] < -radius + 2.5 * r_mean]
    right = [b.id for b in spheres if abs(b.state.pos[2]) < band and b.state.pos[0] > radius - 2.5 * r_mean]
    if not left or not right:
        raise SceneFailure("bad_params", "no particle at an end of the horizontal diameter: lower particle_radius_m")
    for i in top + bottom:
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = (0, 0, 0)
        O.bodies[i].state.angVel = (0, 0, 0)

    hertz, hertz_law = bonds.hertz_mindlin(p["restitution"])
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([bonder.aabb]),
        InteractionLoop([bonder.ig2], bonder.ip2s + [hertz], bonder.laws + [hertz_law]),
        bonder.engine(),
        NewtonIntegrator(damping=p["damping"]),
    ]
    O.dt = p["timestep_safety"] * utils.PWaveTimeStep()
    # bonding step: every pair within the interaction range becomes a bond
    n_bonds = len(bonder.bond([[b.id for b in spheres]], p["bond_strength_distribution"], p["bond_strength_cv"],
                              np.random.default_rng(ctx.seed)))
    if n_bonds == 0:
        raise SceneFailure("bad_params", "no bond formed: raise interaction_range")

    def platen_force():
        f_top = sum(O.forces.f(i)[2] for i in top)
        f_bottom = sum(O.forces.f(i)[2] for i in bottom)
        return 0.5 * (f_top - f_bottom)

    def mean_x(ids):
        return float(np.mean([O.bodies[i].state.pos[0] for i in ids])) if ids else float("nan")

    z_top0 = float(np.mean([O.bodies[i].state.pos[2] for i in top]))
    width0 = mean_x(right) - mean_x(left)
    disp_limit = p["max_strain"] * p["diameter_m"]
    margin = 4 * radius
    box_lo = (-margin, -margin, -margin)
    box_hi = (margin, margin, margin)
    max_speed = 1e3 * max(p["loading_rate_m_s"], 1e-6) + 10.0

    disp, force, expansion, time_s = [], [], [], []
    peak = 0.0
    stop_reason = None
    chunk = 0
    t_step0 = time.perf_counter()
    while stop_reason is None:
        v = p["loading_rate_m_s"] * min(1.0, O.iter / float(p["ramp_steps"]))
        for i in top:
            O.bodies[i].state.vel = (0, 0, -v)
        scene_kit.advance(CHUNK_STEPS)
        chunk += 1
        d = z_top0 - float(np.mean([O.bodies[i].state.pos[2] for i in top]))
        f = platen_force()
        if not math.isfinite(f):
            raise SceneFailure("exploded", "platen force is %r at step %d" % (f, O.iter))
        disp.append(d)
        force.append(f)
        expansion.append(mean_x(right) - mean_x(left) - width0)
        time_s.append(O.time)
        peak = max(peak, f)
        if chunk % HEALTH_EVERY_CHUNKS == 0:
            scene_kit.check_health(box_lo, box_hi, max_speed)
        if peak > 0 and f < p["stop_force_fraction"] * peak and d > 0 and force.index(peak) < len(force) - 1:
            stop_reason = "post_peak_drop"
        elif d >= disp_limit:
            stop_reason = "displacement_limit"
    ctx.timings["stepping_s"] = time.perf_counter() - t_step0
    ctx.timings["bond_check_s"] = bonder.check_s  # part of the stepping

    ctx.add_series("force_displacement",
                   ["time_s", "platen_displacement_m", "force_N", "transverse_expansion_m"],
                   list(zip(time_s, disp, force, expansion)))
    major, largest = disc_fragments(bonder, spheres)  # checks the bonds first
    broken = bonder.tension_breaks + bonder.shear_breaks
    ctx.add_series("bond_breaks", ["time_s", "x_m", "y_m", "z_m", "tension"],
                   [(t, x, y, z, float(mode == "tension")) for t, x, y, z, mode in bonder.events])
    i_peak = int(np.argmax(force))
    lo, hi = p["fit_window_low"] * peak, p["fit_window_high"] * peak
    k = _linear_slope(disp[: i_peak + 1], force[: i_peak + 1], lo, hi)
    k_exp = _linear_slope(expansion[: i_peak + 1], force[: i_peak + 1], lo, hi)
    responses = {
        "peak_force_N": peak,
        "tensile_strength_Pa": 2.0 * peak / (math.pi * p["diameter_m"] * p["thickness_m"]),
        "stiffness_N_m": k,
        "apparent_young_modulus_Pa": apparent_young_modulus(k_exp, p["thickness_m"], p["assumed_poisson_ratio"]),
        "broken_bond_fraction": broken / float(n_bonds),
        "tensile_bond_breaks": bonder.tension_breaks,
        "shear_bond_breaks": bonder.shear_breaks,
        **crack_checks(bonder.events, radius),
        "major_fragments": major,
        "largest_fragment_fraction": largest,
        "displacement_at_peak_m": disp[i_peak],
        "particle_count": len(spheres),
        "bond_count": n_bonds,
        "simulated_time_s": O.time,
    }
    diagnostics = {"stop_reason": stop_reason, "packing_cached": cached, "grip_particles": len(top) + len(bottom),
                   "mean_particle_radius_m": r_mean}
    if stop_reason == "displacement_limit":
        raise SceneFailure("no_breakage", "the force never fell below %.2f of its peak %.4g N before the "
                           "displacement limit %.4g m" % (p["stop_force_fraction"], peak, disp_limit), responses)
    return {"responses": responses, "diagnostics": diagnostics}


if __name__ == "__main__":
    scene_kit.main(simulate)
