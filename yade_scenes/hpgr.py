"""High pressure grinding roll: a fixed and a floating roll on a spring-dashpot, choke-fed.

Run: ``python3 hpgr.py RUN_DIR`` (or ``yade -n -x hpgr.py RUN_DIR``) with
``RUN_DIR/params.json``.  Axes: x across the gap (fixed roll at x < 0,
floating roll at x > 0), y along the roll axis (0 to the modelled width),
z up; the roll centres lie at z = 0 (the neutral line); gravity -z.

- **Rolls**: clumps of facets (a polygon of ``roll_facets`` sides scaled so
  that its mean radius is D/2), both kinematic with their angular velocity
  set so the surfaces move down at the nip at ``roll_speed_m_s``.  The
  floating roll moves in x only, by the law of ``hpgr_machine.FloatingRoll``
  (m x'' = -c x' - k (x - x0) - F0 + f, stop bars at the start gap),
  integrated by a PyRunner before NewtonIntegrator from the summed particle
  forces on its facets, every step or every ``roll_control_every_steps``
  (docs/yade_notes.md, floating roll recipe).
- **Width**: ``edges`` = ``slice``: a slice of ``slice_width_m`` from the
  centre of the roll between low-friction walls; the machine values m, c, k,
  F0 are scaled by slice width / roll width, so the natural frequency, the
  damping ratio and the pressures are those of the machine, and forces,
  torques, power and throughput are reported for the whole machine.  The
  other choices model the whole width: ``cheek_plates`` (plates at the roll
  ends over the nip, down to the neutral line), ``open`` (nothing: material
  bypasses at the edges), ``dam_rings`` (rings of ``dam_ring_height_m`` on
  the fixed roll's ends).
- **Feed**: choke-fed from a chute: the wedge and the chute are filled at
  the start; whenever the bed surface falls below ``feed_height_m`` above the
  neutral line a layer of rocks is added above it.  Rocks are multisphere
  clumps of ``shape_stl`` (clump_templates), sizes uniform in
  ``size_m`` (1 +- ``size_spread``) (rock_feed); with ``breakable_fraction`` > 0 that share of
  the fed rocks become bonded meta-particles (meta_particles, JCFpm law
  inside them, Hertz-Mindlin elsewhere).  ``contact_model`` = ``conical_damage`` makes the
  rocks' contacts crush above a contact stress (YADE's FrictMatCDM): a compacting bed.  Rocks are counted through the gap
  when their centre falls below the neutral line by a rock size (bypass:
  outside the roll ends) and erased further down.
- **Responses** (steady window: from ``steady_start_s`` to the end): working
  gap, throughput and the specific throughput constant, flake density
  (solid fraction sampled in the gap between the roll surfaces within half
  a rock size of the neutral line), pressing force and specific pressing
  force, roll torques and power, specific energy, pressure maps of both
  rolls (angle x width), the plug-flow throughput from the measured flake
  density and gap and its difference from the measured throughput.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import bonds  # noqa: E402
import clump_templates  # noqa: E402
import hpgr_machine  # noqa: E402
import meta_particles  # noqa: E402
import rock_feed  # noqa: E402
import scene_kit  # noqa: E402
from scene_kit import O, SceneFailure  # noqa: E402

import numpy as np  # noqa: E402

SHAPES_DIR = os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), "shapes")
EDGES = ("slice", "cheek_plates", "open", "dam_rings")
CONTACT_MODELS = ("hertz_mindlin", "conical_damage")


def rock_material(p: dict):
    """The rocks' material: Hertz-Mindlin, or Harkness's conical damage model (asperities crush above a
    contact stress, so a loaded bed compacts and dissipates instead of storing the roll force elastically)."""
    from yade.wrapper import FrictMat, FrictMatCDM
    common = dict(young=p["young_modulus_Pa"], poisson=p["poisson_ratio"], density=p["density_kg_m3"],
                  frictionAngle=math.atan(p["friction_coefficient"]))
    if p["contact_model"] == "hertz_mindlin":
        return FrictMat(**common)
    return FrictMatCDM(sigmaMax=p["contact_yield_stress_Pa"], alpha=p["asperity_cone_angle_rad"], c1=0.0, c2=0.0,
                       **common)


def roll_clump(m, centre_x, y0, y1, mat, segments):
    """A roll as one kinematic clump of facets (spun by RollControl); (clump id, member ids)."""
    from yade import utils

    facets = []
    for a, b, c, d in hpgr_machine.roll_facet_vertices(m.R, y0, y1, segments):
        for tri in ((a, b, c), (a, c, d)):
            f = utils.facet([tuple(np.add(v, (centre_x, 0, 0))) for v in tri], material=mat, wire=True,
                             mask=scene_kit.MACHINE_MASK)
            f.state.mass, f.state.inertia = 1.0, (1.0, 1.0, 1.0)  # a clump needs mass; the roll is kinematic
            facets.append(f)
    clump, members = O.bodies.appendClumped(facets)
    O.bodies[clump].state.blockedDOFs = "xyzXYZ"
    return clump, list(members)


def quad(a, b, c, d, mat):
    from yade import utils

    return [utils.facet(tri, material=mat, wire=True, mask=scene_kit.MACHINE_MASK) for tri in ([a, b, c], [a, c, d])]


def build_machine(m, p, roll_mat, side_mat, z_top, d_max):
    """Rolls, chute, and the edge parts; (fixed roll, floating roll) as (clump id, member ids), and the
    dam rings' clump id (or None)."""
    from yade import utils

    segments = int(p["roll_facets"])
    fixed = roll_clump(m, m.x_fixed, 0.0, m.w, roll_mat, segments)
    floating = roll_clump(m, m.x_float0, 0.0, m.w, roll_mat, segments)
    zf = p["feed_height_m"]
    # chute walls at the wedge's half-width at the feed height (start gap), reaching down until the floating
    # roll, opened by up to a gap of start gap + 4 rock sizes, still meets them: no slot beside the wall
    xw = float(m.half_width(zf, m.s0))
    z_low = math.sqrt(max(m.R ** 2 - (m.R + m.s0 / 2 + 4 * d_max - xw) ** 2, 0.0))
    z_low = min(z_low, zf)
    y0, y1 = 0.0, m.w
    chute = []
    for x in (-xw, xw):
        chute += quad((x, y0, z_low), (x, y1, z_low), (x, y1, z_top), (x, y0, z_top), roll_mat)
    O.bodies.append(utils.wall(z_top, axis=2, material=side_mat, mask=scene_kit.MACHINE_MASK))  # the chute's lid
    if m.edges == "slice":
        O.bodies.append(utils.wall(0.0, axis=1, material=side_mat, mask=scene_kit.MACHINE_MASK))
        O.bodies.append(utils.wall(m.w, axis=1, material=side_mat, mask=scene_kit.MACHINE_MASK))
    else:  # chute end walls above the rolls; below them the edge option
        for y in (y0, y1):
            chute += quad((-xw, y, zf), (xw, y, zf), (xw, y, z_top), (-xw, y, z_top), side_mat)
        if m.edges == "cheek_plates":
            for y in (y0, y1):
                chute += quad((-xw, y, 0.0), (xw, y, 0.0), (xw, y, zf), (-xw, y, zf), side_mat)
    O.bodies.append(chute)
    if m.edges == "dam_rings":
        rings = []
        h = p["dam_ring_height_m"]
        n = int(p["roll_facets"])
        for y in (y0, y1):
            for k in range(n):
                a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
                pts = [(m.x_fixed + r * math.cos(a), y, r * math.sin(a)) for r, a in
                       ((m.R, a0), (m.R + h, a0), (m.R + h, a1), (m.R, a1))]
                rings += quad(*pts, roll_mat)
        for f in rings:
            f.state.mass, f.state.inertia = 1.0, (1.0, 1.0, 1.0)
        # the rings turn with the fixed roll: one more kinematic clump with the same spin
        ring_clump, _ = O.bodies.appendClumped(rings)
        O.bodies[ring_clump].state.blockedDOFs = "xyzXYZ"  # turns with the fixed roll, about its centroid
        return fixed, floating, ring_clump
    return fixed, floating, None


