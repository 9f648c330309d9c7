"""Cone crusher section: a nutating mantle in a concave, fed with rocks that become bonded meta-particles.

Run: ``python3 cone_crusher.py RUN_DIR`` (or ``yade -n -x cone_crusher.py RUN_DIR``) with
``RUN_DIR/params.json``.  Axes: z up the main shaft, the discharge at z = 0; the section is the
sector of ``sector_angle_rad`` centred on the x axis between two low-friction side walls.

- **Chamber**: mantle and concave are surfaces of revolution of the profile files
  (crusher_chamber.read_profile; or an STL liner's rings, crusher_chamber.profile_from_stl), made of
  facets over the sector; the concave is fixed and
  carries a vertical hopper wall above it, the mantle a cone cap that sheds the feed outwards.
- **Kinematics**: the mantle is one kinematic clump of facets.  Its axis leans by the nutation
  angle (from ``throw_m``, crusher_chamber.nutation_for_throw) towards the close side, which
  turns at the eccentric frequency; the mantle is lifted until the close side setting is
  ``css_m``.  A PyRunner before NewtonIntegrator sets its angular velocity every ten steps to
  omega (e_z - a(t)) + spin a(t) at the interval's midpoint (docs/yade_notes.md), spin set or free (driven by the rocks' torque
  about the mantle axis against its inertia and a bearing drag), and puts the facets back where the gyration alone
  has them: the surface of revolution is the same at any spin, so the spin is in their angular velocity only and
  the facets, which cover the sector and a margin, stay over it.
- **Feed**: rocks (clumps of ``shape_stl``) fill the hopper and the chamber at random at the start;
  until the mantle starts to move at ``mantle_start_s`` the settling bed is topped up wherever it
  leaves room (a dense first fill).  Then rocks are fed at ``feed_rate_kg_s`` into the top layer of
  the hopper wherever it has room: above the crusher's capacity the hopper holds a standing bed
  (choke feed) that waits above the chamber.  Rocks become bonded meta-particles
  (meta_particles.replace_hosts, with the ``bond_model`` of bonds.py) ``at_time`` (every rock in the scene at
  ``replace_time_s`` and every rock fed later, the method's practice) or by ``position`` (a
  rock when its centre first drops below ``damage_level_m``, so rocks above stay cheap clumps).
- **Discharge**: pieces (clumps, or the fragments of a meta-particle: the components of its
  intact-bond graph) are weighed, sized (smallest square aperture) and removed when their
  centre falls below ``discharge_level_m``.
- **Responses**: capacity (slope of the discharged mass in the steady window), product size,
  power (-T.Omega, the particles' torque on the mantle about the pivot), mantle force and the
  hydroset pressure it means, the pressure signal's dominant frequency, bond breakage rate, the
  height where most bonds break, mass in the chamber, residence time and compressions per rock;
  the close and open side settings measured on the moving mantle.  Forces, power and capacity
  are for the whole machine (the sector's values times 2 pi / sector angle).
"""
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import bonds  # noqa: E402
import clump_templates  # noqa: E402
import crusher_chamber as cc  # noqa: E402
import meta_particles  # noqa: E402
import rock_feed  # noqa: E402
import scene_kit  # noqa: E402
from scene_kit import O, SceneFailure  # noqa: E402

import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(sys.argv[0]))
SHAPES_DIR = os.path.join(HERE, "shapes")
CHAMBERS_DIR = os.path.join(HERE, "chambers")
REPLACEMENT = ("position", "at_time")
SPIN = ("set", "free")
FEED_LAYER = 1.5  # rock spacings: the thickness of the hopper's top layer new rocks are placed in
OWED_ROCKS = 4  # the feeder holds back at most this many rocks' mass while the feed layer has no room
EVERY = 10  # steps between the mantle control's calls


def revolution_facets(points_rz, theta, material, tilt_to=None, k=None, fixed=True):
    """Facets of the surface of revolution of a profile over the azimuths ``theta`` (optionally tilted)."""
    from yade import utils

    tris = cc.revolution_triangles(points_rz, theta)
    if tilt_to is not None:
        tris = cc.tilt(tris.reshape(-1, 3), k.pivot[2], k.gamma, tilt_to).reshape(tris.shape)
    return [utils.facet([tuple(v) for v in tri], material=material, fixed=fixed, mask=scene_kit.MACHINE_MASK)
            for tri in tris]


