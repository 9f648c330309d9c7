"""The HPGR scene: the floating roll's law, stop bars, pressure maps, the plug-flow relation on a
published worked example, and short real YADE runs."""
import math
import os
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT, SCENES, requires_yade, shares_a_long_run

sys.path.insert(0, str(SCENES))
import hpgr_machine as hm  # noqa: E402

LAB = ROOT / "lab_data"


def integrate(roll, force, dt, steps, x=0.0, v=0.0):
    xs = []
    for _ in range(steps):
        v, x, _ = roll.step(x, v, force, dt)
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("zeta", [0.1, 0.5, 1.0, 2.0])
def test_spring_dashpot_step_response_matches_the_analytic_one(zeta):
    m, k = 800.0, 3.0e7
    c = 2 * zeta * math.sqrt(k * m)
    roll = hm.FloatingRoll(m, c, k, preload_N=0.0, stop_bars=False)
    assert roll.natural_frequency_hz == pytest.approx(math.sqrt(k / m) / (2 * math.pi))
    assert roll.damping_ratio == pytest.approx(zeta)
    period = 1 / roll.natural_frequency_hz
    dt = period / 4000
    steps = int(3 * period / dt)
    force = 2.0e5
    xs = integrate(roll, force, dt, steps)
    t = dt * np.arange(1, steps + 1)
    exact = roll.step_response(force, t)
    assert np.max(np.abs(xs - exact)) < 2e-3 * force / k
    # the features of the response: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) below critical damping, none above
    overshoot = xs.max() / (force / k) - 1
    if zeta < 1:
        assert overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)), abs=5e-3)
    else:
        assert overshoot < 1e-3


def test_stop_bars_hold_the_roll_until_the_bed_beats_the_preload():
    roll = hm.FloatingRoll(1000.0, 2.0e4, 1.0e6, preload_N=3.0e5)
    dt = 1e-5
    assert np.all(integrate(roll, 2.9e5, dt, 2000) == 0.0)  # below the preload: stays on the bars
    xs = integrate(roll, 3.5e5, dt, 5000)  # above it: opens towards (F - F0)/k
    assert xs[-1] > 0 and np.all(np.diff(xs) >= -1e-15)
    # the bed goes away: the roll comes back and stops on the bars, never beyond them
    back = integrate(roll, 0.0, dt, 20000, x=xs[-1], v=0.0)
    assert back.min() == 0.0 and back[-1] == 0.0
    v, x, on_stop = roll.step(0.0, -1.0, 0.0, dt)
    assert (v, x, on_stop) == (0.0, 0.0, True)


def test_floating_roll_rejects_impossible_values():
    with pytest.raises(ValueError, match="m > 0"):
        hm.FloatingRoll(0.0, 1.0, 1.0, 0.0)
    with pytest.raises(ValueError):
        hm.FloatingRoll(1.0, -1.0, 1.0, 0.0)


@pytest.mark.parametrize("side", [1, -1])
def test_pressure_map_integrates_to_the_total_roll_force(side):
    rng = np.random.default_rng(5)
    R, width = 0.375, 0.05
    centre = (-side * (R + 0.01), 0.0)
    theta = rng.uniform(-0.3, 0.5, 400)
    y = rng.uniform(0, width, 400)
    # contact points on the surface facing the gap, forces pressing in with some shear
    n = np.column_stack([side * np.cos(theta), np.zeros_like(theta), np.sin(theta)])
    points = np.column_stack([centre[0] + R * n[:, 0], y, centre[1] + R * n[:, 2]])
    t = side * np.column_stack([n[:, 2], np.zeros_like(theta), -n[:, 0]])
    forces = -rng.uniform(10, 100, (400, 1)) * n + rng.uniform(-20, 20, (400, 1)) * t
    pmap = hm.PressureMap(R, width, angle_bin_rad=0.002, width_bins=5)
    pmap.add(centre, side, points[:200], forces[:200])
    pmap.add(centre, side, points[200:], forces[200:])
    mean_force = forces[:, [0, 2]].sum(axis=0) / 2
    assert pmap.force_sum / pmap.snapshots == pytest.approx(mean_force)
    assert pmap.total_force_xz(side) == pytest.approx(mean_force, rel=2e-3)
    assert pmap.unmapped_N == 0.0
    normal, shear = pmap.stresses()
    assert normal.min() >= 0 and normal.sum() > 0  # compressive positive
    # a map's segments times their areas give the normal load back
    assert (normal * pmap.segment_area()).sum() * 2 == pytest.approx(-(forces[:, [0, 2]] * n[:, [0, 2]]).sum(), rel=1e-9)


