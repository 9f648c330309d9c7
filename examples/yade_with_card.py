"""A calibrated rock in a YADE script of one's own: a bonded cube from a material card, compressed.

    PYTHONPATH=path/to/dem-cal/yade_scenes /usr/bin/python3 examples/yade_with_card.py material_card.yaml
"""
import sys

from card_rock import CardRock, O
from yade import pack, utils
from yade.wrapper import Bo1_Wall_Aabb, ForceResetter, Ig2_Wall_Sphere_ScGeom, InsertionSortCollider, InteractionLoop, NewtonIntegrator

rock = CardRock(sys.argv[1])
side = 10 * rock.radius_m  # a cube of ten particle radii, densely packed at the card's resolution
sp = pack.randomDensePack(pack.inAlignedBox((0, 0, 0), (side, side, side)), radius=rock.radius_m,
                          rRelFuzz=rock.sphere_radius_spread, spheresInCell=300, returnSpherePack=True, seed=1)
ids = sp.toSimulation(material=rock.bonding_material())
z_lo, z_hi = (min(O.bodies[i].state.pos[2] - O.bodies[i].shape.radius for i in ids),
              max(O.bodies[i].state.pos[2] + O.bodies[i].shape.radius for i in ids))
top = O.bodies.append(utils.wall(z_hi, axis=2, sense=-1, material=rock.contact))
O.bodies.append(utils.wall(z_lo, axis=2, sense=1, material=rock.contact))
O.engines = [ForceResetter(), InsertionSortCollider([rock.bonder.aabb, Bo1_Wall_Aabb()]),
             InteractionLoop(rock.ig2s + [Ig2_Wall_Sphere_ScGeom()], rock.ip2s, rock.laws),
             rock.bonder.engine(), NewtonIntegrator(damping=0.4)]
O.dt = 0.5 * utils.PWaveTimeStep()
print("%d spheres, %d %s bonds" % (len(ids), len(rock.bond(ids)), rock.values["bond_model"]))
O.bodies[top].state.vel = (0, 0, -0.05)  # the top platen at 0.05 m/s, to 2 % strain
O.run(int(0.02 * side / 0.05 / O.dt), True)
print("stress %.4g MPa, bonds broken %d" % (abs(O.forces.f(top)[2]) / side ** 2 / 1e6,
                                             rock.bonder.tension_breaks + rock.bonder.shear_breaks))
