"""Bond models of bonded-particle rock, and what a sphere pair becomes once its bond breaks.

Two models, chosen per scene by the ``bond_model`` parameter (``BOND_MODELS``):

``jcfpm``
    YADE's ``JCFpmMat`` + ``Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM``: a
    normal and a shear spring, no moment.  Breaks in tension at F_n > sigma_t A
    and in shear at |F_s| > tau_s A + F_n tan(phi), A = pi min(R1, R2)^2.

``moment``
    A parallel-bond-style bond (Potyondy & Cundall 2004, Int. J. Rock Mech. Min.
    Sci. 41, 1329) on YADE's ``CohFrictMat`` with ``momentRotationLaw``,
    ``Ig2_Sphere_Sphere_ScGeom6D``, ``Ip2_CohFrictMat_CohFrictMat_CohFrictPhys``
    and ``Law2_ScGeom6D_CohFrictPhys_CohesionMoment``.  The bond is a cylinder of
    radius R_b = ``bond_radius_ratio`` x min(R1, R2) between the centres, of
    area A = pi R_b^2, second moment I = pi R_b^4 / 4 and polar moment
    J = pi R_b^4 / 2.  Its springs are those of a beam of that section:

        k_n = 2 E R1 R2 / (R1 + R2)       (as JCFpm's, so E means the same in both)
        k_s = ``stiffness_ratio`` k_n
        k_b = k_n I / A = k_n R_b^2 / 4    (bending, N m/rad)
        k_t = k_s J / A = k_s R_b^2 / 2    (twisting, N m/rad)

    It fails on the combined stresses at its rim:

        tension  when  F_n/A + |M_b| R_b / I  >  sigma_t   (F_n tensile positive)
        shear    when  |F_s|/A + |M_t| R_b / J  >  tau_s

    YADE 2023.02's ``CohFrictPhys`` breaks on force alone: its adhesions are set
    to sigma_t A and tau_s A (with ``cohesionDisablesFriction``), so a pure pull
    or a pure shear breaks in the law itself at every step; the moment terms are
    checked by ``Bonder.check`` every ``check_steps`` steps (a ``PyRunner``;
    ~2.4 us per bond per check measured here, so 20 steps cost ~0.12 us per
    bond and step against ~0.6 us of the law's own stepping).  A bond starts
    stress-free whatever the gap between its spheres: the bonding step runs at
    1e-12 of the time step (nothing moves; at dt = 0 the spheres touching a wall
    came out NaN) and the bond's plastic normal displacement ``unp`` is set to
    the gap.

After a bond breaks, in both models, the pair is erased at the next check; if
the two spheres touch, or touch again later, they meet as a frictional
Hertz-Mindlin contact of the scene's contact material (``Ip2_FrictMat_FrictMat_
MindlinPhys`` with a restitution coefficient: viscous damping), like the
unbonded rocks of the flow device.  Every sphere is switched to that material
right after its bonding step, so nothing bonds again.

Grains (``clump_grains``): with ``grain_spheres`` > 1 a scene clumps touching spheres
into rigid grains before the bonding step, so that bonds join grains only and a
crack runs round them (a clumped-particle rock); a grain never splits.

Bonds join spheres of one cluster only (a rock, a disc): each cluster gets its
own bonding material for its one bonding step (JCFpm bonds only equal ``type``;
moment bonds between two clusters of one batch are erased after the step), and
never a wall or a facet.  A break's mode is the law's counter for JCFpm; for the
moment bond it is the criterion that failed, and a bond the law broke counts as
tension when the pair lost contact and as shear when it stayed in contact.
"""
import math
import time

import numpy as np
from scipy.special import gamma

BOND_MODELS = ("jcfpm", "moment")
DISTRIBUTIONS = ("equal", "weibull", "normal")
CHECK_STEPS = 20  # steps between two checks of the bonds loaded to WATCH of their strength or more
FULL_EVERY = 5  # every 5th check looks at every bond
WATCH = 0.3
HUGE = 1e30  # strength during the bonding step, before the bond's own strength is set


