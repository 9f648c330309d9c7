"""Bonded lab specimens between kinematic grips: what the Brazilian disc and the UCS cylinder share.

* ``dense_packing``: YADE's periodic ``randomDensePack`` of a shape, cached per
  geometry, radius and seed (``scene_kit.cached_pack``).
* ``Specimen``: the packing bonded with the scene's ``bond_model`` (bonds.py),
  its top and bottom particle layers (``grip_layers`` mean diameters deep)
  made kinematic grips, and ``load``: the bottom grip fixed, the top one
  driven down at ``loading_rate_m_s`` after a linear ramp over ``ramp_steps``,
  sampled every ``CHUNK_STEPS`` steps, until the force falls below
  ``stop_force_fraction`` of its peak (``post_peak_drop``) or the displacement
  reaches its limit (``displacement_limit``).
* ``fragments``: the major fragments at the end, from the intact-bond graph.
"""
import math
import time

import numpy as np

import bonds
import meta_particles
import scene_kit
from scene_kit import O, SceneFailure

CHUNK_STEPS = 50          # steps between force samples and controller updates
HEALTH_EVERY_CHUNKS = 6   # health check every 300 steps
MAJOR_FRAGMENT = 0.1      # a fragment of at least this share of the specimen's mass


def packing_cell_spheres(volume_m3, sphere_radius_m):
    """Spheres in the periodic cell that is packed once and repeated over the specimen.

    About as many as the specimen holds, between 500 and 2000: the cost of the
    packing grows with the cell, its periodic artefacts shrink with it.
    """
    estimate = 0.62 * volume_m3 / (4.0 / 3.0 * math.pi * sphere_radius_m ** 3)
    return int(min(2000, max(500, estimate)))


def dense_packing(ctx, key, shape, volume_m3, seed):
    """(SpherePack, was cached) of ``shape`` (a YADE predicate), cached under ``key`` and the seed."""
    from yade import pack

    p = ctx.params
    key = {**key, "sphere_radius_m": p["sphere_radius_m"], "sphere_radius_spread": p["sphere_radius_spread"],
           "seed": seed, "cell_spheres": packing_cell_spheres(volume_m3, p["sphere_radius_m"])}

    def build():
        return pack.randomDensePack(shape, radius=p["sphere_radius_m"], rRelFuzz=p["sphere_radius_spread"],
                                    spheresInCell=key["cell_spheres"], returnSpherePack=True, seed=seed + 1)

    with ctx.timer("packing_s"):
        return scene_kit.cached_pack(key, build)


SPECIMEN_SEED_STEP = 7919  # specimen k of a run with seed s is packed with seed s + k * SPECIMEN_SEED_STEP


def specimen_series(ctx, test, strength):
    """A lab test series: ``test(seed)`` on ``specimens`` packings, combined as a lab reports them.

    Specimen k is packed and bonded with seed ``ctx.seed + k * SPECIMEN_SEED_STEP`` (k = 0: the run's
    seed).  Each response is the mean over the specimens, ``<strength>_cv`` (the strength response's
    name without its unit) the coefficient of variation between them (NaN for one specimen); each series
    gains a ``specimen`` column; a diagnostic that differs between specimens becomes their list.  A
    specimen that fails fails the run.
    """
    outs, series = [], {}
    for k in range(int(ctx.params["specimens"])):
        if k:
            O.reset()
        ctx.series = {}
        outs.append(test(ctx.seed + k * SPECIMEN_SEED_STEP))
        for name, (columns, rows) in ctx.series.items():
            series.setdefault(name, (list(columns) + ["specimen"], []))[1].extend(tuple(r) + (k,) for r in rows)
    ctx.series = series
    responses = {name: float(np.mean([o["responses"][name] for o in outs])) for name in outs[0]["responses"]}
    values = np.array([o["responses"][strength] for o in outs], float)
    responses[strength.rsplit("_", 1)[0] + "_cv"] = (float(values.std(ddof=1) / abs(values.mean()))
                                                    if len(values) > 1 else float("nan"))
    diagnostics = {}
    for name in outs[0]["diagnostics"]:
        seen = [o["diagnostics"].get(name) for o in outs]
        diagnostics[name] = seen[0] if all(v == seen[0] for v in seen) else seen
    return {"responses": responses, "diagnostics": {**diagnostics, "specimens": len(outs)}}