def flake_solid_fraction(m, gap, centres, radii, rng, points=3000):
    """Solid fraction between the roll surfaces within half a rock size of the neutral line (Monte Carlo)."""
    from scipy.spatial import cKDTree

    h = m.flake_half_height
    pts = np.column_stack([rng.uniform(-m.s0 / 2, -m.s0 / 2 + gap, points), rng.uniform(0, m.w, points),
                           rng.uniform(-h, h, points)])
    # the box between the nip points lies wholly between the roll surfaces (they diverge off the line)
    if len(radii) == 0:
        return float("nan")
    tree = cKDTree(centres)
    solid = np.zeros(len(pts), dtype=bool)
    for k, near in enumerate(tree.query_ball_point(pts, r=float(radii.max()))):
        if near:
            d = np.linalg.norm(centres[near] - pts[k], axis=1)
            solid[k] = np.any(d < radii[near])
    return float(solid.mean())


def contact_forces(roll_members):
    """(points, forces on the roll) of every particle contact on the given facets."""
    pts, forces = [], []
    for i in O.interactions:
        if not i.isReal:
            continue
        if i.id1 in roll_members:
            sign = -1.0
        elif i.id2 in roll_members:
            sign = 1.0
        else:
            continue
        f = i.phys.normalForce + i.phys.shearForce
        c = i.geom.contactPoint
        pts.append((c[0], c[1], c[2]))
        forces.append((sign * f[0], sign * f[1], sign * f[2]))
    return np.asarray(pts).reshape(-1, 3), np.asarray(forces).reshape(-1, 3)