def build_chamber(k, p, liner, side):
    """Concave, hopper, side walls (fixed) and the mantle clump (kinematic); the mantle's (clump id, member ids)."""
    from yade import utils

    margin = 0.15 * k.phi + 0.05
    theta = np.linspace(-k.phi / 2 - margin, k.phi / 2 + margin, max(4, int(p["facets_per_rad"] * (k.phi + 2 * margin))))
    top_c = k.concave[-1]
    hopper = np.array([[top_c[0], top_c[1]], [top_c[0], top_c[1] + p["hopper_height_m"]]])
    for pts in (cc.refine(k.concave, p["profile_facets"]), hopper):
        O.bodies.append(revolution_facets(pts, theta, liner))
    mantle_pts = np.vstack([cc.refine(k.mantle, p["profile_facets"]), k.mantle_capped[-1:]])  # the cap sheds rocks outwards
    facets = revolution_facets(mantle_pts, theta, liner, tilt_to=0.0, k=k, fixed=False)
    for f in facets:  # appendClumped needs mass; the clump is kinematic, so any mass will do
        f.state.mass = 1.0
        f.state.inertia = (1.0, 1.0, 1.0)
    mantle_id, members = O.bodies.appendClumped(facets)
    body = O.bodies[mantle_id]
    body.dynamic = False
    z_lo, z_hi = k.concave[0, 1] - 0.02, top_c[1] + p["hopper_height_m"]
    r_hi = float(np.max(k.concave[:, 0])) + 0.02
    for az in (-k.phi / 2, k.phi / 2):
        e = np.array([math.cos(az), math.sin(az), 0.0])
        quad = [e * 0.0 + (0, 0, z_lo), e * r_hi + (0, 0, z_lo), e * r_hi + (0, 0, z_hi), e * 0.0 + (0, 0, z_hi)]
        for tri in ((0, 1, 2), (0, 2, 3)):
            O.bodies.append(utils.facet([tuple(quad[i]) for i in tri], material=side, fixed=True,
                                        mask=scene_kit.MACHINE_MASK))
    return mantle_id, list(members)


class MantleControl:
    """Called every ``EVERY`` steps before NewtonIntegrator: the mantle's angular velocity, its spin, power and force.

    The angular velocity is set for the interval's midpoint, so holding it for the interval errs by
    O(h^3) per interval; a Python call every step cost a fifth of the stepping time (yade.timing).
    The facets cover the sector and a margin, not the whole round, so a spin must not carry them off
    (a free mantle spun to 13 rad/s turned its facets out of the sector, and the rocks fell through
    where they had been): the mantle's surface is one of revolution, the same however far it has
    spun, so each call puts the facets back where the nutation alone has them, and the spin lives in
    their velocity (what the contacts see) and in ``turned``, the angle it has turned the mantle by.
    """

    def __init__(self, k, p, mantle_id, members):
        from yade.minieigenHP import Vector3

        self.k, self.id, self.members = k, mantle_id, members
        self.spin_mode = p["mantle_spin"]
        self.spin = 2 * math.pi * p["mantle_spin_Hz"] if self.spin_mode == "set" else 0.0
        self.inertia, self.drag = p["mantle_inertia_kg_m2"], p["bearing_drag_Nm_s"]
        self.q0 = O.bodies[mantle_id].state.ori
        self.p0 = np.array(O.bodies[mantle_id].state.pos)
        self.a0 = k.axis(0.0)  # the facets were built leaning to a close side at azimuth 0
        # the per-call arithmetic on YADE's own 3-vectors: numpy's cross and norm on 3-vectors took two
        # thirds of the call's 0.36 ms (cProfile)
        self.pivot = Vector3(*k.pivot)
        self.arm0 = Vector3(*(self.p0 - k.pivot))
        self.axes = [Vector3(1.0, 0.0, 0.0), Vector3(0.0, 1.0, 0.0), Vector3(0.0, 0.0, 1.0)]
        self.turned = 0.0
        self.reset_sums()

    def nutation(self, psi):
        """The mantle's turn from its start with its close side at azimuth ``psi`` and no spin:
        R_z(psi) R_a0(-psi) (its angular velocity is then omega (e_z - a))."""
        from yade.minieigenHP import Quaternion, Vector3

        return Quaternion(Vector3(0.0, 0.0, 1.0), psi) * Quaternion(Vector3(*self.a0), -psi)

    def reset_sums(self):
        self.n, self.sums = 0, [0.0] * 5  # power, Fx, Fy, Fz, spin torque

    def axis_vector(self, psi):
        from yade.minieigenHP import Vector3

        return Vector3(*self.k.axis(psi))

    def __call__(self):
        from yade import utils

        k, st = self.k, O.bodies[self.id].state
        h = EVERY * O.dt
        moving = O.time >= k.start
        # the particles' forces of the step just computed: power, force, torque about the axis now
        w = st.angVel
        wn = w.norm()
        power = -wn * utils.sumTorques(self.members, w / wn, self.pivot) if wn > 0 else 0.0
        t_axis = utils.sumTorques(self.members, self.axis_vector(k.close_azimuth(O.time)), self.pivot)
        sample = (power, *(utils.sumForces(self.members, d) for d in self.axes), t_axis)
        self.sums = [s + x for s, x in zip(self.sums, sample)]
        self.n += 1
        if self.spin_mode == "free" and moving:  # the rocks' torque about the axis against inertia and drag
            self.spin += (t_axis / k.share - self.drag * self.spin) / self.inertia * h
        if moving:  # back to where the nutation alone has the facets (the same surface of revolution)
            turn = self.nutation(k.close_azimuth(O.time))
            st.ori = turn * self.q0
            st.pos = self.pivot + turn * self.arm0
            self.turned += self.spin * h
        a = self.axis_vector(k.close_azimuth(O.time + 0.5 * h))
        omega = (k.omega * (self.axes[2] - a) + self.spin * a) if moving else 0.0 * a
        st.angVel = omega
        st.vel = omega.cross(st.pos - self.pivot)

    def axis_now(self):
        """The mantle's axis from its actual orientation (what YADE integrated)."""
        from yade.minieigenHP import Vector3

        q = O.bodies[self.id].state.ori * self.q0.conjugate()
        v = q * Vector3(*self.a0)
        return np.array([v[0], v[1], v[2]])

    def drift(self, psi):
        """How far (rad) the facets have turned about the mantle's axis from where the nutation alone has them,
        from their actual orientation: at most one control interval's spin.

        Without spin the turn is R = R_z(psi) R_a0(-psi); with a spin sigma it is R_z(psi) R_a0(sigma - psi),
        so R_z(-psi) R turns a vector normal to a0 by sigma - psi about a0.
        """
        from yade.minieigenHP import Vector3

        q = O.bodies[self.id].state.ori * self.q0.conjugate()
        u0 = np.array([0.0, 1.0, 0.0])  # normal to a0, which lies in the x-z plane
        v = q * Vector3(*u0)
        c, s = math.cos(-psi), math.sin(-psi)
        v = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])
        turn = math.atan2(float(np.cross(u0, v) @ self.a0), float(u0 @ v))
        return math.remainder(turn + psi, 2 * math.pi)

    def facet_spin(self):
        """The spin (rad/s) a mantle facet turns with in YADE: its angular velocity (which, with its velocity,
        the contacts see) about the axis, less the gyration's."""
        a = self.axis_now()
        w = np.array(O.bodies[self.members[0]].state.angVel)
        gyration = self.k.omega * (a[2] - 1.0) if O.time >= self.k.start else 0.0  # omega (e_z - a) . a
        return float(w @ a - gyration)

    def means(self):
        out = np.array(self.sums) / max(self.n, 1)
        self.reset_sums()
        return out


