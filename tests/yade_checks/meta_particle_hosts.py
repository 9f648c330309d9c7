"""Replace settled host clumps and spheres by bonded meta-particles, in two rounds, and watch them under gravity.

Usage: python3 meta_particle_hosts.py CACHE_DIR [BOND_MODEL] -> one JSON line (run by tests/test_meta_particles.py):
  clusters: per meta-particle {round, host_mass, mass, host_pos, centroid (just after), spheres, bonds}
  foreign_bonds: bonds joining two meta-particles or a meta-particle and anything else
  wall_bonds: bonds touching the floor
  max_distance_change: largest relative change of a bonded pair's distance over 4000 steps under gravity
  broken: bonds broken meanwhile; near_pairs: sphere pairs of different meta-particles within the bonding range
  tile_overlap: deepest overlap of two spheres of the cell tiled twice a side, over their radii's sum
  cell_edges_m: the periodic cell's three edge lengths
  overlaps_m: per round, the deepest overlaps of the hosts [with other spheres, with the floor], then the new spheres'
  trimmed_spheres: protruding spheres trimmed to the room (they keep their full size's mass)
"""
import json
import os
import sys

import numpy as np

os.environ["DEM_CAL_CACHE_DIR"] = sys.argv[1]
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "yade_scenes"))
import bonds  # noqa: E402
import clump_templates  # noqa: E402
import meta_particles  # noqa: E402
from scene_kit import O  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import (  # noqa: E402
    Bo1_Wall_Aabb, ForceResetter, FrictMat, Ig2_Wall_Sphere_ScGeom, InsertionSortCollider, InteractionLoop,
    Ip2_JCFpmMat_JCFpmMat_JCFpmPhys, JCFpmMat, Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM, NewtonIntegrator,
    Sphere,
)

size = 0.01
cell = meta_particles.periodic_cell(size / 7, 0.4, 0.0, 0.2, 300, seed=0)
# tiled over two cells a side, the cell's spheres overlap no more than in the packing itself
tc, tr = meta_particles.fill(lambda pts: np.full(len(pts), np.inf), (0.0,) * 3, 2 * cell[2], cell,
                             np.random.default_rng(0))
touch = tr[:, None] + tr[None]
gap = np.linalg.norm(tc[:, None] - tc[None], axis=2) / touch - 1.0
np.fill_diagonal(gap, np.inf)
tile_overlap = float(-gap.min())
O.reset()
MODEL = sys.argv[2] if len(sys.argv) > 2 else "jcfpm"
inert = O.materials.append(FrictMat(young=1e8, poisson=0.25, frictionAngle=0.5, density=2600.0))
# the hosts and the floor keep their initial overlaps (a linear contact, stress-free where it was made), so
# that the new spheres have neighbours to be trimmed against
host = O.materials.append(JCFpmMat(type=0, young=1e8, poisson=0.3, frictionAngle=0.5, density=2600.0))
bonder = bonds.Bonder(MODEL, inert, 1e8, 0.3, 0.5, 2600.0, 1e7, 2e7, 1.25)
hertz, hertz_law = bonds.hertz_mindlin(0.5)
hosts_ip2, hosts_law = ([], []) if MODEL == "jcfpm" else ([Ip2_JCFpmMat_JCFpmMat_JCFpmPhys()],
                                                          [Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM()])
O.engines = [ForceResetter(), InsertionSortCollider([bonder.aabb, Bo1_Wall_Aabb()]),
             InteractionLoop([bonder.ig2, Ig2_Wall_Sphere_ScGeom()], bonder.ip2s + hosts_ip2 + [hertz],
                             bonder.laws + hosts_law + [hertz_law]),
             bonder.engine(), NewtonIntegrator(damping=0.3, gravity=(0, 0, -9.81))]
floor = O.bodies.append(utils.wall(0.0, axis=2, sense=1, material=host))

# hosts: three 3-sphere rock clumps and two spheres in a touching row, then a second row on top
template = clump_templates.template_for(os.path.join(os.path.dirname(clump_templates.__file__), "shapes", "rock_a.stl"), 3)
rng = np.random.default_rng(1)
rows = []
for z in (0.6 * size, 1.8 * size):
    centres = np.array([[x * 0.98 * size, 0.0, z] for x in range(5)])
    clumps, _ = clump_templates.add_clumps(template, [size] * 3, centres[:3], rng, O.materials[host])
    spheres = [O.bodies.append(utils.sphere(tuple(c), size / 2, material=host)) for c in centres[3:]]
    rows.append(clumps + spheres)