class RollControl:
    """Called every ``every_steps`` steps before NewtonIntegrator: spins the rolls, moves the floating roll,
    sums forces and torques.

    The rolls stand still for ``start_s`` while the first fill settles into a bed, then speed up
    linearly over ``ramp_s``: rocks of the first fill nipped one by one at full speed carried the
    whole preload alone and were shot out of the nip.  The floating roll's law steps over the
    interval with the particle force of its first step (an unbiased sample of the interval's force;
    the roll's natural period spans thousands of intervals); a Python call every step took 42 % of
    the stepping time of a `test` run (yade.timing).  The means sample every tenth step when the
    interval divides ten (every ``10 // every_steps``-th call), at every call for longer intervals.
    """

    def __init__(self, m, fixed, floating, rings, start_s, ramp_s, every_steps=1):
        from yade import utils

        self.utils = utils
        self.m = m
        self.fixed, self.floating = fixed, floating
        self.spinning = [(fixed[0], 1.0), (floating[0], -1.0)] + ([(rings, 1.0)] if rings is not None else [])
        self.start_s, self.ramp_s = start_s, ramp_s
        self.x, self.v = 0.0, 0.0
        self.on_stop = True
        self.steps = every_steps
        self.k, self.every = 0, max(1, 10 // every_steps)
        self.reset_sums()

    def reset_sums(self):
        self.n = 0
        self.sum = np.zeros(6)  # f_x floating, f_x fixed, drive torque fixed, floating, hydraulic force, on stop

    def speed_fraction(self, t):
        return min(max((t - self.start_s) / self.ramp_s, 0.0), 1.0) if self.ramp_s > 0 else float(t >= self.start_s)

    def __call__(self):
        u = self.utils
        m = self.m
        h = self.steps * O.dt
        if O.time < self.start_s + self.ramp_s + h:
            w = m.omega * self.speed_fraction(O.time + 0.5 * (h - O.dt))  # the interval's mid-step
            for i, sign in self.spinning:
                O.bodies[i].state.angVel = (0.0, sign * w, 0.0)
        f = u.sumForces(self.floating[1], (1, 0, 0))
        body = O.bodies[self.floating[0]]
        self.x = body.state.pos[0] - self.x_start
        self.v, _, self.on_stop = m.law.step(self.x, self.v, f, h)
        body.state.vel = (self.v, 0.0, 0.0)
        self.k += 1
        if self.k % self.every:  # the means need not see every step: every tenth is an unbiased sample
            return
        # drive torques: what each roll's motor applies about its own spin axis to hold its speed against
        # the bed, positive while it draws power (the rolls counter-rotate: the fixed one spins about +y)
        t_fix = -u.sumTorques(self.fixed[1], (0, 1, 0), O.bodies[self.fixed[0]].state.pos)
        t_flo = -u.sumTorques(self.floating[1], (0, -1, 0), body.state.pos)
        self.sum += (f, u.sumForces(self.fixed[1], (1, 0, 0)), t_fix, t_flo, m.law.hydraulic_force(self.x, self.v),
                     1.0 if self.on_stop else 0.0)
        self.n += 1

    def means(self):
        out = self.sum / max(self.n, 1)
        self.reset_sums()
        return out


# the roll series, one row per sample: whole-machine forces and torques (the slice's over its width share)
ROLL_COLUMNS = ("time_s", "floating_position_m", "floating_velocity_m_s", "gap_m", "particle_force_N",
                "hydraulic_force_N", "drive_torque_fixed_Nm", "drive_torque_floating_Nm", "on_stop_bars")
THROUGHPUT_COLUMNS = ("time_s", "passed_mass_kg", "bypass_mass_kg")


def contact_laws(p, rock, roll_mat, side, r_member):
    """The rocks' contacts with rocks, rolls and walls: Hertz-Mindlin (rolling resistance when asked), or the
    conical damage model; (ig2 for spheres, sphere aabb, ip2s, law2s)."""
    from yade.wrapper import (Bo1_Sphere_Aabb, Ig2_Sphere_Sphere_ScGeom, Ip2_FrictMat_FrictMat_MindlinPhys,
                              Law2_ScGeom_MindlinPhys_Mindlin, MatchMaker)

    mu = math.atan
    e = p["restitution"]
    mindlin = Ip2_FrictMat_FrictMat_MindlinPhys(
        en=MatchMaker(algo="val", val=e), es=MatchMaker(algo="val", val=e),
        frictAngle=MatchMaker(matches=[(rock, rock, mu(p["friction_coefficient"])),
                                       (rock, roll_mat, mu(p["wall_friction_coefficient"])),
                                       (rock, side, mu(p["side_wall_friction_coefficient"]))], algo="min"),
        eta=p["rolling_friction_coefficient"], krot=p["rolling_stiffness_factor"] * p["young_modulus_Pa"] * r_member ** 3)
    ip2s, law2s = [mindlin], [Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=p["rolling_friction_coefficient"] > 0)]
    if p["contact_model"] == "conical_damage":  # every rock contact (with rocks, rolls, walls) yields at the cap
        from yade.wrapper import (Ip2_FrictMat_FrictMatCDM_MindlinPhysCDM, Ip2_FrictMatCDM_FrictMatCDM_MindlinPhysCDM,
                                  Law2_ScGeom_MindlinPhysCDM_HertzMindlinCDM)
        friction = mindlin.frictAngle
        ip2s[:0] = [Ip2_FrictMatCDM_FrictMatCDM_MindlinPhysCDM(frictAngle=friction),
                    Ip2_FrictMat_FrictMatCDM_MindlinPhysCDM(frictAngle=friction)]
        law2s.insert(0, Law2_ScGeom_MindlinPhysCDM_HertzMindlinCDM())
    return Ig2_Sphere_Sphere_ScGeom(), Bo1_Sphere_Aabb(), ip2s, law2s