def in_sector(c, r, k, z_lo, z_hi, inner, outer, margin):
    """Whether a ball of radius r at c lies in the sector, between the heights, outside the ``inner``
    and inside the ``outer`` (r, z) polylines and at least r (+ ``margin`` from the inner one) from
    both: the distance is the profile's normal one, so a ball fits a sloping liner too."""
    az = math.atan2(c[1], c[0])
    rad = math.hypot(c[0], c[1])
    if abs(az) > k.phi / 2 or not (z_lo + r < c[2] < z_hi - r):
        return False
    if rad * math.sin(k.phi / 2 - abs(az)) < r:  # clear of the side walls
        return False
    here = np.array([[rad, c[2]]])
    if not np.interp(c[2], inner[:, 1], inner[:, 0], right=0.0) < rad < np.interp(c[2], outer[:, 1], outer[:, 0]):
        return False
    return (cc.distance_to_polyline(here, inner)[0] > r + margin and cc.distance_to_polyline(here, outer)[0] > r)


def pieces_of(feed, key, intact):
    """The rock's pieces: one for a clump, the intact-bond components for a meta-particle (index lists)."""
    _, members = feed.rocks[key]
    if key not in feed.meta_bonds:
        return [list(members)]
    index = {b: n for n, b in enumerate(members)}
    edges = [(index[a], index[b]) for a, b in intact if a in index and b in index]
    labels = meta_particles.components(len(members), edges)
    return [[members[n] for n in np.flatnonzero(labels == lab)] for lab in np.unique(labels)]


def remove_leaks(feed, outside):
    """Erase the rock spheres that got through a liner or wall (``outside(centre, radius)``); their mass (kg).

    A kinematic mantle presses as hard as it must: a fragment jammed at the close side can be pushed
    through the facets, and then nothing holds it.  Such spheres are counted, not left to fly about.
    """
    lost = 0.0
    for key in list(feed.rocks):
        mass, members = feed.rocks[key]
        bodies = [(j, O.bodies[j]) for j in members]
        out = [j for j, b in bodies if outside(b.state.pos, b.shape.radius)]
        if not out:
            continue
        if key not in feed.meta_bonds:  # a clump goes whole
            lost += mass
            feed.erase(key)
            continue
        gone = sum(O.bodies[j].state.mass for j in out)
        for j in out:
            O.bodies.erase(j)
        lost += gone
        left = [j for j in members if j not in out]
        if left:
            feed.rocks[key] = (mass - gone, left)
        else:
            feed.rocks.pop(key)
    return lost


def sphere_state(ids):
    c = np.array([[O.bodies[i].state.pos[a] for a in range(3)] for i in ids])
    r = np.array([O.bodies[i].shape.radius for i in ids])
    m = np.array([O.bodies[i].state.mass for i in ids])
    return c, r, m


