"""Spheres per meta-particle against packing density, monosized against bimodal (issue: meta-particles).

Run with YADE's interpreter:  OMP_NUM_THREADS=1 /usr/bin/python3 bench/meta_particle_packing.py

One periodic cell per distribution (built once, cached in $DEM_CAL_CACHE_DIR or ~/.cache/dem-cal),
then the shipped rock_a, rock_b and rock_c surfaces are filled at several sizes (so the number of
spheres per rock changes at a fixed fraction radius), wholly inside (protrusion 0) and with half a
radius allowed out (0.5, the single-particle scene's default).  Prints one row per case: the
mean over the three shapes and five random tilings of the spheres per rock and of the solid
fraction (sphere volume over rock volume), and the cell's own solid fraction.
"""
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "yade_scenes"))
import clump_templates  # noqa: E402
import meta_particles  # noqa: E402

RADIUS = 1e-3
DISTRIBUTIONS = {
    "monosized": dict(fine_size_ratio=1.0, fine_volume_fraction=0.0, sphere_radius_spread=0.0),
    "wide (+-40 %)": dict(fine_size_ratio=1.0, fine_volume_fraction=0.0, sphere_radius_spread=0.4),
    "bimodal 0.6, 20 % fines": dict(fine_size_ratio=0.6, fine_volume_fraction=0.2, sphere_radius_spread=0.0),
    "bimodal 0.35, 30 % fines": dict(fine_size_ratio=0.35, fine_volume_fraction=0.3, sphere_radius_spread=0.0),
}
SIZES = (6, 10, 16, 24)  # rock equivalent diameter / coarse fraction radius


def main():
    shapes = [clump_templates.read_stl(os.path.join(HERE, "..", "yade_scenes", "shapes", n + ".stl"))
              for n in ("rock_a", "rock_b", "rock_c")]
    print("%-26s %10s %5s %10s %10s %8s" % ("distribution", "cell phi", "d/r", "protrusion", "spheres", "phi"))
    for name, spec in DISTRIBUTIONS.items():
        t0 = time.perf_counter()
        cell = meta_particles.periodic_cell(RADIUS, spec["fine_size_ratio"], spec["fine_volume_fraction"],
                                            spec["sphere_radius_spread"], 1500, seed=0)
        cell_phi = meta_particles.solid_fraction(cell[1], float(np.prod(cell[2])))
        build = time.perf_counter() - t0
        for ratio in SIZES:
            for protrusion in (0.0, 0.5):
                counts, phis = [], []
                for k, unit in enumerate(shapes):
                    tri = unit * ratio * RADIUS  # shipped shapes have unit equivalent diameter
                    verts = tri.reshape(-1, 3)
                    depth = meta_particles.stl_depth(tri, seed=k)
                    for rep in range(5):
                        rng = np.random.default_rng(100 * k + rep)
                        _, r = meta_particles.fill(depth, verts.min(0), verts.max(0), cell, rng, protrusion)
                        counts.append(len(r))
                        phis.append(meta_particles.solid_fraction(r, clump_templates.mesh_volume(tri)))
                print("%-26s %10.3f %5d %10.1f %10.0f %8.3f" % (name, cell_phi, ratio, protrusion, np.mean(counts),
                                                               np.mean(phis)), flush=True)
        print("  (cell of %d spheres built or loaded in %.1f s)" % (len(cell[1]), build), flush=True)
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