def test_peak_and_shear_reversal_angles_of_a_known_profile():
    angles = np.linspace(-0.1, 0.3, 81)
    normal = np.exp(-((angles - 0.05) / 0.04) ** 2)
    shear = -(angles - 0.03) * normal  # changes sign at 0.03 rad
    assert hm.peak_angle(angles, normal) == pytest.approx(0.05, abs=0.003)
    assert hm.shear_reversal_angle(angles, normal, shear) == pytest.approx(0.03, abs=1e-9)


def test_plug_flow_relation_on_the_torres_casali_worked_example():
    rows = pd.read_csv(LAB / "hpgr_torres_casali_2009_worked_example.csv", comment="#").set_index("symbol")
    v = rows["value"].astype(float)
    mass_flow = hm.plug_flow_mass_flow(v["delta"] * 1e3, v["s0"], v["L"], v["U"])  # t/m^3 -> kg/m^3
    assert mass_flow * 3.6 == pytest.approx(v["Gs"], abs=0.05)  # 186.3 t/h
    model = hm.torres_casali(v["D"], v["L"], v["RP"] * 1e5, v["rho_a"] * 1e3, v["s0"], v["U"], v["delta"] * 1e3)
    assert math.degrees(model["nip_angle_rad"]) == pytest.approx(v["a_IP"], abs=0.05)
    assert model["mass_flow_kg_s"] * 3.6 == pytest.approx(v["Gs"], abs=0.05)
    assert model["force_N"] / 1e3 == pytest.approx(v["F"], rel=1e-9)
    assert model["power_W"] / 1e3 == pytest.approx(v["P"], rel=5e-3)  # the printed angle is rounded
    assert v["P"] / v["Gs"] == pytest.approx(v["W"], abs=0.005)  # the paper's own W = P/Gs, kWh/t
    assert model["specific_energy_J_kg"] / 3600 == pytest.approx(v["P"] / v["Gs"], rel=5e-3)
    assert model["critical_size_m"] == pytest.approx(v["x_c"], abs=0.005)
    assert model["compression_height_m"] == pytest.approx(v["z*"], abs=0.005)


def test_wedge_between_the_rolls():
    assert hm.wedge_half_width(0.0, 0.375, 0.01) == pytest.approx(0.005)
    z = 0.1
    assert hm.wedge_half_width(z, 0.375, 0.01) == pytest.approx(0.005 + 0.375 - math.sqrt(0.375 ** 2 - z ** 2))