def linear_slope(x, y, lo, hi):
    """Least-squares slope of y(x) over the points with lo <= y <= hi."""
    x = np.asarray(x)
    y = np.asarray(y)
    sel = np.isfinite(x) & np.isfinite(y) & (y >= lo) & (y <= hi)
    if sel.sum() < 3 or np.ptp(x[sel]) <= 0:
        return float("nan")
    return float(np.polyfit(x[sel], y[sel], 1)[0])


class Specimen:
    """A packing bonded into one specimen, gripped at z_lo and z_hi (m), ready to load along -z."""

    def __init__(self, ctx, sp, z_lo, z_hi, domain_m, seed):
        from yade import utils
        from yade.wrapper import ForceResetter, FrictMat, InsertionSortCollider, InteractionLoop, NewtonIntegrator

        p = self.p = ctx.params
        self.ctx = ctx
        contact = O.materials.append(FrictMat(young=p["young_modulus_Pa"], poisson=p["poisson_ratio"],
                                              frictionAngle=math.atan(p["friction_coefficient"]), density=p["density_kg_m3"]))
        self.bonder = bonds.Bonder(p["bond_model"], contact, p["young_modulus_Pa"], p["stiffness_ratio"],
                                   math.atan(p["friction_coefficient"]), p["density_kg_m3"], p["bond_tensile_strength_Pa"],
                                   p["bond_shear_strength_Pa"], p["interaction_range"], p["bond_radius_ratio"])
        sp.toSimulation(material=self.bonder.bonding_material())
        self.spheres = [b for b in O.bodies]
        if len(self.spheres) < 20:
            raise SceneFailure("bad_params", "only %d particles fit the specimen: lower sphere_radius_m"
                               % len(self.spheres))
        self.r_mean = float(np.mean([b.shape.radius for b in self.spheres]))
        grip = p["grip_layers"] * 2.0 * self.r_mean
        self.top = [b.id for b in self.spheres if b.state.pos[2] > z_hi - grip]
        self.bottom = [b.id for b in self.spheres if b.state.pos[2] < z_lo + grip]
        gripped = set(self.top + self.bottom)
        self.grains = bonds.clump_grains(self.spheres, int(p["grain_spheres"]), np.random.default_rng([seed, 1]),
                                         gripped)
        self.free = bonds.moving_bodies([b for b in self.spheres if b.id not in gripped], self.grains)
        for i in gripped:
            O.bodies[i].state.blockedDOFs = "xyzXYZ"
            O.bodies[i].state.vel = (0, 0, 0)
            O.bodies[i].state.angVel = (0, 0, 0)
        hertz, hertz_law = bonds.hertz_mindlin(p["restitution"])
        O.engines = [
            ForceResetter(),
            InsertionSortCollider([self.bonder.aabb]),
            InteractionLoop([self.bonder.ig2], self.bonder.ip2s + [hertz], self.bonder.laws + [hertz_law]),
            self.bonder.engine(),
            NewtonIntegrator(damping=p["damping"]),
        ]
        O.dt = p["timestep_safety"] * utils.PWaveTimeStep()
        # bonding step: every pair within the interaction range becomes a bond
        self.bond_count = len(self.bonder.bond([[b.id for b in self.spheres]], p["bond_strength_distribution"],
                                               p["bond_strength_cv"], np.random.default_rng(seed)))
        if self.bond_count == 0:
            raise SceneFailure("bad_params", "no bond formed: raise interaction_range")
        self.domain = domain_m

    def force(self):
        """Mean of the two grips' reactions along z (N, compression positive)."""
        f_top = sum(O.forces.f(i)[2] for i in self.top)
        f_bottom = sum(O.forces.f(i)[2] for i in self.bottom)
        return 0.5 * (f_top - f_bottom)

    def load(self, disp_limit_m, sample):
        """Load to failure; ``sample()`` -> a tuple of extra measures per chunk.  Returns (rows, stop reason).

        Each row is (time_s, platen_displacement_m, force_N, *sample()).
        """
        p = self.p
        top = self.top
        z_top0 = float(np.mean([O.bodies[i].state.pos[2] for i in top]))
        box = (-self.domain,) * 3, (self.domain,) * 3
        energy = scene_kit.EnergyBalance(self.free, box[0], box[1],
                                         math.sqrt(p["young_modulus_Pa"] / p["density_kg_m3"]), "the grips")
        rows, peak, i_peak, stop, chunk = [], 0.0, 0, None, 0
        t0 = time.perf_counter()
        while stop is None:
            v = p["loading_rate_m_s"] * min(1.0, O.iter / float(p["ramp_steps"]))
            for i in top:
                O.bodies[i].state.vel = (0, 0, -v)
            scene_kit.advance(CHUNK_STEPS)
            chunk += 1
            d = z_top0 - float(np.mean([O.bodies[i].state.pos[2] for i in top]))
            f = self.force()
            if not math.isfinite(f):
                raise SceneFailure("exploded", "platen force is %r at step %d" % (f, O.iter))
            rows.append((O.time, d, f) + tuple(sample()))
            energy.add(d, f)
            if f > peak:
                peak, i_peak = f, len(rows) - 1
            if peak > 0 and f < p["stop_force_fraction"] * peak and d > 0 and i_peak < len(rows) - 1:
                stop = "post_peak_drop"
            elif d >= disp_limit_m:
                stop = "displacement_limit"
            if chunk % HEALTH_EVERY_CHUNKS == 0 or stop:  # a blown-up specimen also "fails": check it did not
                energy.check()
        timings = self.ctx.timings  # summed over the specimens of a run
        timings["stepping_s"] = timings.get("stepping_s", 0.0) + time.perf_counter() - t0
        timings["bond_check_s"] = timings.get("bond_check_s", 0.0) + self.bonder.check_s  # part of the stepping
        return rows, stop

    def fragments(self):
        """(major fragments, largest fragment's mass share) at the end, from the intact-bond graph."""
        index = {b.id: k for k, b in enumerate(self.spheres)}
        pairs = self.bonder.intact() + bonds.grain_edges(self.grains)
        labels = meta_particles.components(len(self.spheres), [(index[a], index[b]) for a, b in pairs])
        masses = np.bincount(labels, weights=[b.state.mass for b in self.spheres])
        share = masses / masses.sum()
        return int(np.sum(share >= MAJOR_FRAGMENT)), float(share.max())

    def bond_responses(self):
        """Broken bonds: the fraction, and the counts in tension and in shear."""
        b = self.bonder
        return {"broken_bond_fraction": (b.tension_breaks + b.shear_breaks) / float(self.bond_count),
                "tensile_bond_breaks": b.tension_breaks, "shear_bond_breaks": b.shear_breaks,
                "tensile_break_share": bonds.tension_share(b.tension_breaks, b.shear_breaks),
                "particle_count": len(self.spheres), "bond_count": self.bond_count}

    def outcome(self, stop, responses, diagnostics, disp_limit_m):
        """The scene's result: responses and diagnostics, or ``no_breakage`` when it never failed."""
        diagnostics = {"stop_reason": stop, "grip_particles": len(self.top) + len(self.bottom),
                       "grains": len(self.grains), "spheres_in_grains": sum(len(g) for g in self.grains),
                       "mean_particle_radius_m": self.r_mean, **diagnostics}
        if stop == "displacement_limit":
            raise SceneFailure("no_breakage", "the force never fell below %.2f of its peak %.4g N before the "
                               "displacement limit %.4g m" % (self.p["stop_force_fraction"],
                                                              responses["peak_force_N"], disp_limit_m), responses)
        return {"responses": responses, "diagnostics": diagnostics}

    def break_series(self):
        """Series ``bond_breaks``: time and place of every break, and whether it was in tension."""
        self.ctx.add_series("bond_breaks", ["time_s", "x_m", "y_m", "z_m", "tension"],
                            [(t, x, y, z, float(mode == "tension")) for t, x, y, z, mode in self.bonder.events])
