"""The bond models on two spheres in real YADE: where a bond breaks, that it starts stress-free, and the
damped contact that follows a break (yade_scenes/bonds.py)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, SCENES, requires_yade

sys.path.insert(0, str(SCENES))
import bonds  # noqa: E402


@pytest.fixture(scope="module")
def pair():
    out = subprocess.run(["/usr/bin/python3", str(ROOT / "tests" / "yade_checks" / "bond_pair.py")],
                         capture_output=True, text=True, timeout=600, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@requires_yade
@pytest.mark.parametrize("case", ["pull", "shear", "bending", "twist", "compressed_shear"])
def test_the_moment_bond_breaks_at_the_load_its_criterion_predicts(pair, case):
    got = pair["moment"][case]
    assert got["broken"]
    assert got["carried"] == pytest.approx(got["strength"], rel=0.05)
    mode = "tension" if case in ("pull", "bending") else "shear"
    assert got[mode + "_breaks"] == 1 and got["tension_breaks"] + got["shear_breaks"] == 1


@requires_yade
@pytest.mark.parametrize("case", ["pull", "shear"])
def test_the_jcfpm_bond_breaks_at_its_strength_in_a_pull_and_in_a_mohr_coulomb_shear(pair, case):
    got = pair["jcfpm"][case]
    assert got["broken"] and got[("tension" if case == "pull" else "shear") + "_breaks"] == 1
    assert got["carried"] == pytest.approx(got["strength"], rel=0.05)


@requires_yade
@pytest.mark.parametrize("model", bonds.BOND_MODELS)
def test_a_bond_made_across_a_gap_carries_no_force_at_rest(pair, model):
    got = pair[model]["gap"]
    assert got["intact"] == 1 and got["intact_at_once"] == 1
    assert got["force_N"] < 1e-9 * got["bond_strength_N"]


@requires_yade
@pytest.mark.parametrize("model", bonds.BOND_MODELS)
def test_spheres_whose_bond_broke_rebound_with_the_set_restitution(pair, model):
    got = pair[model]["restitution"]
    assert got["touched"] and got["contact_phys"] == "MindlinPhys"
    assert got["restitution"] == pytest.approx(0.5, rel=0.10)


def test_bond_section_of_equal_spheres():
    rb, area, inertia, polar = bonds.bond_section(2e-3, 1e-3, 0.5)
    assert rb == pytest.approx(0.5e-3)
    assert area == pytest.approx(np.pi * 0.25e-6)
    assert inertia == pytest.approx(np.pi * 0.5e-3 ** 4 / 4) and polar == pytest.approx(2 * inertia)


@pytest.mark.parametrize("distribution", ["weibull", "normal"])
def test_strength_factors_have_mean_one_and_the_asked_scatter(distribution):
    f = bonds.strength_factors(200000, distribution, 0.3, np.random.default_rng(1))
    assert f.mean() == pytest.approx(1.0, abs=0.005)
    assert f.std() / f.mean() == pytest.approx(0.3, rel=0.02)
    assert np.all(f > 0)
    again = bonds.strength_factors(200000, distribution, 0.3, np.random.default_rng(1))
    assert np.array_equal(f, again)  # seeded


def test_equal_strengths_and_bad_distribution():
    assert np.array_equal(bonds.strength_factors(5, "equal", 0.5, np.random.default_rng(0)), np.ones(5))
    assert bonds.weibull_modulus_for_cv(0.3) == pytest.approx(3.71, abs=0.02)  # tabulated Weibull cv
    with pytest.raises(ValueError, match="weibull"):
        bonds.strength_factors(5, "lognormal", 0.3, np.random.default_rng(0))