O.dt = 0.3 * size / 7 * np.sqrt(2600.0 / 1e8)
for _ in range(3000):
    O.step()

clusters = []


overlaps = []  # per round: deepest overlaps (m) of the hosts, then of the new spheres: with other spheres, the floor


def deepest_overlaps(groups):
    """Deepest overlap (m) of a sphere of one group with a sphere outside it, and with the floor."""
    spheres = [b for b in O.bodies if b is not None and isinstance(b.shape, Sphere)]
    xyz = np.array([list(b.state.pos) for b in spheres])
    rad = np.array([b.shape.radius for b in spheres])
    index = {b.id: k for k, b in enumerate(spheres)}
    others, floor_depth = 0.0, 0.0
    for group in groups:
        mine = [index[i] for i in group]
        other = np.setdiff1d(np.arange(len(spheres)), mine)
        depth = rad[mine, None] + rad[None, other] - np.linalg.norm(xyz[mine, None] - xyz[None, other], axis=2)
        others = max(others, float(depth.max()))
        floor_depth = max(floor_depth, float(np.max(rad[mine] - xyz[mine, 2])))
    return others, floor_depth


def replace(hosts, round_no):
    info = [(O.bodies[h].state.mass, list(O.bodies[h].state.pos)) for h in hosts]
    before = deepest_overlaps([list(O.bodies[h].shape.members.keys()) if O.bodies[h].isClump else [h] for h in hosts])
    new = meta_particles.replace_hosts(hosts, cell, bonder, rng, "weibull", 0.3, protrusion=0.5)
    overlaps.append((before, deepest_overlaps(new)))
    for ids, (mass, pos) in zip(new, info):
        m = np.array([O.bodies[i].state.mass for i in ids])
        x = np.array([list(O.bodies[i].state.pos) for i in ids])
        clusters.append({"round": round_no, "ids": ids, "host_mass": mass, "host_pos": pos,
                         "centroid": (m @ x / m.sum()).tolist()})


replace(rows[0], 1)
for _ in range(500):
    O.step()
replace(rows[1], 2)  # touching the first round's meta-particles: only the new ones may bond, to themselves

owner = {i: k for k, c in enumerate(clusters) for i in c["ids"]}
bonder.check()
pairs = [(i.id1, i.id2) for i in O.interactions if i.isReal and bonder.is_bond(i.phys)]  # every bond in the scene
foreign = sum(1 for a, b in pairs if a not in owner or b not in owner or owner[a] != owner[b])
wall = sum(1 for a, b in pairs if floor in (a, b))
ids = sorted(owner)
xyz = np.array([list(O.bodies[i].state.pos) for i in ids])
rad = np.array([O.bodies[i].shape.radius for i in ids])
near = sum(1 for a in range(len(ids)) for b in range(a + 1, len(ids)) if owner[ids[a]] != owner[ids[b]]
           and np.linalg.norm(xyz[a] - xyz[b]) < 1.25 * (rad[a] + rad[b]))


def pair_lengths():
    return np.array([np.linalg.norm(np.array(O.bodies[a].state.pos) - np.array(O.bodies[b].state.pos))
                     for a, b in pairs])


before = pair_lengths()
broken0 = bonder.tension_breaks + bonder.shear_breaks
for _ in range(4000):
    O.step()
after = pair_lengths()
trimmed = 0
for c in clusters:
    bodies = [O.bodies[i] for i in c["ids"]]
    m = np.array([b.state.mass for b in bodies])
    r = np.array([b.shape.radius for b in bodies])
    trimmed += int(np.sum(m / r ** 3 > 1.001 * np.min(m / r ** 3)))  # a trimmed sphere keeps its full size's mass
    c.update(mass=float(m.sum()), spheres=len(bodies), bonds=sum(1 for a, b in pairs if owner[a] == owner[b] and
                                                                 a in set(c["ids"])))
    c.pop("ids")
print(json.dumps({"clusters": clusters, "tile_overlap": tile_overlap, "overlaps_m": overlaps, "trimmed_spheres": trimmed, "cell_edges_m": cell[2].tolist(),
                  "foreign_bonds": foreign, "wall_bonds": wall, "near_pairs": near,
                  "max_distance_change": float(np.max(np.abs(after - before) / before)),
                  "broken": int(bonder.tension_breaks + bonder.shear_breaks - broken0), "total_bonds": len(pairs)}))
sys.stdout.flush()
os._exit(0)
