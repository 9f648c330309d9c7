"""Single-particle compression: bonded rocks crushed one by one between flat platens.

Spec sheet (``single_particle.json`` is the machine-readable copy):

* Rocks: ``rocks`` meta-particles per run (meta_particles), tested one after
  the other in fresh scenes.  Each is a generated irregular rock
  (``generated_shapes`` = 1: clump_templates.random_rock with its own seed and
  random aspect ratios, so a run samples a population of shapes) or the STL
  ``shape_stl`` (= 0), in a random orientation (seeded by the run's seed and
  ``orientation_seed``), then laid on its most stable face (the face of its
  convex hull nearest its centre of mass), as a rock laid on a press platen
  settles; the random orientation leaves its spin about the vertical.  On a
  marginal face a rock stands on end and tips over under the top platen
  (docs/scenes/single_particle.md).  It is scaled so that its sieve size
  (meta_particles.sieve_size) is ``size_m``, with mass ``density_kg_m3`` times
  its volume, shared by the fraction spheres.
* Bonds: ``bond_model`` (the moment bond or JCFpm, bonds.py), inside the rock only; strengths ``bond_tensile_strength_Pa``
  and ``bond_shear_ratio`` times it (stresses on pi min(R1,R2)^2), scaled per bond
  by a factor of mean 1 and coefficient of variation ``bond_strength_cv`` from
  the ``bond_strength_distribution`` (equal, weibull, normal).
* Loading: the bottom platen is fixed, the top one comes down at
  ``approach_rate_m_s`` until the force first reaches ``seating_force_N``
  (the rock tilts onto both platens at almost no force), then at
  ``loading_rate_m_s``; speeds ramp up over ``ramp_steps``.  No gravity (a
  rock's weight is < 1e-4 of its break force).
* First breakage: the first significant load drop, i.e. the force falls below
  (1 - ``break_drop_fraction``) of its running maximum once at least
  ``break_min_bond_fraction`` of the rock's bonds have broken (a drop with
  fewer is the rock re-seating, or a single asperity at a platen crushing,
  which broke 5 of 878 bonds at 62 N in a rock that then carried 2.5 kN).
  The break force is that running maximum.
* End of a rock: ``post_break_strain`` x height more displacement after the
  first breakage, or the force below ``residual_force_fraction`` of the peak,
  or the displacement limit ``max_strain`` x height (the rock did not break).

Responses are statistics over the rocks that broke: median and log-standard
deviation of the break force, strength 2.8 F/(pi d^2) with d = ``size_m``
(Hiramatsu & Oka 1966, the same formula as for the lab data), peak force,
energy to first breakage, fragments (components of the intact-bond graph
holding at least ``fragment_min_spheres`` spheres), largest fragment, product
size by sieve, broken-bond fraction.  Series: force against displacement per
rock, one row per rock, every fragment (rock, spheres, mass, equivalent
diameter, sieve size) and the pooled fragment size distribution.
"""
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))  # the yade launcher sets __file__ to itself
import scene_kit  # noqa: E402
from scene_kit import O, SceneFailure  # noqa: E402

import numpy as np  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import (  # noqa: E402
    Bo1_Wall_Aabb, ForceResetter, FrictMat, Ig2_Wall_Sphere_ScGeom, InsertionSortCollider, InteractionLoop,
    NewtonIntegrator,
)

import bonds  # noqa: E402
import clump_templates  # noqa: E402
import meta_particles  # noqa: E402

CHUNK_STEPS = 50
HEALTH_EVERY_CHUNKS = 6
FRAGMENTS_EVERY_CHUNKS = 4  # the fragments are counted every 200 steps once bonds break
SPLIT_MAX_BROKEN = 0.2  # a rock "splits" when two major fragments appear before this share of its bonds broke
SIEVES_RELATIVE = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2)  # x size_m


