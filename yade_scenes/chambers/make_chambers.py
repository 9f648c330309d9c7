"""Write the shipped laboratory-scale cone crusher chamber: a mantle and three concave profiles.

Run: python3 yade_scenes/chambers/make_chambers.py   (rewrites the CSVs beside this script)

A parametric laboratory chamber, not a measured machine: mantle a cone from r 100 mm at the
discharge (z = 0) to 40 mm at z = 120 mm; concave with a 20 mm parallel zone at the discharge
and a feed opening of ~50 mm; pivot 600 mm above the discharge.  Liner wear: the worn concave
has lost up to 4 mm (Gaussian over the lower chamber, centred 30 mm above the discharge, 30 mm
wide), which opens the CSS; the compensated one is the worn concave lowered until the CSS of
the new liners (mantle and nutation unchanged) is back, which is what raising the mantle does.
The mantle and the new concave are also written as STL surfaces of revolution (m, 64 facets round).
"""
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
import crusher_chamber as cc  # noqa: E402
from clump_templates import write_stl  # noqa: E402

PIVOT_Z = 0.6
THROW = 0.006


def mantle():
    return np.array([(0.100, 0.0), (0.070, 0.060), (0.040, 0.120)])


def concave_new():
    return np.array([(0.116, -0.005), (0.106, 0.020), (0.0975, 0.085), (0.090, 0.150)])


def worn(profile, depth=0.004, centre=0.03, width=0.03):
    z = np.linspace(profile[0, 1], profile[-1, 1], 34)
    r = np.interp(z, profile[:, 1], profile[:, 0]) + depth * np.exp(-((z - centre) / width) ** 2)
    return np.column_stack([r, z])


def main():
    m, new = mantle(), concave_new()
    gamma = cc.nutation_for_throw(m, new, PIVOT_Z, THROW)
    css_new = cc.gap_at(m, new, PIVOT_Z, gamma, 0.0, 0.0)
    w = worn(new)
    lo, hi = 0.0, 0.03  # lower the worn concave until the CSS is back
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        css = cc.gap_at(m, w - (0.0, mid), PIVOT_Z, gamma, 0.0, 0.0)
        lo, hi = (mid, hi) if css > css_new else (lo, mid)
    shift = 0.5 * (lo + hi)
    note = "dem-cal laboratory chamber (parametric, not a measured machine); pivot %.3f m, throw %.4f m" % (PIVOT_Z, THROW)
    cc.write_profile(os.path.join(HERE, "lab_mantle.csv"), m, note + ": mantle")
    cc.write_profile(os.path.join(HERE, "lab_concave_new.csv"), new, note + ": concave, new")
    cc.write_profile(os.path.join(HERE, "lab_concave_worn.csv"), w, note + ": concave worn up to 4 mm")
    cc.write_profile(os.path.join(HERE, "lab_concave_worn_compensated.csv"), w - (0.0, shift),
                     note + ": worn concave lowered %.2f mm to restore the CSS" % (shift * 1e3))
    ring = np.linspace(0.0, 2 * math.pi, 65)  # the same liners as STL surfaces (m), which the scene also reads
    write_stl(os.path.join(HERE, "lab_mantle.stl"), cc.revolution_triangles(m, ring), "lab_mantle")
    write_stl(os.path.join(HERE, "lab_concave_new.stl"), cc.revolution_triangles(new, ring), "lab_concave_new")
    print("nutation %.5f rad, CSS new %.2f mm, worn %.2f mm, compensated shift %.2f mm"
          % (gamma, css_new * 1e3, cc.gap_at(m, w, PIVOT_Z, gamma, 0.0, 0.0) * 1e3, shift * 1e3))


if __name__ == "__main__":
    main()