def test_the_batch_standard_error_sees_correlated_samples_the_plain_one_does_not():
    import scene_kit

    rng = np.random.default_rng(5)
    white = rng.normal(size=400)
    naive = white.std(ddof=1) / math.sqrt(len(white))
    assert 0.5 * naive < scene_kit.batch_standard_error(white) < 2 * naive
    walk = np.zeros(400)  # AR(1) at 0.99: neighbouring samples nearly equal, as roll torques 2 ms apart
    for k in range(1, 400):
        walk[k] = 0.99 * walk[k - 1] + rng.normal()
    assert scene_kit.batch_standard_error(walk) > 3 * walk.std(ddof=1) / math.sqrt(len(walk))
    assert math.isnan(scene_kit.batch_standard_error(white[:9]))  # fewer than two samples a batch


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A short test-fidelity run: the rolls start at 0.03 s, reach speed at 0.08 s, the bed opens the roll;
    steady from 0.12 s to 0.18 s."""
    from dem_cal.trying import try_scene

    work = tmp_path_factory.mktemp("hpgr")
    return try_scene("hpgr", {"max_time_s": 0.18, "steady_start_s": 0.12}, "test", 2, work, 1200)


@shares_a_long_run
def test_a_short_run_opens_the_floating_roll_and_passes_material(short_run):
    out = short_run
    assert out["status"] == "ok", out.get("reason")
    r = out["responses"]
    assert r["working_gap_m"] > 0.009 + 0.002  # away from the stop bars under load
    assert r["stop_bar_fraction"] < 0.5
    assert r["mass_flow_kg_s"] > 0 and r["flake_density_kg_m3"] > 0
    for key in ("power_W", "pressing_force_N", "drive_torque_fixed_Nm", "drive_torque_floating_Nm", "specific_energy_J_kg",
                "peak_pressure_Pa", "plug_flow_mass_flow_kg_s"):
        assert math.isfinite(r[key]), key
    assert r["power_W"] > 0 and r["pressing_force_N"] > 0
    for key in ("drive_torque_fixed_se_Nm", "drive_torque_floating_se_Nm", "power_se_W"):
        assert r[key] > 0, key  # each steady mean with its batch standard error
    assert r["ejected_mass_fraction"] < 0.05  # rocks shot out of the nip stay a small share of the feed
    assert abs(r["mass_balance_error"]) < 0.01  # every kilogram fed is in the machine or went through
    # the bed's force on the floating roll is in the preload's range (330 kN + spring), not absurd
    assert 0.3 * 3.3e5 < r["pressing_force_N"] < 3 * 3.3e5
    series = pd.read_csv(f"{out['run_dir']}/series.csv")
    roll = series[series.series == "roll"]
    assert roll.gap_m.iloc[0] == pytest.approx(0.009) and roll.gap_m.max() > 0.011
    assert (roll.gap_m >= 0.009 - 1e-12).all()  # the stop bars
    passed = series[series.series == "throughput"]
    assert passed.passed_mass_kg.is_monotonic_increasing and passed.passed_mass_kg.iloc[-1] > 0


@shares_a_long_run
def test_the_pressure_map_of_a_real_run_adds_up_to_the_roll_force(short_run):
    import json

    result = json.load(open(f"{short_run['run_dir']}/result.json"))
    check = result["diagnostics"]["map_force_floating_N"]
    assert check["unmapped"] == 0.0
    # the contacts' forces are YADE's own force on the roll's facets...
    assert check["contacts"] == pytest.approx(check["sumForces"], rel=1e-6)
    # ...and the binned stresses times the segment areas give them back
    assert check["rebuilt_from_map"][0] == pytest.approx(check["contacts"][0], rel=0.01)
    series = pd.read_csv(f"{short_run['run_dir']}/series.csv")
    profile = series[(series.series == "angle_profile") & (series.roll == 1)]
    peak = profile.angle_rad[profile.normal_stress_Pa.idxmax()]
    assert -0.05 < peak < 0.4  # the pressure peaks just above the neutral line


@shares_a_long_run
def test_the_drive_torques_are_the_shear_stresses_arm_and_add_up_to_the_power(short_run):
    """Each roll's drive torque is -R tau A summed over its pressure map (a normal stress has no arm): the
    roll drives the bed in on the feed side of the neutral angle and takes some back below it. The two
    drives at omega are the power, and the power over the mass flow the specific energy."""
    import json

    r = short_run["responses"]
    result = json.load(open(f"{short_run['run_dir']}/result.json"))
    p = {n: s["default"] for n, s in json.loads((SCENES / "hpgr.json").read_text())["parameters"].items()}
    omega = p["roll_speed_m_s"] / (p["roll_diameter_m"] / 2)
    assert r["power_W"] == pytest.approx((r["drive_torque_fixed_Nm"] + r["drive_torque_floating_Nm"]) * omega,
                                         rel=1e-9)
    assert r["specific_energy_J_kg"] == pytest.approx(r["power_W"] / r["mass_flow_kg_s"], rel=1e-9)
    for name, check in result["diagnostics"]["map_drive_torque_Nm"].items():
        # the map's segments at the roll radius against the contacts at their own radius (facets, overlaps)
        assert check["rebuilt_from_map"] == pytest.approx(check["contacts"], rel=0.01, abs=1.0), name
        assert check["driving"] > 0 > check["given_back"], name
        assert check["driving"] + check["given_back"] == pytest.approx(check["rebuilt_from_map"], rel=1e-9)


@requires_yade
@pytest.mark.slow
def test_breakable_rocks_break_in_the_nip(tmp_path):
    from dem_cal.trying import try_scene

    out = try_scene("hpgr", {"max_time_s": 0.3, "steady_start_s": 0.2, "breakable_fraction": 0.3,
                             "sphere_radius_m": 0.0025}, "test", 2, tmp_path, 1800)
    assert out["status"] == "ok", out.get("reason")
    r = out["responses"]
    assert r["working_gap_m"] > 0.009 and r["mass_flow_kg_s"] > 0
    # meta-particles that went through the gap lost some of their bonds
    assert 0 < r["broken_bond_fraction"] < 1


@requires_yade
def test_the_conical_damage_contact_crushes_where_hertz_stays_elastic():
    """A rock sphere of the scene's material pressed 0.2 mm onto a roll facet and back: Hertz-Mindlin gives
    the overlap back; the conical damage model keeps most of it (the asperity crushed) at a lower force."""
    import json
    import subprocess

    script = ROOT / "tests" / "yade_checks" / "contact_yield.py"
    out = {}
    for model in ("hertz_mindlin", "conical_damage"):
        run = subprocess.run(["/usr/bin/python3", str(script), model, "3.0e8"], capture_output=True, text=True,
                             timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})  # OpenMP on busy cores: >300 s
        assert run.returncode == 0, run.stderr[-2000:]
        out[model] = json.loads(run.stdout.strip().splitlines()[-1])
    assert abs(out["hertz_mindlin"]["residual_overlap_m"]) < 2e-6
    assert out["conical_damage"]["residual_overlap_m"] > 0.5 * 2e-4
    assert 0 < out["conical_damage"]["peak_force_N"] < 0.5 * out["hertz_mindlin"]["peak_force_N"]


@requires_yade
@pytest.mark.slow
def test_a_short_run_with_conical_damage_contacts_passes_material(tmp_path):
    from dem_cal.trying import try_scene

    out = try_scene("hpgr", {"max_time_s": 0.22, "steady_start_s": 0.14, "contact_model": "conical_damage",
                             "contact_yield_stress_Pa": 3.0e8}, "test", 2, tmp_path, 1200)
    assert out["status"] == "ok", out.get("reason")
    r = out["responses"]
    assert r["mass_flow_kg_s"] > 0 and r["working_gap_m"] > 0.009
    assert math.isfinite(r["power_W"]) and r["power_W"] > 0 and r["pressing_force_N"] > 0
    assert r["ejected_mass_fraction"] < 0.05


def test_the_machine_scales_the_floating_roll_to_the_slice_and_refuses_a_slice_wider_than_the_roll():
    import json

    p = {n: s["default"] for n, s in json.loads((SCENES / "hpgr.json").read_text())["parameters"].items()}
    p = {**p, "edges": "slice"}
    m = hm.Machine(p)
    assert m.scale == pytest.approx(p["slice_width_m"] / p["roll_width_m"])
    full = hm.Machine({**p, "edges": "open"})  # the whole width: the same machine, unscaled
    assert full.scale == 1.0 and m.law.natural_frequency_hz == pytest.approx(full.law.natural_frequency_hz)
    assert m.x_float0 - m.x_fixed == pytest.approx(2 * m.R + p["start_gap_m"])
    with pytest.raises(ValueError, match="wider than the roll"):
        hm.Machine({**p, "slice_width_m": 2 * p["roll_width_m"]})
