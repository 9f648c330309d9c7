"""The UCS scene in real YADE: strength, modulus and Poisson's ratio move the right way and stay physical."""
import json
import math
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor

import pytest

from conftest import ROOT, requires_yade, write_study
from dem_cal import load_study, results_frame, run
from dem_cal.trying import try_scene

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


@pytest.mark.slow  # a whole study on real YADE (eight runs, about a minute)
def test_every_run_fails_the_cylinder(factorial):
    result, frame = factorial
    assert result.ok == 8 and result.failed == 0
    assert set(frame.stop_reason) == {"post_peak_drop"}
    assert (frame.particle_count > 200).all() and (frame.broken_bond_fraction > 0).all()


@pytest.mark.slow  # a whole study on real YADE (eight runs, about a minute)
def test_ucs_rises_with_bond_strength(factorial):
    _, frame = factorial
    for _, level in frame.groupby(["condition", "young_modulus_Pa"]):
        low, high = level.sort_values("bond_tensile_strength_Pa").ucs_Pa.tolist()
        assert high > 1.3 * low, (low, high)


@pytest.mark.slow  # a whole study on real YADE (eight runs, about a minute)
def test_young_modulus_rises_with_the_contact_modulus(factorial):
    _, frame = factorial
    for _, level in frame.groupby(["condition", "bond_tensile_strength_Pa"]):
        low, high = level.sort_values("young_modulus_Pa").specimen_young_modulus_Pa.tolist()
        assert high > 1.5 * low, (low, high)  # the contact modulus was tripled


@pytest.mark.slow  # a whole study on real YADE (eight runs, about a minute)
def test_poisson_ratio_is_finite_and_physical(factorial):
    _, frame = factorial
    for nu in frame.specimen_poisson_ratio:
        assert math.isfinite(nu) and 0.0 < nu < 0.5, frame.specimen_poisson_ratio.tolist()


def test_health_lets_a_thrown_sphere_fly_and_still_stops_a_fast_one_in_contact():
    out = subprocess.run(["/usr/bin/python3", str(ROOT / "tests" / "yade_checks" / "free_flight.py")],
                         capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    cases = json.loads(out.stdout.strip().splitlines()[-1])
    assert cases["far"]["allowed"] is None and "left the domain" in cases["far"]["strict"]
    assert cases["fast"]["allowed"] is None and "moves at" in cases["fast"]["strict"]
    assert "moves at" in cases["touching_fast"]["allowed"] and "moves at" in cases["touching_fast"]["strict"]


@pytest.mark.parametrize("scene", ["ucs", "brazilian"])
def test_a_time_step_that_makes_energy_fails_the_run_by_the_energy_balance(tmp_path, scene):
    """Three times the P-wave step: the spheres gain more kinetic energy than the grips put in (the cylinder
    and the disc used to end `ok` with a strength of a few kPa: the force fell as the specimen blew apart in
    its first 100 steps).  The single-particle test runs the same check (scene_kit.EnergyBalance)."""
    out = try_scene(scene, {"timestep_safety": 3.0}, "test", 1, tmp_path, 300)
    assert out["status"] == "failed" and out["failure_class"] == "exploded", out
    assert "kinetic energy" in out["reason"] and "did on them" in out["reason"]


@pytest.fixture(scope="module")
def grained(tmp_path_factory):
    """The `test` cylinder with every free sphere its own grain and in grains of up to four (seed 1)."""
    base = tmp_path_factory.mktemp("grains")
    with ThreadPoolExecutor(2) as pool:  # two YADE runs side by side, as a test of the YADE queue may
        runs = {size: pool.submit(try_scene, "ucs", {"grain_spheres": size}, "test", 1, base, 600) for size in (1, 4)}
        return {size: run.result() for size, run in runs.items()}


def test_grains_clump_the_free_spheres_and_bond_only_across_grains(grained):
    single, grains = grained[1], grained[4]
    assert single["status"] == "ok" and grains["status"] == "ok", (single.get("reason"), grains.get("reason"))
    d, r = grains["diagnostics"], grains["responses"]
    assert single["diagnostics"]["grains"] == 0 and d["grains"] > 0
    free = r["particle_count"] - d["grip_particles"]
    assert 0.5 * free <= d["spheres_in_grains"] <= free and d["spheres_in_grains"] <= 4 * d["grains"]
    assert r["particle_count"] == single["responses"]["particle_count"]  # the same packing
    assert r["bond_count"] < single["responses"]["bond_count"]  # no bond inside a grain


def test_interlocking_grains_raise_the_cylinder_strength(grained):
    """Rigid grains cannot roll out of a damaged zone the way single spheres do (one seed; the `default`
    cylinder's 43 -> 76 MPa is in docs/specimen_tests.md)."""
    assert grained[4]["responses"]["ucs_Pa"] > 1.3 * grained[1]["responses"]["ucs_Pa"]