# the machine series, one row per sample: whole-machine values (the sector's times 2 pi / sector angle)
MACHINE_COLUMNS = ("time_s", "discharged_mass_kg", "fed_mass_kg", "chamber_mass_kg", "intact_bonds", "broken_bonds",
                   "power_W", "force_x_N", "force_y_N", "hydroset_force_N", "spin_rad_s", "close_azimuth_rad",
                   "spheres", "hopper_full", "spin_torque_Nm")
# the mantle's motion as YADE integrated it, against the set kinematics
KINEMATICS_COLUMNS = ("time_s", "axis_error_rad", "tilt_rad", "lean_azimuth_rad", "spin_angle_rad",
                      "facet_drift_rad", "facet_spin_rad_s")


class Regions:
    """Where rocks are placed (the chamber and hopper at the first fill, the hopper's top layer after it) and
    where a sphere has got out (inside the mantle, beyond the concave, past a side wall, above the hopper)."""

    def __init__(self, k, p, spacing):
        self.k = k
        self.z_top = float(k.concave[-1, 1])
        self.z_hop = self.z_top + p["hopper_height_m"]
        self.inner = cc.refine(k.mantle_capped, 40)
        # the concave, then the hopper wall
        self.outer = np.vstack([cc.refine(k.concave, 40), (k.concave[-1, 0], self.z_hop + 1.0)])
        self.tilt_margin = k.gamma * k.pivot[2]  # how far the leaning mantle reaches beyond its profile
        r_out = float(np.max(k.concave[:, 0]))
        half = r_out * math.sin(k.phi / 2)
        self.box = ((0.0, -half, float(k.mantle[0, 1])), (r_out, half, self.z_hop))
        # a fragment squeezed out under the concave's bottom edge flies outwards until it falls below the
        # discharge level: half a metre of room round the chamber (5 cm aborted two of fifteen runs)
        self.health_box = ((-r_out - 0.5, -r_out - 0.5, k.concave[0, 1] - 0.5),
                           (r_out + 0.5, r_out + 0.5, self.z_hop + 0.5))
        # the feed layer: the hopper's top FEED_LAYER rock spacings; the bed below it is the choke-fed store
        self.z_feed = self.z_hop - FEED_LAYER * spacing
        if self.z_feed <= self.z_top:
            raise SceneFailure("bad_params", "hopper_height_m %.3g is less than the feed layer: it must exceed %.3g m"
                               % (p["hopper_height_m"], FEED_LAYER * spacing))
        self.leaks = {"inside_mantle": 0, "beyond_concave": 0, "past_side_wall": 0, "above_hopper": 0}
        self.leak_log = []  # the first leaks: where, when, centre

    def chamber(self, c, r):
        return in_sector(c, r, self.k, self.k.mantle[0, 1], self.z_hop, self.inner, self.outer, self.tilt_margin)

    def hopper(self, c, r):
        return in_sector(c, r, self.k, self.z_feed, self.z_hop, self.inner, self.outer, self.tilt_margin)

    def mantle_foot(self, z):
        """The leaning mantle's radius at height z, on its far side (where a sphere inside it is surely in)."""
        k = self.k
        return float(np.interp(z, k.mantle_capped[:, 1], k.mantle_capped[:, 0], left=np.nan, right=0.0)) \
            - k.gamma * (k.pivot[2] - z)

    def leaked(self, c, r):
        """Through a liner or a wall: surely inside the mantle, beyond the concave or hopper, a side wall or the top."""
        k = self.k
        rad, az = math.hypot(c[0], c[1]), abs(math.atan2(c[1], c[0]))
        r_conc = float(np.interp(min(max(c[2], k.concave[0, 1]), self.z_top), k.concave[:, 1], k.concave[:, 0]))
        where = [k.mantle[0, 1] < c[2] and rad < self.mantle_foot(c[2]) - r,
                 rad > r_conc + r and c[2] > k.concave[0, 1],
                 az > k.phi / 2 and rad * math.sin(az - k.phi / 2) > r, c[2] > self.z_hop + 0.02]
        for name, hit in zip(self.leaks, where):
            if hit:
                self.leaks[name] += 1
                if len(self.leak_log) < 30:
                    self.leak_log.append((name, round(O.time, 4), [round(float(v), 4) for v in c]))
                return True
        return False


def materials(p):
    """The rock, liner and side-wall materials (the modulus and bond strengths divided by
    ``modulus_reduction``: the same strain to break), the unbonded contact law and the bond model."""
    from yade.wrapper import FrictMat, Ip2_FrictMat_FrictMat_MindlinPhys, MatchMaker

    mu = math.atan
    soft = p["modulus_reduction"]
    E, nu, strength = p["young_modulus_Pa"] / soft, p["poisson_ratio"], p["bond_tensile_strength_Pa"] / soft
    rock = O.materials.append(FrictMat(young=E, poisson=nu, density=p["density_kg_m3"],
                                       frictionAngle=mu(p["friction_coefficient"])))
    liner = O.materials.append(scene_kit.machine_material(E, nu, p["wall_friction_coefficient"]))
    side = O.materials.append(scene_kit.machine_material(E, nu, p["side_wall_friction_coefficient"]))
    e = p["restitution"]
    mindlin = Ip2_FrictMat_FrictMat_MindlinPhys(en=MatchMaker(algo="val", val=e), es=MatchMaker(algo="val", val=e))
    bonder = bonds.Bonder(p["bond_model"], rock, E, p["stiffness_ratio"], mu(p["friction_coefficient"]),
                          p["density_kg_m3"], strength, p["bond_shear_ratio"] * strength, p["interaction_range"],
                          p["bond_radius_ratio"])
    return rock, liner, side, mindlin, bonder