def rock_surface(p, seed, rng):
    """Triangles (m) of one rock: shaped, randomly oriented, resting on z = 0, sieve size ``size_m``."""
    if p["generated_shapes"]:
        tri = clump_templates.random_rock(seed, aspect=(1.0, rng.uniform(0.6, 0.95), rng.uniform(0.45, 0.8)))
    else:
        tri = clump_templates.read_stl(p["shape_stl"])
    tri = tri - tri.reshape(-1, 3).mean(axis=0)
    tri = tri @ clump_templates.random_rotation(rng).T
    tri = tri @ clump_templates.resting_rotation(tri).T
    verts = tri.reshape(-1, 3)
    dims = meta_particles.principal_dimensions(verts, np.zeros(len(verts)))
    tri = tri * (p["size_m"] / meta_particles.sieve_size(dims))
    return tri - np.array([0.0, 0.0, tri[:, :, 2].min()])


def build_rock(ctx, cell, k, rng):
    """Fill rock k, put it between the platens and bond it; returns what the loading loop needs."""
    p = ctx.params
    O.reset()
    tri = rock_surface(p, ctx.seed * 1000 + int(p["orientation_seed"]) * 100 + k, rng)
    verts = tri.reshape(-1, 3)
    centres, radii = meta_particles.fill(meta_particles.stl_depth(tri, seed=k), verts.min(axis=0),
                                         verts.max(axis=0), cell, rng, p["surface_protrusion"])
    if len(radii) < 8:
        raise SceneFailure("bad_params", "only %d fraction spheres fit a %.3g m rock: lower sphere_radius_m"
                           % (len(radii), p["size_m"]))
    volume = clump_templates.mesh_volume(tri)
    centres[:, 2] -= (centres[:, 2] - radii).min()  # resting on the bottom platen
    height = float((centres[:, 2] + radii).max())

    contact = O.materials.append(FrictMat(young=p["young_modulus_Pa"], poisson=p["poisson_ratio"],
                                          frictionAngle=math.atan(p["friction_coefficient"]), density=p["density_kg_m3"]))
    platen = O.materials.append(scene_kit.machine_material(p["young_modulus_Pa"], p["poisson_ratio"],
                                                           p["platen_friction_coefficient"]))
    bonder = bonds.Bonder(p["bond_model"], contact, p["young_modulus_Pa"], p["stiffness_ratio"],
                          math.atan(p["friction_coefficient"]), p["density_kg_m3"], p["bond_tensile_strength_Pa"],
                          p["bond_shear_ratio"] * p["bond_tensile_strength_Pa"], p["interaction_range"],
                          p["bond_radius_ratio"])
    hertz, hertz_law = bonds.hertz_mindlin(p["restitution"])
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([bonder.aabb, Bo1_Wall_Aabb()]),
        InteractionLoop([bonder.ig2, Ig2_Wall_Sphere_ScGeom()], bonder.ip2s + [hertz], bonder.laws + [hertz_law]),
        bonder.engine(),
        NewtonIntegrator(damping=p["damping"], gravity=(0, 0, 0)),
    ]
    bottom = O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=platen))
    top = O.bodies.append(utils.wall(height, axis=2, sense=-1, material=platen))
    mass = p["density_kg_m3"] * volume
    ids = meta_particles.add_spheres(centres, radii, bonder.bonding_material(), mass)
    rho_eff = mass / float(np.sum(4.0 / 3.0 * math.pi * radii ** 3))
    O.dt = p["timestep_safety"] * float(radii.min()) * math.sqrt(rho_eff / p["young_modulus_Pa"])
    # the grains' own generator (the rocks that follow are those of a run without grains as long as the
    # bond strengths, which draw one number a bond, are equal)
    grains = bonds.clump_grains([O.bodies[i] for i in ids], int(p["grain_spheres"]),
                                np.random.default_rng([ctx.seed, k, 1]))
    made = bonder.bond([ids], p["bond_strength_distribution"], p["bond_strength_cv"], rng)
    if not made:
        raise SceneFailure("bad_params", "no bond formed inside the rock: raise interaction_range")
    return {"ids": ids, "top": top, "bottom": bottom, "bonder": bonder, "bonds": len(made), "height": height,
            "wave_speed_m_s": math.sqrt(p["young_modulus_Pa"] / rho_eff),
            "sphere_masses": np.array([O.bodies[i].state.mass for i in ids]), "ejected": 0, "grains": grains,
            "mass": mass, "volume": volume, "packing_density": meta_particles.solid_fraction(radii, volume)}