class HpgrRun:
    """The rolls running: rocks counted through the gap (or past the ends) and erased below, shot-out rocks
    counted, the chute choke fed, the rolls and the flake sampled."""

    def __init__(self, p, m, feed, control, fixed, floating, bonder, rng, z_top):
        self.p, self.m, self.feed, self.control, self.bonder, self.rng = p, m, feed, control, bonder, rng
        self.fixed, self.floating = fixed, floating
        zf = p["feed_height_m"]
        self.half_chute = float(m.half_width(zf, m.s0))
        self.z_insert = zf + feed.spacing / 2
        self.z_count = -feed.d_max  # through the gap (or past the ends) once the centre is a rock size below the line
        self.z_erase = -max(0.1, 4 * feed.d_max)
        self.feed_box = ((-self.half_chute, 0.0, self.z_insert), (self.half_chute, m.w, self.z_insert + 2 * feed.spacing))
        self.health_box = ((m.x_fixed - m.R - 1.0, -1.0, self.z_erase - 1.0), (m.x_float0 + m.R + 1.0, m.w + 1.0, z_top + 1.0))
        self.passed_mass = self.bypass_mass = self.ejected_mass = 0.0
        self.ejected, self.ejections, self.counted = set(), [], set()
        self.passed_bonds = [0, 0]  # bonds made, bonds still intact, in meta-particles that went through
        self.roll_rows, self.throughput_rows = [], []  # rows of ROLL_COLUMNS, THROUGHPUT_COLUMNS
        self.maps = [hpgr_machine.PressureMap(m.R, m.w, p["map_angle_bin_rad"], int(p["map_width_bins"]))
                     for _ in range(2)]
        self.map_force_check = np.zeros(2)
        self.flake_samples = []

    def first_fill(self):
        """The wedge and the chute up to the feed height (rocks fit between the rolls at the start gap)."""
        m, zf = self.m, self.p["feed_height_m"]

        def in_wedge(c, r):
            return abs(c[0]) + r < float(m.half_width(min(c[2], zf), m.s0)) and c[2] - r > 0

        self.feed.fill(in_wedge, (-self.half_chute, 0.0, 0.0), (self.half_chute, m.w, self.z_insert + self.feed.spacing),
                       (0, 0, 0), self.p["breakable_fraction"])

    def run(self, sample_steps):
        p, m = self.p, self.m
        while O.time < p["max_time_s"]:
            scene_kit.advance(sample_steps)
            means = self.control.means()
            gap = m.s0 + self.control.x
            ids, pos, speed = self.feed.positions()
            if len(pos) and not (np.all(np.isfinite(pos)) and np.all(np.isfinite(speed))):
                raise SceneFailure("exploded", "a rock has a non-finite position or velocity at step %d" % O.iter)
            self.count_ejected(ids, pos, speed)
            self.count_passed(ids, pos)
            self.choke_feed(pos)
            self.sample(means, gap)
            if O.iter % 500 < sample_steps:
                scene_kit.check_health(self.health_box[0], self.health_box[1], p["max_speed_m_s"])
            if gap > m.s0 + 6 * self.feed.d_max:
                raise SceneFailure("exploded", "the floating roll opened to a gap of %.4g m at t = %.3f s: the preload "
                                   "cannot hold the bed (raise preload_force_N or spring_stiffness_N_m)" % (gap, O.time))

    def count_ejected(self, ids, pos, speed):
        """Rocks that do not break jam in the nip, carry the roll force alone and, when they slip, are shot out
        (the lid sends those going up back into the chute): counted once each."""
        for k in np.flatnonzero(speed > self.p["eject_speed_m_s"]):
            if ids[k] not in self.ejected:
                self.ejected.add(ids[k])
                self.ejected_mass += self.feed.rocks[ids[k]][0]
                self.ejections.append((round(O.time, 4), round(float(speed[k]), 2), np.round(pos[k], 4).tolist()))

    def count_passed(self, ids, pos):
        """Rocks through the gap (their bonds counted) or past the roll ends, once each; erased further down."""
        feed = self.feed
        for k in np.flatnonzero(pos[:, 2] < self.z_count) if len(pos) else []:
            i = ids[k]
            if i in self.counted:
                continue
            self.counted.add(i)
            mass = feed.rocks[i][0]
            if 0.0 <= pos[k, 1] <= self.m.w:
                self.passed_mass += mass
                if i in feed.meta_bonds:
                    cluster, made = feed.meta_bonds[i]
                    self.passed_bonds[0] += made
                    self.passed_bonds[1] += len(self.bonder.intact(cluster))
            else:
                self.bypass_mass += mass
        for k in np.flatnonzero(pos[:, 2] < self.z_erase) if len(pos) else []:
            self.counted.discard(ids[k])
            feed.erase(ids[k])

    def choke_feed(self, pos):
        """A new batch above the bed whenever its surface is below the feed height."""
        top = float(pos[pos[:, 2] > 0, 2].max()) if len(pos) and np.any(pos[:, 2] > 0) else 0.0
        if top < self.p["feed_height_m"]:
            self.feed.fill(lambda c, r: True, self.feed_box[0], self.feed_box[1], (0, 0, -self.m.u),
                           self.p["breakable_fraction"])

    def sample(self, means, gap):
        """One row of the roll and throughput series; in the steady window the pressure maps and the flake."""
        from yade import utils

        m, control, s = self.m, self.control, self.m.scale
        self.roll_rows.append((O.time, control.x, control.v, gap, means[0] / s, means[4] / s, means[2] / s,
                               means[3] / s, means[5]))
        self.throughput_rows.append((O.time, self.passed_mass / s, self.bypass_mass / s))
        if O.time < self.p["steady_start_s"]:
            return
        for roll, side_sign, mp in ((self.fixed, 1, self.maps[0]), (self.floating, -1, self.maps[1])):
            c = O.bodies[roll[0]].state.pos
            pts, frc = contact_forces(set(roll[1]))
            mp.add((c[0], c[2]), side_sign, pts, frc)
        self.map_force_check += (utils.sumForces(self.floating[1], (1, 0, 0)), utils.sumForces(self.floating[1], (0, 0, 1)))
        centres, radii = self.feed.spheres()
        near = np.abs(centres[:, 2]) < 2 * self.feed.d_max if len(radii) else []
        self.flake_samples.append(flake_solid_fraction(m, gap, centres[near], radii[near], self.rng))


