"""Press a rock sphere of hpgr.rock_material onto a roll facet and back; print what the contact did
(run by tests/test_hpgr.py).

Usage: python3 contact_yield.py MODEL YIELD_STRESS_PA -> one JSON {"peak_force_N", "residual_overlap_m"}:
the force at the deepest overlap, and the overlap at which the force is gone again on unloading
(zero for an elastic contact, the crushed asperity's depth for the conical damage model).
"""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "yade_scenes"))
import hpgr  # noqa: E402
from scene_kit import O  # noqa: E402
from yade import utils  # noqa: E402
from yade.wrapper import (FrictMat, Ig2_Facet_Sphere_ScGeom, Ig2_Sphere_Sphere_ScGeom, InteractionLoop,  # noqa: E402
                          Ip2_FrictMat_FrictMat_MindlinPhys, Ip2_FrictMat_FrictMatCDM_MindlinPhysCDM,
                          Law2_ScGeom_MindlinPhys_Mindlin, Law2_ScGeom_MindlinPhysCDM_HertzMindlinCDM,
                          ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Facet_Aabb, NewtonIntegrator)

p = {"young_modulus_Pa": 3.0e10, "poisson_ratio": 0.25, "density_kg_m3": 2800.0, "friction_coefficient": 0.5,
     "contact_model": sys.argv[1], "contact_yield_stress_Pa": float(sys.argv[2]), "asperity_cone_angle_rad": 1.4}
r, depth, v = 0.005, 2.0e-4, 0.01
rock = O.materials.append(hpgr.rock_material(p))
steel = O.materials.append(FrictMat(young=3.0e10, poisson=0.25, density=7800.0, frictionAngle=0.6))
O.bodies.append(utils.facet([(-0.02, -0.02, 0), (0.02, -0.02, 0), (0, 0.03, 0)], material=steel, fixed=True))
ball = O.bodies.append(utils.sphere((0, 0, r), r, material=rock))
O.bodies[ball].state.blockedDOFs = "xyzXYZ"
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
             InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()],
                             [Ip2_FrictMat_FrictMatCDM_MindlinPhysCDM(), Ip2_FrictMat_FrictMat_MindlinPhys()],
                             [Law2_ScGeom_MindlinPhysCDM_HertzMindlinCDM(), Law2_ScGeom_MindlinPhys_Mindlin()]),
             NewtonIntegrator(gravity=(0, 0, 0))]
O.dt = 1e-7
steps = int(depth / v / O.dt)
O.bodies[ball].state.vel = (0, 0, -v)
for _ in range(steps):
    O.step()
peak = O.forces.f(ball)[2]
O.bodies[ball].state.vel = (0, 0, v)
residual = 0.0
for _ in range(steps + 10):
    O.step()
    if O.forces.f(ball)[2] <= 0.0:
        residual = r - O.bodies[ball].state.pos[2]
        break
print(json.dumps({"peak_force_N": peak, "residual_overlap_m": residual}))
sys.stdout.flush()
os._exit(0)