def engines(bonder, mindlin, r_min):
    """Collider, contacts (bonds, then Hertz-Mindlin), the mantle's control before the integrator, no damping."""
    from yade.wrapper import (Bo1_Facet_Aabb, ForceResetter, Ig2_Facet_Sphere_ScGeom, InsertionSortCollider,
                              InteractionLoop, Law2_ScGeom_MindlinPhys_Mindlin, NewtonIntegrator, PyRunner)

    return [
        ForceResetter(),
        InsertionSortCollider([bonder.aabb, Bo1_Facet_Aabb()], verletDist=0.2 * r_min,
                              avoidSelfInteractionMask=scene_kit.MACHINE_PARTS_APART),
        InteractionLoop([bonder.ig2, Ig2_Facet_Sphere_ScGeom()], bonder.ip2s + [mindlin],
                        bonder.laws + [Law2_ScGeom_MindlinPhys_Mindlin()]),
        PyRunner(command="cone_mantle_control()", iterPeriod=EVERY, initRun=True),
        bonder.engine(),
        NewtonIntegrator(damping=0.0, gravity=(0, 0, -9.81)),
    ]


class CrusherRun:
    """The crusher running: rocks made breakable, pieces discharged, the hopper kept fed, the machine sampled."""

    def __init__(self, p, k, feed, bonder, control, regions):
        self.p, self.k, self.feed, self.bonder, self.control, self.regions = p, k, feed, bonder, control, regions
        self.entered, self.replaced_at, self.residence = {}, set(), []
        self.discharged_mass, self.product = 0.0, []  # product: (time, mass, size, bonded) per discharged piece
        self.bonds_made, self.owed, self.lost_mass, self.max_spheres = 0, 0.0, 0.0, 0
        self.machine, self.kinematics = [], []  # rows of MACHINE_COLUMNS, KINEMATICS_COLUMNS
        # then the first fill is breakable
        self.replaced_all = p["replacement"] == "at_time" and p["replace_time_s"] <= 0
        self.rock_mass = p["density_kg_m3"] * math.pi / 6 * p["size_m"] ** 3  # size_m: equivalent-volume diameter

    def first_fill(self):
        r = self.regions
        self.feed.fill(r.chamber, r.box[0], r.box[1], (0, 0, -self.p["fill_speed_m_s"]), float(self.replaced_all),
                       tries=400)

    def run(self, sample_steps):
        """Step to ``max_time_s``; the wall-clock seconds after the mantle started (the replacement modes
        differ most there)."""
        moving_since = None
        while O.time < self.p["max_time_s"]:
            if moving_since is None and O.time >= self.k.start:
                moving_since = time.perf_counter()
            scene_kit.advance(sample_steps)
            self.lost_mass += remove_leaks(self.feed, self.regions.leaked)
            keys, pos, speed = self.feed.positions()
            if len(pos) and not (np.all(np.isfinite(pos)) and np.all(np.isfinite(speed))):
                raise SceneFailure("exploded", "a rock has a non-finite position or velocity at step %d" % O.iter)
            keys, pos = self.make_breakable(keys, pos)
            self.discharge(keys, pos)
            full = self.keep_fed(sample_steps)
            self.sample(full)
            if O.iter % 500 < sample_steps:
                scene_kit.check_health(self.regions.health_box[0], self.regions.health_box[1], self.p["max_speed_m_s"])
        return time.perf_counter() - moving_since if moving_since else 0.0

    def make_breakable(self, keys, pos):
        """Replacement: every rock at one time, or each rock as it enters the damage domain."""
        p, feed = self.p, self.feed
        if p["replacement"] == "at_time":
            due = keys if (not self.replaced_all and O.time >= p["replace_time_s"]) else []
            self.replaced_all = self.replaced_all or bool(due)
        else:
            due = [key for key, c in zip(keys, pos) if c[2] < p["damage_level_m"] and key not in feed.meta_bonds]
        if not due:
            return keys, pos
        renamed = feed.make_breakable(due)
        for old, new in renamed.items():
            if old in self.entered:
                self.entered[new] = self.entered.pop(old)
            self.replaced_at.add(new)
        self.bonds_made += sum(feed.meta_bonds[n][1] for n in renamed.values())
        keys, pos, _ = feed.positions()
        return keys, pos

    def discharge(self, keys, pos):
        """Entry into the chamber; the pieces below the discharge level weighed, sized and removed."""
        feed, z_out = self.feed, self.p["discharge_level_m"]
        for key, c in zip(keys, pos):
            if c[2] < self.regions.z_top and key not in self.entered:
                self.entered[key] = O.time
        intact = None  # the intact bonds, read once a piece may be discharged
        for key, c in zip(keys, pos):
            _, ms = feed.rocks[key]
            bonded = key in feed.meta_bonds
            lowest = min(O.bodies[j].state.pos[2] for j in ms) if bonded else c[2]
            if lowest >= z_out:
                continue
            left = []
            intact = self.bonder.intact() if intact is None else intact
            for piece in pieces_of(feed, key, intact):
                centres, radii, masses = sphere_state(piece)
                if centres[:, 2].mean() >= z_out and bonded:
                    left += piece
                    continue
                size = meta_particles.sieve_size(meta_particles.principal_dimensions(centres, radii))
                mass = float(masses.sum()) if bonded else feed.rocks[key][0]
                self.product.append((O.time, mass, size, bonded))
                self.discharged_mass += mass
                if key in self.entered:
                    self.residence.append(O.time - self.entered[key])
                if bonded:
                    for j in piece:
                        O.bodies.erase(j)
            if not bonded:
                feed.erase(key)
            elif left:
                feed.rocks[key] = (sum(O.bodies[j].state.mass for j in left), left)
            else:
                feed.rocks.pop(key)

    def keep_fed(self, sample_steps):
        """The first fill: while the mantle stands still, the chamber and hopper get a rock wherever the settling
        bed leaves room (a dense start, as if choke fed before the crusher started); then the feed comes at the
        set rate into the hopper's top layer where there is room: when the room, not the rate, limits it, the
        hopper keeps a standing bed (choke feed).  Whether the hopper is full."""
        p, k, r, feed = self.p, self.k, self.regions, self.feed
        self.owed = min(self.owed + p["feed_rate_kg_s"] * k.share * sample_steps * O.dt, OWED_ROCKS * self.rock_mass)
        full = O.time < k.start
        if full:
            feed.fill(r.chamber, r.box[0], r.box[1], (0, 0, -p["fill_speed_m_s"]), float(self.replaced_all), tries=40,
                      clear_of_rocks=True)
            self.owed = 0.0
        elif self.owed > self.rock_mass:
            before = feed.fed_mass
            feed.fill(r.hopper, (r.box[0][0], r.box[0][1], r.z_feed), r.box[1], (0, 0, -0.5), float(self.replaced_all),
                      self.owed, tries=30, clear_of_rocks=True)
            self.owed -= feed.fed_mass - before
            full = self.owed > self.rock_mass
        return full

    def sample(self, full):
        """One row of the machine and kinematics series."""
        k, feed, control = self.k, self.feed, self.control
        keys, pos, _ = feed.positions()
        means = control.means()
        in_chamber = sum(feed.rocks[key][0] for key, c in zip(keys, pos) if k.mantle[0, 1] <= c[2] < self.regions.z_top)
        spheres = sum(len(v[1]) for v in feed.rocks.values())
        self.max_spheres = max(self.max_spheres, spheres)
        psi = k.close_azimuth(O.time)
        s = k.share
        self.machine.append((O.time, self.discharged_mass / s, feed.fed_mass / s, in_chamber / s, len(self.bonder.bonds),
                             len(self.bonder.events), means[0] / s, means[1] / s, means[2] / s, -means[3] / s,
                             control.spin, math.remainder(psi, 2 * math.pi), spheres, float(full), means[4] / s))
        a_now, a_want = control.axis_now(), k.axis(psi)
        self.kinematics.append((O.time, float(np.arccos(np.clip(a_now @ a_want, -1, 1))),
                                float(np.arccos(np.clip(a_now[2], -1, 1))), math.atan2(-a_now[1], -a_now[0]),
                                control.turned, control.drift(psi), control.facet_spin()))