def simulate(ctx):
    import __main__
    from yade.wrapper import (Bo1_Facet_Aabb, Bo1_Wall_Aabb, ForceResetter, Ig2_Facet_Sphere_ScGeom,
                              Ig2_Wall_Sphere_ScGeom, InsertionSortCollider, InteractionLoop, NewtonIntegrator,
                              PyRunner)

    p = ctx.params
    if p["edges"] not in EDGES:
        raise SceneFailure("bad_params", "edges must be one of %s" % (EDGES,))
    scene_kit.check_steady_window(p)
    try:
        m = hpgr_machine.Machine(p)
    except ValueError as exc:
        raise SceneFailure("bad_params", str(exc))
    rng = np.random.default_rng(ctx.seed)
    with ctx.timer("templates_s"):
        template = clump_templates.scene_template(p["shape_stl"], p["clump_spheres"], SHAPES_DIR)

    cell = None
    if p["breakable_fraction"] > 0:  # before anything else: the packing cell is built in a reset scene
        with ctx.timer("packing_cell_s"):
            cell = meta_particles.periodic_cell(p["sphere_radius_m"], 1.0, 0.0, 0.2, int(p["cell_spheres"]), ctx.seed)
    if p["contact_model"] not in CONTACT_MODELS:
        raise SceneFailure("bad_params", "contact_model must be one of %s" % (CONTACT_MODELS,))
    rock = O.materials.append(rock_material(p))
    E, nu = p["young_modulus_Pa"], p["poisson_ratio"]
    roll_mat = O.materials.append(scene_kit.machine_material(E, nu, p["wall_friction_coefficient"]))
    side = O.materials.append(scene_kit.machine_material(E, nu, p["side_wall_friction_coefficient"]))
    r_member = float(np.min(template["radii"])) * p["size_m"] * (1 - p["size_spread"])
    ig2, aabb, ip2s, law2s = contact_laws(p, rock, roll_mat, side, r_member)
    meta, bonder, r_min, engines = None, None, r_member, []
    if cell is not None:
        bonder = bonds.Bonder(p["bond_model"], rock, p["young_modulus_Pa"], p["stiffness_ratio"],
                              math.atan(p["friction_coefficient"]), p["density_kg_m3"], p["bond_tensile_strength_Pa"],
                              p["bond_shear_ratio"] * p["bond_tensile_strength_Pa"], p["interaction_range"],
                              p["bond_radius_ratio"])
        ig2, aabb = bonder.ig2, bonder.aabb
        ip2s[:0], law2s[:0] = bonder.ip2s, bonder.laws
        engines.append(bonder.engine())
        meta = (cell, bonder)
        r_min = min(r_min, float(np.min(cell[1])))

    feed = rock_feed.Feed(p, template, O.materials[rock], rng, meta)
    z_top = p["feed_height_m"] + 4 * feed.spacing
    with ctx.timer("build_s"):
        fixed, floating, rings = build_machine(m, p, O.materials[roll_mat], O.materials[side], z_top, feed.d_max)
    control = RollControl(m, fixed, floating, rings, p["roll_start_s"], p["roll_ramp_s"],
                          int(p["roll_control_every_steps"]))
    control.x_start = O.bodies[floating[0]].state.pos[0]
    __main__.hpgr_roll_control = control
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([aabb, Bo1_Facet_Aabb(), Bo1_Wall_Aabb()], verletDist=0.2 * r_min,
                              avoidSelfInteractionMask=scene_kit.MACHINE_PARTS_APART),
        InteractionLoop([ig2, Ig2_Facet_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()], ip2s, law2s),
        PyRunner(command="hpgr_roll_control()", iterPeriod=control.steps),
        *engines,
        NewtonIntegrator(damping=0.0, gravity=(0, 0, -9.81)),  # no numerical damping in a flow (docs/yade_notes.md)
    ]
    O.dt = p["timestep_safety"] * r_min * math.sqrt(p["density_kg_m3"] / p["young_modulus_Pa"])
    run = HpgrRun(p, m, feed, control, fixed, floating, bonder, rng, z_top)
    with ctx.timer("build_s"):
        run.first_fill()
    with ctx.timer("stepping_s"):
        run.run(max(1, int(round(p["sample_interval_s"] / O.dt))))
    out = respond(ctx, run)
    out["diagnostics"]["ejections"] = run.ejections[:50]
    return out


