"""The twin experiments' problem, shared by dem-cal's (bench/twin_experiment.py) and GrainLearning's
(bench/grainlearning_twin.py): factor bounds, the hidden point, the cases' factors, targets, plans and
run goals.  No dem-cal import here: the GrainLearning side runs in a venv of its own (numpy < 2)."""
from __future__ import annotations

import numpy as np

TOLERANCE = 0.05  # Delta of every target, relative
BOUNDS = {
    "young_modulus_Pa": (1.5e10, 8.0e10, True),
    "bond_tensile_strength_Pa": (5.0e6, 4.0e7, True),
    "bond_shear_strength_Pa": (1.0e7, 8.0e7, True),
    "stiffness_ratio": (0.1, 0.5, False),
    "friction_coefficient": (0.37, 0.84, False),
}
HIDDEN_CODED = {"young_modulus_Pa": 0.45, "bond_tensile_strength_Pa": 0.35, "bond_shear_strength_Pa": -0.2,
                "stiffness_ratio": -0.3, "friction_coefficient": 0.1}
CCD = {"name": "rsm", "design": "central_composite", "face": "faced", "center": 1}
# factors, targets, plans, the run goal (issue: <= 12, 20, 30 runs to a verified congruent point).  The third
# target, the share of the breaks in tension, tells the bond tensile from the shear strength: at the hidden
# point 0.59 with a seed CV of 2.4 %; the broken-bond fraction, the third target before it, scatters by 13 %
# between packings (5 seeds), more than the 5 % Delta (docs/benchmarks/twin_experiment.md)
CASES = {
    2: (["young_modulus_Pa", "bond_tensile_strength_Pa"], ["tensile_strength_Pa", "apparent_young_modulus_Pa"],
        [CCD], 12),
    3: (["young_modulus_Pa", "bond_tensile_strength_Pa", "bond_shear_strength_Pa"],
        ["tensile_strength_Pa", "apparent_young_modulus_Pa", "tensile_break_share"], [CCD], 20),
    5: (list(BOUNDS), ["tensile_strength_Pa", "apparent_young_modulus_Pa", "tensile_break_share"],
        [{"name": "screen", "design": "definitive_screening"}, {**CCD, "factors_from": "screen"}], 30),
}


def natural(name: str, coded: float) -> float:
    low, high, log = BOUNDS[name]
    if log:
        return float(10 ** (np.log10(low) + (coded + 1) / 2 * (np.log10(high) - np.log10(low))))
    return float(low + (coded + 1) / 2 * (high - low))


def hidden_point(case: int) -> dict:
    """The hidden parameters of a case, in SI units."""
    return {f: natural(f, HIDDEN_CODED[f]) for f in CASES[case][0]}


def lab_seeds(n: int) -> list[int]:
    """The lab's packings: seeds no design or verification of a twin uses."""
    return [1000 + k for k in range(n)]