def major_fragments(p, rock):
    """Pieces (connected by intact bonds) holding at least ``major_fragment_fraction`` of the rock's mass."""
    ids = rock["ids"]
    index = {b: i for i, b in enumerate(ids)}
    pairs = rock["bonder"].intact(ids) + bonds.grain_edges(rock["grains"])
    labels = meta_particles.components(len(ids), [(index[a], index[b]) for a, b in pairs])
    masses = np.bincount(labels, weights=rock["sphere_masses"])
    return int(np.sum(masses >= p["major_fragment_fraction"] * rock["mass"]))


def eject(rock, reach):
    """Freeze the spheres thrown beyond ``reach`` (m) of the platens' axis or gap: out of the test, kept as pieces.

    A split rock throws pieces at several m/s; frozen where they left, they
    count in the fragments and never leave the domain.  A sphere of a grain
    freezes its grain.  Returns the largest speed (m/s) of the spheres frozen now.
    """
    fastest = 0.0
    for i in rock["ids"]:
        sphere = O.bodies[i]
        pos, body = sphere.state.pos, (O.bodies[sphere.clumpId] if sphere.isClumpMember else sphere)
        st = body.state
        if st.blockedDOFs != "xyzXYZ" and (max(abs(pos[0]), abs(pos[1])) > reach
                                           or not -reach < pos[2] < rock["height"] + reach):
            fastest = max(fastest, st.vel.norm())
            st.blockedDOFs = "xyzXYZ"
            st.vel, st.angVel = (0, 0, 0), (0, 0, 0)
            rock["ejected"] += len(body.shape.members) if body.isClump else 1
    return fastest


def compress(p, rock):
    """Load one rock; returns its force-displacement record and break measures."""
    top, bottom, bonder, height = rock["top"], rock["bottom"], rock["bonder"], rock["height"]
    min_broken = max(1, int(math.ceil(p["break_min_bond_fraction"] * rock["bonds"])))
    limit = p["max_strain"] * height
    v_max = p["loading_rate_m_s"]
    margin = 5.0 * height
    box_lo, box_hi = (-margin, -margin, -margin), (margin, margin, margin)
    disp, force = [0.0], [0.0]
    energy = scene_kit.EnergyBalance(bonds.moving_bodies([O.bodies[i] for i in rock["ids"]], rock["grains"]),
                                     box_lo, box_hi, rock["wave_speed_m_s"], "the platens")
    running_max, first, stop, chunk = 0.0, None, None, 0
    split, ejection_speed = None, 0.0
    step0 = O.iter
    seated = False
    while stop is None:
        seated = seated or force[-1] >= p["seating_force_N"]
        speed = v_max if seated else max(v_max, p["approach_rate_m_s"])
        O.bodies[top].state.vel = (0, 0, -speed * min(1.0, (O.iter - step0) / float(p["ramp_steps"])))
        scene_kit.advance(CHUNK_STEPS)
        chunk += 1
        d = height - O.bodies[top].state.pos[2]
        f = 0.5 * (O.forces.f(top)[2] - O.forces.f(bottom)[2])
        if not math.isfinite(f):
            raise SceneFailure("exploded", "platen force is %r at step %d" % (f, O.iter))
        energy.add(d, f)
        disp.append(d)
        force.append(f)
        if chunk % HEALTH_EVERY_CHUNKS == 0:
            ejection_speed = max(ejection_speed, eject(rock, 2.0 * height))
            energy.check()
        broken = bonder.tension_breaks + bonder.shear_breaks
        if split is None and broken >= min_broken and chunk % FRAGMENTS_EVERY_CHUNKS == 0 \
                and major_fragments(p, rock) >= 2:
            split = broken / float(rock["bonds"])
        running_max = max(running_max, f)
        if first is None and broken >= min_broken and f < (1.0 - p["break_drop_fraction"]) * running_max:
            first = int(np.argmax(force))
        if first is not None and (d >= disp[first] + p["post_break_strain"] * height
                                  or f < p["residual_force_fraction"] * running_max):
            stop = "broken"
        elif d >= limit:
            stop = "displacement_limit"
    energy.check()  # a rock that blew apart also "broke": check that it did not
    disp, force = np.asarray(disp), np.asarray(force)
    out = {"disp": disp, "force": force, "broken": first is not None, "peak": running_max,
           "tension_breaks": bonder.tension_breaks, "shear_breaks": bonder.shear_breaks,
           "split_bond_fraction": float("nan") if split is None else split, "energy": float(np.trapz(force, disp)),
           "ejection_speed": ejection_speed}
    if first is not None:
        out.update(break_force=float(force[first]), break_disp=float(disp[first]),
                   break_energy=float(np.trapz(force[: first + 1], disp[: first + 1])))
    return out