def steady_gap_time(t, gap, gap_mean, gap_std):
    """How long to a steady gap: the 10 ms running mean stays within +-5 % (or 2 sd) of the steady mean after it."""
    k = max(1, int(round(0.01 / (t[1] - t[0])))) if len(t) > 1 else 1
    smooth = np.convolve(gap, np.ones(k) / k, mode="valid")  # trailing means, ending at t[k-1:]
    band = max(0.05 * gap_mean, 2 * gap_std)
    outside = np.flatnonzero(np.abs(smooth - gap_mean) > band)
    return float(t[k - 1 + outside[-1] + 1]) if len(outside) and outside[-1] + 1 < len(smooth) else \
        (float(t[k - 1]) if not len(outside) else float("nan"))


def pressure_series(ctx, maps):
    """The pressure maps, angle and width profiles of both rolls (0 fixed, 1 floating) as series."""
    map_rows, profile_rows, width_rows = [], [], []
    for k, mp in enumerate(maps):
        ang, nrm, shr = mp.angle_profile()
        sn, ss = mp.stresses()
        for a in range(sn.shape[0]):
            if np.any(sn[a] != 0):
                for j in range(sn.shape[1]):
                    map_rows.append((k, 0.5 * (mp.angles[a] + mp.angles[a + 1]), 0.5 * (mp.widths[j] + mp.widths[j + 1]),
                                     sn[a, j], ss[a, j]))
                profile_rows.append((k, ang[a], nrm[a], shr[a]))
        width_rows += [(k, y, s) for y, s in zip(*mp.width_profile())]
    ctx.add_series("pressure_map", ["roll", "angle_rad", "y_m", "normal_stress_Pa", "shear_stress_Pa"], map_rows)
    ctx.add_series("angle_profile", ["roll", "angle_rad", "normal_stress_Pa", "shear_stress_Pa"], profile_rows)
    ctx.add_series("width_profile", ["roll", "y_m", "normal_stress_Pa"], width_rows)


