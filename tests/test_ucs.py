"""The UCS scene in real YADE: strength, modulus and Poisson's ratio move the right way and stay physical."""
import math

import pytest

from conftest import requires_yade, write_study
from dem_cal import load_study, results_frame, run

pytestmark = requires_yade


def ucs_study(**overrides) -> dict:
    data = {
        "name": "ucs_small", "scene": "ucs", "fidelity": "test",
        "factors": [
            {"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 3.0e7, "unit": "Pa"},
            {"name": "young_modulus_Pa", "low": 1.5e10, "high": 4.5e10, "unit": "Pa", "log": True},
        ],
        "conditions": [{"name": "jcfpm", "bond_model": "jcfpm"}, {"name": "moment", "bond_model": "moment"}],
        "plans": [{"name": "ff", "design": "full_factorial"}],
        "seed": 3,
        "executor": {"jobs": 2, "threads_per_job": 1, "timeout_s": 600, "retries": 0},
    }
    data.update(overrides)
    return data


@pytest.fixture(scope="module")
def factorial(tmp_path_factory):
    """2x2 full factorial over bond tensile strength and Young's modulus, with each bond model (8 runs)."""
    study = load_study(write_study(tmp_path_factory.mktemp("ucs"), ucs_study()))
    result = run(study)
    return result, results_frame(study)


def test_every_run_fails_the_cylinder(factorial):
    result, frame = factorial
    assert result.ok == 8 and result.failed == 0
    assert set(frame.stop_reason) == {"post_peak_drop"}
    assert (frame.particle_count > 200).all() and (frame.broken_bond_fraction > 0).all()


def test_ucs_rises_with_bond_strength(factorial):
    _, frame = factorial
    for _, level in frame.groupby(["condition", "young_modulus_Pa"]):
        low, high = level.sort_values("bond_tensile_strength_Pa").ucs_Pa.tolist()
        assert high > 1.3 * low, (low, high)


def test_young_modulus_rises_with_the_contact_modulus(factorial):
    _, frame = factorial
    for _, level in frame.groupby(["condition", "bond_tensile_strength_Pa"]):
        low, high = level.sort_values("young_modulus_Pa").specimen_young_modulus_Pa.tolist()
        assert high > 1.5 * low, (low, high)  # the contact modulus was tripled


def test_poisson_ratio_is_finite_and_physical(factorial):
    _, frame = factorial
    for nu in frame.specimen_poisson_ratio:
        assert math.isfinite(nu) and 0.0 < nu < 0.5, frame.specimen_poisson_ratio.tolist()