def weibull_modulus_for_cv(cv):
    """Weibull shape m whose distribution has coefficient of variation ``cv`` (bisection on ln m)."""
    def cv_of(m):
        g1, g2 = gamma(1 + 1 / m), gamma(1 + 2 / m)
        return math.sqrt(g2 / g1 ** 2 - 1)

    lo, hi = math.log(0.2), math.log(200.0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if cv_of(math.exp(mid)) > cv:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


def strength_factors(n, distribution, cv, rng):
    """Per-bond strength multipliers of mean 1: equal, Weibull or normal (truncated at 0.05) with the given cv."""
    if distribution not in DISTRIBUTIONS:
        raise ValueError("bond strength distribution must be one of %s, got %r" % (DISTRIBUTIONS, distribution))
    if distribution == "equal" or cv <= 0:
        return np.ones(n)
    if distribution == "weibull":
        m = weibull_modulus_for_cv(cv)
        return rng.weibull(m, n) / gamma(1 + 1 / m)
    return np.maximum(rng.normal(1.0, cv, n), 0.05)


def bond_section(r1, r2, bond_radius_ratio):
    """(R_b, A, I, J) of the bond cylinder between spheres of radii r1 and r2 (m, m^2, m^4, m^4)."""
    rb = bond_radius_ratio * min(r1, r2)
    area = math.pi * rb * rb
    return rb, area, 0.25 * area * rb * rb, 0.5 * area * rb * rb


def tension_share(tension_breaks, shear_breaks):
    """The share of the broken bonds that broke in tension, with half a break added to each mode (the
    Haldane-Anscombe estimate): inside (0, 1) even when every bond broke one way, so that a logit surrogate
    can fit it where the strength ratio drives it to one end; the half is < 0.05 % of a specimen's ~1,000
    breaks."""
    return (tension_breaks + 0.5) / (tension_breaks + shear_breaks + 1.0)


def hertz_mindlin(restitution):
    """The contact of unbonded spheres: (Ip2, Law2) of Hertz-Mindlin with viscous damping from ``restitution``."""
    from yade.wrapper import Ip2_FrictMat_FrictMat_MindlinPhys, Law2_ScGeom_MindlinPhys_Mindlin, MatchMaker

    e = MatchMaker(algo="val", val=restitution)
    return Ip2_FrictMat_FrictMat_MindlinPhys(en=e, es=e), Law2_ScGeom_MindlinPhys_Mindlin()


def clump_grains(bodies, size, rng, exclude=()):
    """Clump touching spheres of ``bodies`` into rigid grains of up to ``size`` (YADE clumps, a clumped-particle
    rock: Cho, Martin & Sego 2007, Int. J. Rock Mech. Min. Sci. 44, 997); returns each grain's member ids.

    Call it before the bonding step: the collider never pairs two members of one clump, so bonds join
    grains only and a crack runs round the grains.  The ``exclude`` ids (grips) stay single spheres.
    """
    import meta_particles
    from scene_kit import O

    if size <= 1:
        return []
    movable = [k for k, b in enumerate(bodies) if b.id not in exclude]
    centres = [tuple(b.state.pos) for b in bodies]
    radii = [b.shape.radius for b in bodies]
    out = []
    for grain in meta_particles.grains(centres, radii, size, movable, rng):
        if len(grain) > 1:
            ids = [bodies[k].id for k in grain]
            O.bodies.clump(ids)
            out.append(ids)
    return out


def grain_edges(grains):
    """Pairs that tie each grain's members together (for the fragments: a grain never splits)."""
    return [(grain[0], i) for grain in grains for i in grain[1:]]


def moving_bodies(bodies, grains):
    """The bodies that carry ``bodies``' motion: the spheres in no grain and the grains' clumps."""
    from scene_kit import O

    members = {i for grain in grains for i in grain}
    return [b for b in bodies if b.id not in members] + [O.bodies[O.bodies[g[0]].clumpId] for g in grains]


class Bonder:
    """Bonds new clusters of spheres, each to itself only, and breaks and unbonds them as they load.

    The scene puts ``aabb`` in its collider, ``ig2`` in its sphere-sphere
    geometry functors, ``ip2s``/``laws`` before its Hertz-Mindlin functors and
    ``engine()`` in its engines.  ``contact_material`` is the id of the
    ``FrictMat`` the spheres take after bonding.  Strengths are stresses (Pa).
    """

    def __init__(self, model, contact_material, young, stiffness_ratio, friction_angle, density,
                 tensile_strength, shear_strength, interaction_range, bond_radius_ratio=1.0,
                 check_steps=CHECK_STEPS):
        import __main__
        import scene_kit
        from yade.wrapper import (Bo1_Sphere_Aabb, CohFrictPhys, Ig2_Sphere_Sphere_ScGeom, Ig2_Sphere_Sphere_ScGeom6D,
                                  Ip2_CohFrictMat_CohFrictMat_CohFrictPhys, Ip2_JCFpmMat_JCFpmMat_JCFpmPhys, JCFpmPhys,
                                  Law2_ScGeom6D_CohFrictPhys_CohesionMoment,
                                  Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM)

        if model not in BOND_MODELS:
            raise ValueError("bond_model must be one of %s, got %r" % (BOND_MODELS, model))
        self.O = scene_kit.O
        self.model = model
        self.contact_material = contact_material
        self.range = interaction_range
        self.radius_ratio = bond_radius_ratio
        self.check_steps = int(check_steps)
        self.strengths = (tensile_strength, shear_strength)
        self.props = dict(young=young, poisson=stiffness_ratio, frictionAngle=friction_angle, density=density)
        self.aabb = Bo1_Sphere_Aabb()
        if model == "jcfpm":
            self.ig2 = Ig2_Sphere_Sphere_ScGeom()
            self.ip2 = Ip2_JCFpmMat_JCFpmMat_JCFpmPhys(cohesiveTresholdIteration=0)  # no bond outside bond()
            self.law = Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM()
        else:
            self.ig2 = Ig2_Sphere_Sphere_ScGeom6D()
            self.ip2 = Ip2_CohFrictMat_CohFrictMat_CohFrictPhys()
            self.law = Law2_ScGeom6D_CohFrictPhys_CohesionMoment()
        self.ip2s, self.laws = [self.ip2], [self.law]
        self.next_type = 1
        # intact bonds: [id1, id2, interaction, tensile and shear strength (moment: Pa; JCFpm: its N), R_b (m),
        # load over strength when last seen, intact]; ``watch``: those loaded to WATCH or more
        self.bonds, self.watch = [], []
        self.made = {}  # body id -> bonds it was given (its broken ones: made - intact)
        self._calls = 0
        self._phys = JCFpmPhys if model == "jcfpm" else CohFrictPhys
        self.events = []  # breaks: (time_s, x, y, z, mode) at the midpoint of the pair when found broken
        self._tension, self._shear = 0, 0
        self.check_s = 0.0  # wall time spent in check(), the cost of the moment criterion and the unbonding
        __main__.dem_cal_bonder = self  # the check engine's PyRunner runs in __main__

    def engine(self):
        """The PyRunner that checks the bonds every ``check_steps`` steps (after the interaction loop)."""
        from yade.wrapper import PyRunner

        return PyRunner(command="dem_cal_bonder.check()", iterPeriod=self.check_steps)

    def bonding_material(self):
        """A material of a fresh type: give it to the spheres of one new cluster."""
        from yade.wrapper import CohFrictMat, JCFpmMat

        if self.model == "jcfpm":
            mat = JCFpmMat(type=self.next_type, tensileStrength=self.strengths[0], cohesion=self.strengths[1],
                           **self.props)
        else:
            mat = CohFrictMat(isCohesive=True, momentRotationLaw=True, fragile=True, normalCohesion=HUGE,
                              shearCohesion=HUGE, **self.props)
        self.next_type += 1
        return self.O.materials.append(mat)

    def _bonding_step(self):
        """One step at a vanishing time step with the enlarged range; engines other than the core four sit it out.

        A kinematic engine run at such a step turns its facets' state into NaN.
        """
        O = self.O
        core = ("ForceResetter", "InsertionSortCollider", "InteractionLoop", "NewtonIntegrator")
        resting = [e for e in O.engines if type(e).__name__ not in core and not e.dead]
        for e in resting:
            e.dead = True
        dt = O.dt
        if self.model == "jcfpm":
            self.ip2.cohesiveTresholdIteration = O.iter + 1
        else:
            self.ip2.setCohesionOnNewContacts = True  # setCohesionNow keeps a state that skips a second bonding
        self.aabb.aabbEnlargeFactor = self.range
        self.ig2.interactionDetectionFactor = self.range
        O.dt = 1e-12 * dt
        O.step()
        O.dt = dt
        self.aabb.aabbEnlargeFactor = 1.0
        self.ig2.interactionDetectionFactor = 1.0
        if self.model == "jcfpm":
            self.ip2.cohesiveTresholdIteration = 0
        else:
            self.ip2.setCohesionOnNewContacts = False
        for e in resting:
            e.dead = False

    def bond(self, clusters, distribution="equal", cv=0.0, rng=None):
        """One bonding step for ``clusters`` (lists of body ids); returns the bonds made as (id1, id2) pairs.

        Each bond's tensile and shear strength are scaled by one factor of the
        ``distribution`` (mean 1, coefficient of variation ``cv``).
        """
        O = self.O
        owner = {i: k for k, ids in enumerate(clusters) for i in ids}
        self._bonding_step()
        contact = O.materials[self.contact_material]
        for i in owner:
            O.bodies[i].material = contact
        found = {}
        for i in owner:  # only the new bodies' interactions: the scene may hold many more
            for inter in O.interactions.withBody(i):
                if not (inter.isReal and self.is_bond(inter.phys)):
                    continue
                a, b = inter.id1, inter.id2
                if owner.get(a, -1) != owner.get(b, -2):
                    if self.model == "jcfpm":  # cannot happen by the types; checked anyway
                        raise RuntimeError("bond %d-%d joins two clusters" % (a, b))
                    O.interactions.erase(a, b)
                    continue
                found[(min(a, b), max(a, b))] = inter
        pairs = sorted(found)
        for a, b in pairs:
            self.made[a] = self.made.get(a, 0) + 1
            self.made[b] = self.made.get(b, 0) + 1
        factors = strength_factors(len(pairs), distribution, cv, rng or np.random.default_rng(0))
        sigma_t, tau_s = self.strengths
        for (a, b), f in zip(pairs, factors):
            inter = found[(a, b)]
            ph = inter.phys
            rb, area, _, _ = bond_section(O.bodies[a].shape.radius, O.bodies[b].shape.radius, self.radius_ratio)
            if self.model == "jcfpm":
                ph.FnMax *= f
                ph.FsMax *= f
                self.bonds.append([a, b, inter, ph.FnMax, ph.FsMax, rb, 0.0, True])
            else:
                ph.unp = inter.geom.penetrationDepth  # stress-free at the gap it was made across
                ph.normalForce = ph.normalForce * 0.0  # the bonding step's force pulled across the gap:
                ph.shearForce = ph.shearForce * 0.0  # a check before the next step must not read it
                ph.normalAdhesion = f * sigma_t * area
                ph.shearAdhesion = f * tau_s * area
                ph.cohesionDisablesFriction = True
                ph.kr = ph.kn * rb * rb / 4.0
                ph.ktw = ph.ks * rb * rb / 2.0
                self.bonds.append([a, b, inter, f * sigma_t, f * tau_s, rb, 0.0, True])
        self.watch = [bond for bond in self.bonds if bond[6] >= WATCH]
        return pairs

    def is_bond(self, ph):
        """Whether an interaction's physics is an intact bond of this model."""
        name = type(ph).__name__
        if self.model == "jcfpm":
            return name == "JCFpmPhys" and ph.isCohesive
        return name == "CohFrictPhys" and not ph.cohesionBroken and ph.normalAdhesion > 0

    def check(self, full=None):
        """Break the bonds the combined criterion fails, unbond the broken ones; keep the intact ones.

        Every call looks at the bonds loaded to at least ``WATCH`` of their
        strength when last seen; every ``FULL_EVERY``-th call (or ``full``) at
        all of them (a quiet bond loads to failure in fewer steps only where a
        crack runs past, and its force is still checked by the law every step).
        """
        O = self.O
        t0 = time.perf_counter()
        self._calls += 1
        full = self._calls % FULL_EVERY == 0 if full is None else full
        moment = self.model == "moment"
        bond_phys = self._phys
        broke = False
        for bond in self.bonds if full else self.watch:
            a, b, inter, strength_n, strength_s, rb, _, alive = bond
            if not alive:
                continue
            body_a, body_b = O.bodies[a], O.bodies[b]
            if body_a is None or body_b is None:  # a piece the scene took out (discharged): no break
                bond[7], broke = False, True
                continue
            ph = inter.phys if inter.isReal else None
            mode = None
            if ph is None or type(ph) is not bond_phys:
                mode = "tension"  # the law broke it and the pair lost contact
            elif not self.is_bond(ph):
                mode = "shear"  # the law broke it, the pair still in contact
            else:
                pull = -ph.normalForce.dot(inter.geom.normal)
                if moment:  # strengths are stresses; rb: the bond radius
                    area, r3 = math.pi * rb * rb, math.pi * rb ** 3
                    u_n = (pull / area + 4.0 * ph.moment_bending.norm() / r3) / strength_n
                    u_s = (ph.shearForce.norm() / area + 2.0 * ph.moment_twist.norm() / r3) / strength_s
                    if u_n >= 1.0 or u_s >= 1.0:
                        mode = "tension" if u_n >= u_s else "shear"
                else:  # the law breaks JCFpm bonds; strengths are its forces FnMax, FsMax
                    u_n, u_s = pull / strength_n, ph.shearForce.norm() / strength_s
                bond[6] = max(u_n, u_s)
            if mode is None:
                continue
            bond[7], broke = False, True
            pa, pb = body_a.state.pos, body_b.state.pos
            self.events.append((O.time, 0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1]), 0.5 * (pa[2] + pb[2]), mode))
            if mode == "tension":
                self._tension += 1
            else:
                self._shear += 1
            if O.interactions.has(a, b):
                O.interactions.erase(a, b)  # a Hertz-Mindlin contact from the next step if they touch
        if broke or full:
            self.bonds = [bond for bond in self.bonds if bond[7]]
            self.watch = [bond for bond in (self.bonds if full else self.watch) if bond[7] and bond[6] >= WATCH]
        self.check_s += time.perf_counter() - t0

    @property
    def tension_breaks(self):
        return int(self.law.nbTensCracks) if self.model == "jcfpm" else self._tension

    @property
    def shear_breaks(self):
        return int(self.law.nbShearCracks) if self.model == "jcfpm" else self._shear

    def particle_state(self):
        """(fragment, broken) per bonded body id, as of the last check (no check is run, so a frame written
        now changes nothing): its component of the intact-bond graph and how many of its bonds broke."""
        import meta_particles

        ids = sorted(self.made)
        index = {i: k for k, i in enumerate(ids)}
        intact = [(index[a], index[b]) for a, b, *_, alive in self.bonds if alive and a in index and b in index]
        labels = meta_particles.components(len(ids), intact)
        count = {}
        for a, b, *_, alive in self.bonds:
            if alive:
                count[a] = count.get(a, 0) + 1
                count[b] = count.get(b, 0) + 1
        return ({i: int(labels[k]) for i, k in index.items()},
                {i: self.made[i] - count.get(i, 0) for i in ids})

    def intact(self, ids=None):
        """(id1, id2) of the intact bonds (among ``ids`` when given), as of now."""
        self.check(full=True)
        if ids is None:
            return [(a, b) for a, b, *_ in self.bonds]
        wanted = set(ids)
        return [(a, b) for a, b, *_ in self.bonds if a in wanted and b in wanted]