def roll_responses(roll, steady, m):
    """The gap, the bed's force on the floating roll, the drive torques and the power over the steady window."""
    gap = roll["gap_m"][steady]
    gap_mean, gap_std = float(gap.mean()), float(gap.std())
    torque_fixed, torque_floating = roll["drive_torque_fixed_Nm"][steady], roll["drive_torque_floating_Nm"][steady]
    power_samples = (torque_fixed + torque_floating) * m.omega  # both rolls at omega, sample by sample
    force = float(roll["particle_force_N"][steady].mean())  # particle force on the floating roll, full machine (N)
    return {
        "working_gap_m": gap_mean,
        "working_gap_std_m": gap_std,
        "steady_gap_time_s": steady_gap_time(roll["time_s"], roll["gap_m"], gap_mean, gap_std),
        "pressing_force_N": force,
        "specific_pressing_force_Pa": force / (2 * m.R * m.b),
        "hydraulic_force_N": float(roll["hydraulic_force_N"][steady].mean()),
        "drive_torque_fixed_Nm": float(torque_fixed.mean()),
        "drive_torque_floating_Nm": float(torque_floating.mean()),
        "power_W": float(power_samples.mean()),
        "drive_torque_fixed_se_Nm": scene_kit.batch_standard_error(torque_fixed),
        "drive_torque_floating_se_Nm": scene_kit.batch_standard_error(torque_floating),
        "power_se_W": scene_kit.batch_standard_error(power_samples),
        "stop_bar_fraction": float(roll["on_stop_bars"][steady].mean()),
        "natural_frequency_Hz": m.law.natural_frequency_hz,
        "damping_ratio": m.law.damping_ratio,
    }


def throughput_responses(passed, steady, m):
    """Mass flows through the gap and past the roll ends: slopes of the counted masses over the steady window."""
    tp = passed["time_s"][steady]
    rate = float(np.polyfit(tp, passed["passed_mass_kg"][steady], 1)[0])  # full-machine kg/s
    bypass = float(np.polyfit(tp, passed["bypass_mass_kg"][steady], 1)[0])
    return {
        "mass_flow_kg_s": rate,
        "throughput_t_h": rate * 3.6,
        "specific_throughput_kg_m3": rate / (m.b * 2 * m.R * m.u),  # kg/s / (m^2 m/s): SI of t s/(h m^3)
        "bypass_mass_flow_kg_s": bypass,
        "bypass_fraction": bypass / (rate + bypass) if rate + bypass > 0 else float("nan"),
    }