def simulate(ctx):
    import __main__

    p = ctx.params
    for name, allowed in (("replacement", REPLACEMENT), ("mantle_spin", SPIN)):
        if p[name] not in allowed:
            raise SceneFailure("bad_params", "%s must be one of %s" % (name, allowed))
    scene_kit.check_steady_window(p)
    try:
        k = cc.Kinematics(p, CHAMBERS_DIR)
    except cc.ChamberError as exc:
        raise SceneFailure("bad_params", str(exc))
    rng = np.random.default_rng(ctx.seed)
    with ctx.timer("templates_s"):
        template = clump_templates.scene_template(p["shape_stl"], p["clump_spheres"], SHAPES_DIR)
    with ctx.timer("packing_cell_s"):  # before anything else: the packing cell is built in a reset scene
        cell = meta_particles.periodic_cell(p["sphere_radius_m"], 1.0, 0.0, 0.2, int(p["cell_spheres"]), ctx.seed)
    rock, liner, side, mindlin, bonder = materials(p)
    feed = rock_feed.Feed(p, template, O.materials[rock], rng, (cell, bonder), one_by_one=True)
    with ctx.timer("build_s"):
        mantle_id, members = build_chamber(k, p, O.materials[liner], O.materials[side])
    control = __main__.cone_mantle_control = MantleControl(k, p, mantle_id, members)
    r_min = min(float(np.min(cell[1])), float(np.min(template["radii"])) * p["size_m"] * (1 - p["size_spread"]))
    O.engines = engines(bonder, mindlin, r_min)
    O.dt = p["timestep_safety"] * r_min * math.sqrt(p["density_kg_m3"] / O.materials[rock].young)
    run = CrusherRun(p, k, feed, bonder, control, Regions(k, p, feed.spacing))
    with ctx.timer("build_s"):
        run.first_fill()
    with ctx.timer("stepping_s"):
        moving_s = run.run(max(1, int(round(p["sample_interval_s"] / O.dt))))
    bonder.check()
    out = respond(ctx, run)
    out["diagnostics"]["leaked_spheres"] = run.regions.leaks
    out["diagnostics"]["stepping_after_mantle_start_s"] = moving_s
    # what YADE was given after modulus_reduction: the rock's contact modulus and the bonds' strength
    out["diagnostics"]["rock_young_modulus_Pa"] = O.materials[rock].young
    out["diagnostics"]["bond_tensile_strength_Pa"] = bonder.strengths[0]
    out["diagnostics"]["first_leaks"] = run.regions.leak_log
    return out


