"""Feeding multisphere rocks into a machine: random sequential placement, and a feed whose rocks can
become bonded meta-particles (when they are made, or later, when a scene decides).

A rock is keyed by its clump's id, or for a meta-particle by its first sphere's id; its position
is the clump centre or the mean of its remaining spheres, so its pieces are found together.
The placement needs only numpy; the feed imports YADE when it is made.
"""
import numpy as np

import clump_templates
import meta_particles


def random_positions(inside, lo, hi, radii, rng, tries=40, obstacles=None):
    """Random sequential placement: centres for as many of ``radii`` as fit, not overlapping each other.

    ``inside(centre, radius)`` says whether a ball fits the region (the box ``lo``-``hi`` bounds the
    draws); ``obstacles`` = (centres, radii) are balls already there that a new one must not overlap.
    Returns (centres, the indices placed).  A ball's tries are drawn and checked against the others
    together (in a full hopper most tries fail; cProfile put the one-at-a-time loop at a quarter of a crusher
    run, but timed side by side it was 4 % of the stepping and most of the first fill's build),
    then the generator is left as if drawn one by one up to the try taken: a seed places what it did.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    others_c, others_r = (np.asarray(o, float) for o in obstacles) if obstacles is not None else (np.empty((0, 3)),
                                                                                                np.empty(0))
    centres, balls, keep = np.empty((len(radii), 3)), np.empty(len(radii)), []
    for k, r in enumerate(radii):
        state = rng.bit_generator.state
        tried = rng.uniform(lo + r, hi - r, size=(tries, 3))
        free = np.ones(tries, bool)
        for c, rc in ((others_c, others_r), (centres[:len(keep)], balls[:len(keep)])):
            if len(rc):
                free &= np.all(np.linalg.norm(tried[:, None, :] - c[None], axis=2) >= r + rc, axis=1)
        taken = next((j for j in np.flatnonzero(free) if inside(tried[j], r)), None)
        if taken is None:
            continue
        rng.bit_generator.state = state
        rng.uniform(lo + r, hi - r, size=(taken + 1, 3))
        centres[len(keep)], balls[len(keep)] = tried[taken], r
        keep.append(k)
    return centres[:len(keep)], keep


class Feed:
    """Rocks of the template with sizes uniform in ``size_m`` (1 +- ``size_spread``), placed at random.

    ``meta`` = (periodic cell, bonds.Bonder) lets rocks become meta-particles; the bond
    parameters come from ``p`` (``bond_strength_distribution``, ``bond_strength_cv``,
    ``surface_protrusion``).  ``one_by_one``: each rock is bonded in its own step, and a rock too
    small to hold one fraction sphere stays a clump (remembered in ``too_small``, not tried again);
    otherwise such a rock is an error.
    """

    def __init__(self, p, template, mat, rng, meta=None, one_by_one=False):
        import scene_kit

        self.O = scene_kit.O  # Omega: its bodies are those of the current scene
        self.p, self.template, self.mat, self.rng, self.meta = p, template, mat, rng, meta
        self.one_by_one = one_by_one
        rel = np.asarray(template["positions"])
        self.extent = 2 * max(np.linalg.norm(rel, axis=1) + np.asarray(template["radii"]))  # per unit size
        self.d_max = p["size_m"] * (1 + p["size_spread"])
        self.spacing = 1.02 * self.extent * self.d_max  # room for the largest rock in any orientation
        self.rocks = {}  # rock key -> (mass kg, member ids)
        self.fed_mass = 0.0
        self.meta_bonds = {}  # key of a meta-particle -> (sphere ids, bonds made)
        self.too_small = set()  # clumps that cannot hold one fraction sphere (with one_by_one)
        self.solid_fractions = []  # per meta-particle made: its spheres' volume over its host's

    def fill(self, inside, lo, hi, velocity, breakable_fraction=0.0, max_mass=float("inf"), tries=40,
             clear_of_rocks=False):
        """Add as many rocks as fit at random in the region (up to ``max_mass`` kg); their keys.

        ``clear_of_rocks``: a new rock must not touch a sphere of the rocks already in the scene (to
        top up a bed); otherwise only the new rocks keep clear of each other.
        """
        p = self.p
        volume = np.prod(np.subtract(hi, lo))
        n = int(volume / (self.extent * p["size_m"]) ** 3 * 2) + 1  # more than can fit
        if np.isfinite(max_mass):  # no more than the mass needs (size_m is the equivalent-volume diameter)
            smallest = p["density_kg_m3"] * np.pi / 6 * (p["size_m"] * (1 - p["size_spread"])) ** 3
            n = min(n, int(max_mass / smallest) + 1)
        sizes = p["size_m"] * self.rng.uniform(1 - p["size_spread"], 1 + p["size_spread"], n)
        rocks = self.spheres(lo[2] - self.spacing, hi[2] + self.spacing) if clear_of_rocks and self.rocks else None
        centres, keep = random_positions(inside, lo, hi, 0.51 * self.extent * sizes, self.rng, tries, rocks)
        if not len(keep):
            return []
        return self.add(centres, sizes[keep], velocity, breakable_fraction, max_mass)

    def add(self, centres, sizes, velocity, breakable_fraction=0.0, max_mass=float("inf")):
        """Add rocks (clumps); that share of them at random become meta-particles at once. Their keys."""
        ids, members = clump_templates.add_clumps(self.template, sizes, centres, self.rng, self.mat, velocity)
        keys, hosts, mass = [], [], 0.0
        for i, ms in zip(ids, members):
            m = self.O.bodies[i].state.mass
            if mass + m > max_mass and keys:
                self.O.bodies.erase(i, True)
                continue
            mass += m
            self.rocks[i] = (m, ms)
            keys.append(i)
            if self.meta is not None and self.rng.uniform() < breakable_fraction:
                hosts.append(i)
        self.fed_mass += mass
        new = self.make_breakable(hosts)
        return [new.get(k, k) for k in keys]

    def make_breakable(self, keys):
        """Replace these clump rocks by bonded meta-particles in their place; {old key: new key}."""
        hosts = [k for k in keys if k in self.rocks and k not in self.meta_bonds and k not in self.too_small]
        if not hosts:
            return {}
        cell, bonder = self.meta
        p = self.p
        # one scan of the scene for all the hosts (one_by_one replaces each in its own call)
        room = meta_particles.Room() if p["surface_protrusion"] > 0 else None
        args = (cell, bonder, self.rng, p["bond_strength_distribution"], p["bond_strength_cv"], p["surface_protrusion"],
                room)
        pairs = []
        for batch in ([[h] for h in hosts] if self.one_by_one else [hosts]):
            try:
                pairs += zip(batch, meta_particles.replace_hosts(batch, *args))
            except ValueError:  # raised before the host was touched
                if not self.one_by_one:
                    raise
                self.too_small.update(batch)
        renamed = {}
        for host, cluster in pairs:
            mass, _ = self.rocks.pop(host)
            # the host's mass is kept, so the spheres are denser than the rock by 1 / this
            radii = [self.O.bodies[j].shape.radius for j in cluster]
            self.solid_fractions.append(meta_particles.solid_fraction(radii, mass / p["density_kg_m3"]))
            self.rocks[cluster[0]] = (mass, cluster)
            self.meta_bonds[cluster[0]] = (cluster, len(bonder.intact(cluster)))
            renamed[host] = cluster[0]
        return renamed

    def positions(self):
        """(keys, n x 3 centres, n speeds) of the rocks: clump centres, meta-particles' sphere means."""
        ids = list(self.rocks)
        pos = np.empty((len(ids), 3))
        speed = np.empty(len(ids))
        for k, i in enumerate(ids):
            bodies = [self.O.bodies[j] for j in self.rocks[i][1]] if i in self.meta_bonds else [self.O.bodies[i]]
            pos[k] = np.mean([[b.state.pos[a] for a in range(3)] for b in bodies], axis=0)
            speed[k] = max(b.state.vel.norm() for b in bodies)
        return ids, pos, speed

    def mass_in_scene(self, keys=None):
        """The mass (kg) of the rocks' bodies now in the scene (all rocks, or ``keys``): the clumps' own masses
        and the meta-particles' spheres, read from YADE, not from the book kept of them."""
        total = 0.0
        for key in self.rocks if keys is None else keys:
            members = self.rocks[key][1] if key in self.meta_bonds else [key]
            total += sum(self.O.bodies[j].state.mass for j in members)
        return total

    def erase(self, i):
        _, ms = self.rocks.pop(i)
        if i in self.meta_bonds:
            for j in ms:
                self.O.bodies.erase(j)
        else:
            self.O.bodies.erase(i, len(ms) > 1 or i not in ms)

    def spheres(self, z_lo=-np.inf, z_hi=np.inf):
        """(n x 3 centres, radii) of the spheres of the rocks that reach between the heights (all by default).

        A clump is passed over by its centre when the heights are a rock's size away (reading its
        members is most of the cost of a top-up under choke feed); a meta-particle's pieces may be
        anywhere, so each sphere is looked at.
        """
        c, r = [], []
        reach = self.extent * self.d_max
        for key, (_, ms) in self.rocks.items():
            if key not in self.meta_bonds and not z_lo - reach < self.O.bodies[key].state.pos[2] < z_hi + reach:
                continue
            for j in ms:
                b = self.O.bodies[j]
                if z_lo < b.state.pos[2] + b.shape.radius and b.state.pos[2] - b.shape.radius < z_hi:
                    c.append((b.state.pos[0], b.state.pos[1], b.state.pos[2]))
                    r.append(b.shape.radius)
        return np.asarray(c).reshape(-1, 3), np.asarray(r)


def mass_balance_error(fed_kg, in_machine_kg, left_kg):
    """(fed - in the machine - what left it) / fed: the share of the feed a machine scene lost track of."""
    return (fed_kg - in_machine_kg - left_kg) / fed_kg if fed_kg > 0 else float("nan")