def map_responses(fmap):
    """The floating roll's pressure peak, its angle, the neutral angle and the edge effect, from its map."""
    angles, normal, shear = fmap.angle_profile()
    _, across = fmap.width_profile()
    centre = across[len(across) // 3: len(across) - len(across) // 3]
    edge = np.concatenate([across[:1], across[-1:]])
    return {
        "peak_pressure_Pa": float(normal.max()) if len(normal) else float("nan"),
        "peak_pressure_angle_rad": hpgr_machine.peak_angle(angles, normal),
        "shear_reversal_angle_rad": hpgr_machine.shear_reversal_angle(angles, normal, shear),
        "edge_pressure_ratio": float(edge.mean() / centre.mean()) if len(centre) and centre.mean() > 0 else float("nan"),
    }


def respond(ctx, run):
    """Steady-window responses and series from the sampled rows."""
    p, m, feed = run.p, run.m, run.feed
    roll = dict(zip(ROLL_COLUMNS, np.array(run.roll_rows).T))
    passed = dict(zip(THROUGHPUT_COLUMNS, np.array(run.throughput_rows).T))
    t = roll["time_s"]
    steady = scene_kit.steady_samples(t, p["steady_start_s"], p)
    responses = {**roll_responses(roll, steady, m), **throughput_responses(passed, steady, m),
                 **map_responses(run.maps[1])}
    rate = responses["mass_flow_kg_s"]
    phi = float(np.nanmean(run.flake_samples)) if run.flake_samples else float("nan")
    plug = hpgr_machine.plug_flow_mass_flow(phi * p["density_kg_m3"], responses["working_gap_m"], m.b, m.u)
    made, intact = run.passed_bonds
    responses.update({
        "flake_solid_fraction": phi,
        "flake_density_kg_m3": phi * p["density_kg_m3"],
        "plug_flow_mass_flow_kg_s": plug,
        "plug_flow_difference": (rate - plug) / plug if plug > 0 else float("nan"),
        "specific_energy_J_kg": responses["power_W"] / rate if rate > 0 else float("nan"),
        "broken_bond_fraction": 1 - intact / made if made else float("nan"),
        "simulated_time_s": float(O.time),
        "ejected_rocks": float(len(run.ejected)),
        "ejected_mass_fraction": run.ejected_mass / feed.fed_mass,
        # ejected rocks stay in the machine (the lid sends them back); counted rocks below the line are out
        "mass_balance_error": rock_feed.mass_balance_error(
            feed.fed_mass, feed.mass_in_scene([k for k in feed.rocks if k not in run.counted]),
            run.passed_mass + run.bypass_mass),
    })
    ctx.add_series("roll", list(ROLL_COLUMNS), np.array(run.roll_rows).tolist())
    ctx.add_series("throughput", list(THROUGHPUT_COLUMNS), np.array(run.throughput_rows).tolist())
    pressure_series(ctx, run.maps)
    fmap = run.maps[1]
    snapshots = max(fmap.snapshots, 1)
    return {"responses": responses, "diagnostics": {
        "map_force_floating_N": {"rebuilt_from_map": fmap.total_force_xz(-1).tolist(),
                                 "contacts": (fmap.force_sum / snapshots).tolist(),
                                 "sumForces": (run.map_force_check / snapshots).tolist(),
                                 "unmapped": fmap.unmapped_N / snapshots},
        # each roll's drive torque at the map's snapshots: from the contacts, and from the map's shear stresses
        # split into where the roll drags the bed in (driving) and where the bed drags the roll (given back)
        "map_drive_torque_Nm": {name: {k: v / m.scale for k, v in mp.drive_torque().items()}
                                for name, mp in (("fixed", run.maps[0]), ("floating", run.maps[1]))},
        "map_snapshots": fmap.snapshots, "rocks_in_scene": len(feed.rocks), "modelled_width_m": m.w,
        "width_scale": m.scale, "template": feed.template, "sample_interval_s": float(t[1] - t[0]) if len(t) > 1 else 0}}


if __name__ == "__main__":
    scene_kit.main(simulate)