def steady_window(t, p):
    """The steady window: a whole number of eccentric cycles ending at the last sample (the mantle loads and
    unloads the bed once per cycle, and a part cycle weighs one of the two); (start time, cycles, samples in it)."""
    cycles = int(math.floor((t[-1] - p["steady_start_s"]) * p["eccentric_frequency_Hz"] + 1e-9))
    start = t[-1] - cycles / p["eccentric_frequency_Hz"] if cycles >= 1 else p["steady_start_s"]
    return start, cycles, scene_kit.steady_samples(t, start, p)


def breakage_level(break_z, start, k):
    """Histogram of the heights bonds broke at in the window (all of them if none did) and its mode (m)."""
    zb = np.array([z for tb, z in break_z if tb >= start] or [z for _, z in break_z])
    edges = np.linspace(k.concave[0, 1], k.concave[-1, 1], 16)
    if not len(zb):
        return np.zeros(15), edges, float("nan")
    hist, edges = np.histogram(zb, bins=edges)
    return hist, edges, float(0.5 * (edges[np.argmax(hist)] + edges[np.argmax(hist) + 1]))


def load_responses(m, t, steady, cycles, k, p):
    """Power, the mantle's force and hydroset pressure with its dominant frequency, over the steady window."""
    power = m["power_W"][steady]
    fz = m["hydroset_force_N"][steady]
    area = p["hydroset_area_m2"]
    moving = t >= k.start + 1.0 / p["eccentric_frequency_Hz"] * 0.25
    freq = cc.dominant_frequency(t[moving], m["hydroset_force_N"][moving])
    forces = np.column_stack([m["force_x_N"][steady], m["force_y_N"][steady], fz])
    return {
        "power_W": float(power.mean()),
        # standard errors from the scatter between the window's eccentric cycles (nan with fewer than two)
        "power_se_W": scene_kit.batch_standard_error(power, cycles),
        "hydroset_pressure_se_Pa": scene_kit.batch_standard_error(fz, cycles) / area,
        "mantle_force_N": float(np.mean(np.linalg.norm(forces, axis=1))),
        "mantle_vertical_force_N": float(fz.mean()),
        "hydroset_pressure_Pa": float(fz.mean()) / area, "hydroset_pressure_max_Pa": float(fz.max()) / area,
        "pressure_frequency_Hz": freq, "pressure_frequency_ratio": freq / p["eccentric_frequency_Hz"],
        "mass_in_chamber_kg": float(m["chamber_mass_kg"][steady].mean()),
        "choke_fed_fraction": float(m["hopper_full"][steady].mean()),
    }


def sizes_and_masses(pieces):
    """(sizes, masses) of discharged pieces (time, mass, size, bonded) as arrays."""
    return np.array([x[2] for x in pieces]), np.array([x[1] for x in pieces])


def product_responses(pieces, css_m):
    """P50, P80, the share finer than the CSS and the share still bonded, by mass of the discharged pieces."""
    sizes, masses = sizes_and_masses(pieces)
    bonded = np.array([x[3] for x in pieces], bool)
    share = (lambda mask: float(masses[mask].sum() / masses.sum())) if len(masses) else (lambda mask: float("nan"))
    return {"product_p50_m": cc.mass_percentile(sizes, masses, 0.5), "product_p80_m": cc.mass_percentile(sizes, masses, 0.8),
            "product_passing_css": share(sizes <= css_m), "product_bonded_fraction": share(bonded)}


