"""Regenerate the shipped rock surfaces: ``python3 yade_scenes/shapes/make_shapes.py``.

rock_a (seed 11, aspect 1 : 0.8 : 0.6), rock_b (seed 23, elongated 1 : 0.6 : 0.5),
rock_c (seed 37, blocky 1 : 0.9 : 0.75, rougher) and a sphere (icosphere, 1280
faces), all of unit equivalent-volume diameter.  See clump_templates.random_rock.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import clump_templates as ct  # noqa: E402

SHAPES = {
    "rock_a": dict(seed=11, aspect=(1.0, 0.8, 0.6), roughness=0.18),
    "rock_b": dict(seed=23, aspect=(1.0, 0.6, 0.5), roughness=0.15),
    "rock_c": dict(seed=37, aspect=(1.0, 0.9, 0.75), roughness=0.25),
}

if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    for name, spec in SHAPES.items():
        tri = ct.random_rock(**spec)
        tri *= (math.pi / 6 / ct.mesh_volume(tri)) ** (1 / 3)
        ct.write_stl(os.path.join(here, name + ".stl"), tri, name)
    v, f = ct.icosphere(3)
    tri = v[f]
    tri *= (math.pi / 6 / ct.mesh_volume(tri)) ** (1 / 3)
    ct.write_stl(os.path.join(here, "sphere.stl"), tri, "sphere")
    print("wrote", sorted(SHAPES) + ["sphere"])