def rock_fragments(p, rock):
    ids = rock["ids"]
    index = {b: i for i, b in enumerate(ids)}
    bodies = [O.bodies[i] for i in ids]
    centres = np.array([[b.state.pos[k] for k in range(3)] for b in bodies])
    radii = np.array([b.shape.radius for b in bodies])
    masses = np.array([b.state.mass for b in bodies])
    intact = rock["bonder"].intact(ids)
    edges = [(index[a], index[b]) for a, b in intact + bonds.grain_edges(rock["grains"])]
    return meta_particles.fragments(centres, radii, masses, edges, p["density_kg_m3"]), len(intact)


def test_rock(p, rock, k):
    """Compress one rock to breakage; its row of the rocks table, its force-displacement curve, its pieces."""
    t0 = time.perf_counter()
    rec = compress(p, rock)
    stepping_s = time.perf_counter() - t0
    pieces, intact = rock_fragments(p, rock)
    big = [f for f in pieces if f["spheres"] >= p["fragment_min_spheres"]]
    major = [f for f in pieces if f["mass_kg"] >= p["major_fragment_fraction"] * rock["mass"]]
    split = rec["split_bond_fraction"]
    row = {
        "rock": k, "broken": float(rec["broken"]), "break_force_N": rec.get("break_force", float("nan")),
        "peak_force_N": rec["peak"], "break_displacement_m": rec.get("break_disp", float("nan")),
        "break_energy_J": rec.get("break_energy", float("nan")), "height_m": rock["height"],
        "mass_kg": rock["mass"], "spheres": len(rock["ids"]), "bonds": rock["bonds"],
        "packing_density": rock["packing_density"], "fragments": len(big),
        "largest_fragment_fraction": pieces[0]["mass_kg"] / rock["mass"] if pieces else float("nan"),
        "broken_bond_fraction": 1.0 - intact / float(rock["bonds"]),
        "major_fragments": len(major), "split_bond_fraction": split,
        "split": float(split < SPLIT_MAX_BROKEN),  # nan < x is False: a rock that never split
        "t10": sum(f["mass_kg"] for f in pieces if f["sieve_m"] <= 0.1 * p["size_m"]) / rock["mass"],
        "specific_energy_J_kg": rec["energy"] / rock["mass"],
        "tension_breaks": rec["tension_breaks"], "shear_breaks": rec["shear_breaks"],
        "ejected_spheres": rock["ejected"], "ejection_speed_m_s": rec["ejection_speed"],
    }
    curve = [(k, d, f) for d, f in zip(rec["disp"], rec["force"])]
    return row, curve, [{**f, "rock": k} for f in pieces], stepping_s