def gap_responses(k, kin):
    """The close and open side settings of the kinematics, and of the mantle YADE moved (its measured tilt)."""
    close, open_ = k.gaps(0.0)
    after = kin["time_s"] >= k.start
    gamma_meas = float(np.median(kin["tilt_rad"][after])) if np.any(after) else k.gamma
    css_meas, oss_meas = k.gaps(0.0, gamma_meas)
    return {"css_kinematic_m": close, "oss_kinematic_m": open_, "css_measured_m": css_meas, "oss_measured_m": oss_meas,
            "nutation_angle_rad": k.gamma, "mantle_lift_m": k.lift}, gamma_meas


def product_series(ctx, run, pieces, p):
    """The product's passing curve, every discharged piece (runs can be pooled into one product)."""
    sizes, masses = sizes_and_masses(pieces)
    sieves = np.geomspace(max(p["sphere_radius_m"], 1e-4), 2 * p["size_m"] * (1 + p["size_spread"]), 12)
    passing = [float(masses[sizes <= s].sum() / masses.sum()) if len(masses) else float("nan") for s in sieves]
    ctx.add_series("product_psd", ["sieve_m", "passing"], list(zip(sieves.tolist(), passing)))
    ctx.add_series("product_pieces", ["time_s", "mass_kg", "size_m", "bonded"],
                   [[tb, mass, size, float(bonded)] for tb, mass, size, bonded in run.product])


def respond(ctx, run):
    """Steady-window responses and the series."""
    p, k, feed = run.p, run.k, run.feed
    m = dict(zip(MACHINE_COLUMNS, np.array(run.machine).T))
    kin = dict(zip(KINEMATICS_COLUMNS, np.array(run.kinematics).reshape(-1, len(KINEMATICS_COLUMNS)).T))
    t = m["time_s"]
    start, cycles, steady = steady_window(t, p)
    ts = t[steady]
    capacity = cc.slope(ts, m["discharged_mass_kg"][steady])
    pieces = [x for x in run.product if x[0] >= start] or run.product  # discharged in the window
    break_z = [(tb, z) for tb, _, _, z, _ in run.bonder.events]  # when and at which height each bond broke
    hist, edges, level = breakage_level(break_z, start, k)
    gaps, gamma_meas = gap_responses(k, kin)
    res = float(np.mean(run.residence)) if run.residence else float("nan")
    responses = {
        "mass_flow_kg_s": capacity, "throughput_t_h": capacity * 3.6,
        "mass_flow_se_kg_s": scene_kit.batch_standard_error(m["discharged_mass_kg"][steady], cycles, ts),
        "steady_window_start_s": float(ts[0]), "steady_window_end_s": float(ts[-1]),
        "steady_cycles": float(cycles), "simulated_time_s": float(O.time),
        **product_responses(pieces, p["css_m"]), **load_responses(m, t, steady, cycles, k, p), **gaps,
        # new bonds come in with every replaced rock, so the rate is the slope of the bonds broken so far
        "bond_breakage_rate_1_s": cc.slope(ts, m["broken_bonds"][steady]),
        "broken_bond_fraction": float(len(break_z)) / run.bonds_made if run.bonds_made else float("nan"),
        "compression_level_m": level,
        "residence_time_s": res, "compressions_per_rock": res * p["eccentric_frequency_Hz"],
        "mantle_spin_Hz": float(m["spin_rad_s"][-1]) / (2 * math.pi),
        "replaced_rocks": float(len(run.replaced_at)), "too_small_rocks": float(len(feed.too_small)),
        "meta_solid_fraction": float(np.mean(feed.solid_fractions)) if feed.solid_fractions else float("nan"),
        "max_spheres": float(run.max_spheres),
        "discharged_pieces": float(len(run.product)),
        "lost_mass_fraction": run.lost_mass / feed.fed_mass if feed.fed_mass else 0.0,
        "mass_balance_error": rock_feed.mass_balance_error(feed.fed_mass, feed.mass_in_scene(),
                                                           run.discharged_mass + run.lost_mass),
    }
    responses["specific_energy_J_kg"] = responses["power_W"] / capacity if capacity > 0 else float("nan")
    ctx.add_series("machine", list(MACHINE_COLUMNS), np.array(run.machine).tolist())
    product_series(ctx, run, pieces, p)
    ctx.add_series("breakage_level", ["z_m", "broken_bonds"], list(zip((0.5 * (edges[1:] + edges[:-1])).tolist(),
                                                                     hist.tolist())))
    ctx.add_series("kinematics", list(KINEMATICS_COLUMNS), np.array(run.kinematics).tolist())
    return {"responses": responses,
            "diagnostics": {"steps": O.iter, "dt_s": O.dt, "rocks_left": len(feed.rocks), "fed_mass_kg": feed.fed_mass,
                            "sector_share": k.share,
                            "axis_error_max_rad": float(kin["axis_error_rad"].max()) if len(run.kinematics) else None,
                            "measured_tilt_rad": gamma_meas}}


if __name__ == "__main__":
    scene_kit.main(simulate)
