"""Two bonded spheres, loaded one way at a time, for each bond model: where the bond breaks, and what follows.

Usage: python3 bond_pair.py -> one JSON line (run by tests/test_bonds.py) with, per bond model, per case
{"carried": the largest load the intact bond carried, "strength": the criterion's prediction,
 "broken": whether it broke}: pull (N), shear (N; JCFpm: tau_s A + F_n tan(phi), F_n compressive positive), bending (N m),
twist (N m), and for the moment bond shear under a normal compression of half the tensile strength (N:
tau_s A, cohesion without friction); then
"gap": the largest force a bond made across a gap carries at rest, whether it is intact (also when checked
right after the bonding step), and
"restitution": the rebound of two spheres whose bond broke, colliding head-on (set 0.5), and the
physics of their contact.
"""
import json
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "yade_scenes"))
import bonds  # noqa: E402
from scene_kit import O  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import (  # noqa: E402
    ForceResetter, FrictMat, InsertionSortCollider, InteractionLoop, NewtonIntegrator,
)

R, E, RATIO, DENSITY, FRICTION_ANGLE = 1e-3, 1e9, 0.3, 2600.0, 0.5
SIGMA_T, TAU_S = 1e7, 1e7
RESTITUTION = 0.5


def pair(model, gap=0.0):
    """Two bonded spheres of radius R along x, ``gap`` (x R) apart; returns (bonder, id1, id2)."""
    O.reset()
    contact = O.materials.append(FrictMat(young=E, poisson=0.25, frictionAngle=FRICTION_ANGLE, density=DENSITY))
    bonder = bonds.Bonder(model, contact, E, RATIO, FRICTION_ANGLE, DENSITY, SIGMA_T, TAU_S, 1.3, bond_radius_ratio=1.0)
    mat = bonder.bonding_material()
    a = O.bodies.append(utils.sphere((0, 0, 0), R, material=mat))
    b = O.bodies.append(utils.sphere(((2 + gap) * R, 0, 0), R, material=mat))
    ip2, law = bonds.hertz_mindlin(RESTITUTION)
    O.engines = [ForceResetter(), InsertionSortCollider([bonder.aabb]),
                 InteractionLoop([bonder.ig2], bonder.ip2s + [ip2], bonder.laws + [law]),
                 bonder.engine(), NewtonIntegrator(damping=0.0, gravity=(0, 0, 0))]
    O.dt = 0.2 * math.sqrt(O.bodies[a].state.mass / (E * R))
    made = bonder.bond([[a, b]])
    assert len(made) == 1, made
    return bonder, a, b


def load(model, case, rate):
    """Impose one relative motion at ``rate`` (m/s or rad/s) and follow the load the bond carries."""
    bonder, a, b = pair(model)
    for i in (a, b):
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
    st_a, st_b = O.bodies[a].state, O.bodies[b].state
    inter = O.interactions[a, b]
    if case == "compressed_shear":  # press to half the tensile strength, then shear at that overlap
        st_b.vel = (-rate, 0, 0)
        while inter.phys.normalForce.dot(inter.geom.normal) < 0.5 * SIGMA_T * math.pi * R * R:
            O.step()
        st_b.vel = (0, 0, 0)
        O.step()
    if case in ("shear", "compressed_shear"):
        st_b.vel = (0, 0, rate)
    elif case == "pull":
        st_b.vel = (rate, 0, 0)
    elif case == "bending":
        st_a.angVel, st_b.angVel = (0, -rate, 0), (0, rate, 0)
    else:  # twist
        st_a.angVel, st_b.angVel = (-rate, 0, 0), (rate, 0, 0)
    carried, pressed = 0.0, 0.0
    for _ in range(200000):
        O.step()
        if not bonder.bonds:
            break
        ph = inter.phys
        if not (inter.isReal and bonder.is_bond(ph)):  # broken by the law; the next check unbonds it
            continue
        pressed = ph.normalForce.dot(inter.geom.normal)  # compression positive
        value = {"pull": lambda: -pressed, "shear": lambda: ph.shearForce.norm(),
                 "compressed_shear": lambda: ph.shearForce.norm(), "bending": lambda: ph.moment_bending.norm(),
                 "twist": lambda: ph.moment_twist.norm()}[case]()
        carried = max(carried, value)
    rb, area, inertia, polar = bonds.bond_section(R, R, 1.0)
    # JCFpm's shear strength is Mohr-Coulomb (a sideways shear also pulls a little); an intact moment bond's is
    # its cohesion alone, pressed or not
    shear = TAU_S * area + pressed * math.tan(FRICTION_ANGLE) if model == "jcfpm" else TAU_S * area
    strength = {"pull": SIGMA_T * area, "shear": shear, "compressed_shear": shear, "bending": SIGMA_T * inertia / rb,
                "twist": TAU_S * polar / rb}[case]
    return {"carried": carried, "strength": strength, "broken": not bonder.bonds,
            "tension_breaks": bonder.tension_breaks, "shear_breaks": bonder.shear_breaks}


def gap_force(model):
    bonder, a, b = pair(model, gap=0.15)
    checked = len(bonder.intact())  # a check right after the bonding step, before any step
    if not checked:
        return {"force_N": float("nan"), "intact": 0, "intact_at_once": 0, "bond_strength_N": SIGMA_T * math.pi * R * R}
    inter = O.interactions[a, b]
    largest = 0.0
    for _ in range(2000):
        O.step()
        largest = max(largest, inter.phys.normalForce.norm(), inter.phys.shearForce.norm())
    return {"force_N": largest, "intact": len(bonder.bonds), "intact_at_once": checked,
            "bond_strength_N": SIGMA_T * math.pi * R * R}


def restitution(model):
    """Break the bond by a pull, then shoot the spheres at each other: rebound speed over approach speed."""
    bonder, a, b = pair(model)
    for i, sense in ((a, -1), (b, 1)):
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = (sense * 0.05, 0, 0)
    while bonder.bonds:
        O.step()
    for _ in range(200):  # apart
        O.step()
    for i in (a, b):
        O.bodies[i].state.blockedDOFs = ""
    v = 0.5
    O.bodies[a].state.vel, O.bodies[b].state.vel = (v, 0, 0), (-v, 0, 0)
    approach = 2 * v
    touched, law = False, None
    for _ in range(400000):
        O.step()
        real = O.interactions.has(a, b) and O.interactions[a, b].isReal
        if real:
            law = type(O.interactions[a, b].phys).__name__
        touched = touched or real
        if touched and not real and O.bodies[b].state.vel[0] > O.bodies[a].state.vel[0]:
            break
    rebound = O.bodies[b].state.vel[0] - O.bodies[a].state.vel[0]
    return {"restitution": rebound / approach, "touched": touched, "contact_phys": law}


out = {}
for model in bonds.BOND_MODELS:
    out[model] = {"restitution": restitution(model), "gap": gap_force(model)}
    cases = {"pull": 0.01, "shear": 0.01} if model == "jcfpm" else {"pull": 0.01, "shear": 0.01, "bending": 10.0,
                                                                    "twist": 10.0, "compressed_shear": 0.01}
    for case, rate in cases.items():
        out[model][case] = load(model, case, rate)
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)