def simulate(ctx):
    p = ctx.params
    rng = np.random.default_rng(ctx.seed)
    with ctx.timer("packing_s"):
        cell = meta_particles.periodic_cell(p["sphere_radius_m"], p["fine_size_ratio"], p["fine_volume_fraction"],
                                            p["sphere_radius_spread"], p["cell_spheres"], seed=0)
    curves, table, pooled = [], [], []
    t_step, t_check = 0.0, 0.0
    for k in range(int(p["rocks"])):
        rock = build_rock(ctx, cell, k, rng)
        row, curve, pieces, stepping_s = test_rock(p, rock, k)
        t_step += stepping_s
        t_check += rock["bonder"].check_s
        table.append(row)
        curves += curve
        pooled += pieces
    ctx.timings["stepping_s"] = t_step
    ctx.timings["bond_check_s"] = t_check  # part of the stepping
    return respond(ctx, p, table, curves, pooled, cell)


def respond(ctx, p, table, curves, pooled, cell):
    """Medians over the broken rocks (the lab's statistic), the pooled fragment sizes, and the series."""
    sieves = [p["size_m"] * s for s in SIEVES_RELATIVE]
    columns = list(table[0])
    ctx.add_series("force_displacement", ["rock", "platen_displacement_m", "force_N"], curves)
    ctx.add_series("rocks", columns, [[row[c] for c in columns] for row in table])
    fragment_columns = ["rock", "spheres", "mass_kg", "diameter_m", "sieve_m"]
    ctx.add_series("fragments", fragment_columns, [[f[c] for c in fragment_columns] for f in pooled])
    psd = meta_particles.passing(pooled, sieves)
    ctx.add_series("fragment_psd", ["sieve_m", "passing_fraction"], list(zip(sieves, psd)))

    broken = [r for r in table if r["broken"]]
    counts = {"rocks_tested": len(table), "rocks_broken": len(broken),
              "spheres_per_rock": float(np.mean([r["spheres"] for r in table])),
              "bonds_per_rock": float(np.mean([r["bonds"] for r in table])),
              "packing_density": float(np.mean([r["packing_density"] for r in table])),
              "simulated_time_s": O.time}
    if not broken:
        raise SceneFailure("no_breakage", "none of the %d rocks broke before the displacement limit (%.3g of its "
                           "height)" % (len(table), p["max_strain"]), counts)

    def med(key):
        return float(np.median([r[key] for r in broken]))

    forces = np.array([r["break_force_N"] for r in broken])
    f50 = float(np.median(forces))
    responses = {
        "median_break_force_N": f50,
        "break_force_log_std": float(np.std(np.log(forces), ddof=1)) if len(forces) > 1 else float("nan"),
        "mean_break_force_N": float(forces.mean()),
        "median_strength_Pa": 2.8 * f50 / (math.pi * p["size_m"] ** 2),
        "median_peak_force_N": med("peak_force_N"),
        "median_break_energy_J": med("break_energy_J"),
        "median_fragments": med("fragments"),
        "median_largest_fragment_fraction": med("largest_fragment_fraction"),
        "median_major_fragments": med("major_fragments"),
        "split_rock_fraction": float(np.mean([r["split"] for r in table])),
        "median_t10": med("t10"),
        "median_specific_energy_J_kg": med("specific_energy_J_kg"),
        "tensile_bond_breaks": float(sum(r["tension_breaks"] for r in table)),
        "shear_bond_breaks": float(sum(r["shear_breaks"] for r in table)),
        "tensile_break_share": bonds.tension_share(sum(r["tension_breaks"] for r in table),
                                                   sum(r["shear_breaks"] for r in table)),
        "broken_bond_fraction": float(np.mean([r["broken_bond_fraction"] for r in table])),
        "product_p50_m": float(np.interp(0.5, psd, sieves)),
        **counts,
    }
    return {"responses": responses, "diagnostics": {"cell_spheres": int(len(cell[1])),
                                                    "cell_solid_fraction": meta_particles.solid_fraction(
                                                        cell[1], float(np.prod(cell[2])))}}


if __name__ == "__main__":
    scene_kit.main(simulate)
