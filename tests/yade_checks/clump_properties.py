"""Print mass and principal inertia of clumps built by clump_templates.add_clumps (run by tests/test_flow_device.py).

Usage: python3 clump_properties.py CASES.json -> one JSON list of {"mass", "inertia" (sorted), "yade_mass"}.
Each case: {"template": {...}, "size_m": d, "density": rho}.
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "yade_scenes"))
import clump_templates  # noqa: E402
from scene_kit import O  # noqa: E402
from yade.wrapper import FrictMat  # noqa: E402

with open(sys.argv[1]) as f:
    cases = json.load(f)
out = []
for case in cases:
    O.reset()
    mat = O.materials[O.materials.append(FrictMat(density=case["density"]))]
    rng = np.random.default_rng(0)
    ids, _ = clump_templates.add_clumps(case["template"], [case["size_m"]], np.zeros((1, 3)), rng, mat)
    state = O.bodies[ids[0]].state
    out.append({"mass": state.mass, "inertia": sorted(state.inertia[k] for k in range(3))})
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)
