"""Cone crusher section scene: the signal measures (numpy), bad chamber input, and a real short run that
feeds, crushes, discharges and shows the eccentric frequency in the mantle force."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import SCENES, requires_yade, shares_a_long_run

sys.path.insert(0, str(SCENES))
import crusher_chamber as cc  # noqa: E402

ECCENTRIC_HZ = 16.0  # the short run's eccentric speed


def test_dominant_frequency_finds_a_sine_in_noise_from_a_few_periods():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 0.3, 0.002)  # 2.4 periods at 8 Hz, sampled as the scene samples
    y = 50 + 200 * t + 10 * np.sin(2 * math.pi * 8.0 * t + 0.7) + rng.normal(0, 4, len(t))
    assert cc.dominant_frequency(t, y) == pytest.approx(8.0, rel=0.05)
    assert math.isnan(cc.dominant_frequency(t[:5], y[:5]))


def test_slope_of_a_line_and_of_too_little():
    t = np.linspace(0, 1, 11)
    assert cc.slope(t, 3 * t - 1) == pytest.approx(3.0)
    assert math.isnan(cc.slope([0.5], [1.0]))


@requires_yade
@pytest.mark.parametrize("name, text, words", [
    ("concave.csv", "r_m,z_m\n0.116,-0.005\n0.106,oops\n", "concave.csv line 3: not numbers"),
    ("concave.stl", "solid c\nfacet normal 0 0 1\nouter loop\nvertex 0.1 0 0\nvertex 0 0.12 0\nvertex 0 0 0.1\n"
     "endloop\nendfacet\nendsolid c\n", "concave.stl: not a surface of revolution about the z axis"),
])
def test_a_malformed_profile_fails_the_run_with_the_file_and_reason(tmp_path, name, text, words):
    from dem_cal.trying import try_scene

    bad = tmp_path / name
    bad.write_text(text)
    out = try_scene("cone_crusher", {"concave_profile": str(bad), "max_time_s": 0.05, "steady_start_s": 0.0},
                    "test", 0, tmp_path / "run", 600)
    assert out["status"] == "failed" and out["failure_class"] == "bad_params"
    assert words in out["reason"]


@requires_yade
@pytest.mark.parametrize("scene", ["cone_crusher", "hpgr"])
def test_a_steady_window_too_short_for_three_samples_is_refused_before_the_first_step(tmp_path, scene):
    from dem_cal.trying import try_scene

    out = try_scene(scene, {"max_time_s": 0.2, "steady_start_s": 0.2}, "test", 0, tmp_path, 600)
    assert out["status"] == "failed" and out["failure_class"] == "bad_params"
    assert "leaves fewer than three samples after steady_start_s" in out["reason"]
    assert out["diagnostics"]["steps"] == 0  # no step was spent on it


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """A test-fidelity run on the shipped STL liners, 0.4 s: the first fill settles for 0.1 s, then the mantle
    nutates at 16 Hz (4.8 cycles in the 0.3 s left, three in the steady window from 0.2 s: at 8 Hz the three
    cycles' periodogram of a 0.5 s run put the peak of the force's pulse train at 12 Hz in two of four runs)
    and spins freely."""
    from dem_cal.trying import try_scene

    sets = {"mantle_spin": "free", "eccentric_frequency_Hz": ECCENTRIC_HZ,
            "mantle_profile": "lab_mantle.stl", "concave_profile": "lab_concave_new.stl", "max_time_s": 0.4}
    return try_scene("cone_crusher", sets, "test", 1, tmp_path_factory.mktemp("cone"), 1800)


@shares_a_long_run
def test_the_mantle_yade_moves_keeps_the_close_and_open_side_settings(short_run):
    out = short_run
    assert out["status"] == "ok", out.get("reason")
    r = out["responses"]
    assert r["css_kinematic_m"] == pytest.approx(0.010, abs=1e-5)
    assert r["oss_kinematic_m"] == pytest.approx(0.016, abs=5e-5)
    # the tilt YADE integrated over the run gives the same settings
    assert r["css_measured_m"] == pytest.approx(0.010, abs=5e-5)
    assert r["oss_measured_m"] == pytest.approx(0.016, abs=5e-5)
    kin = pd.read_csv(f"{out['run_dir']}/series.csv")
    kin = kin[kin.series == "kinematics"]
    assert kin.axis_error_rad.max() < 1e-4  # the axis follows omega (e_z - a) to a tenth of a mrad
    # the lean turns round at the eccentric frequency
    start = json.loads((Path(out["run_dir"]) / "params.json").read_text())["params"]["mantle_start_s"]
    moving = kin[kin.time_s > start + 0.01]
    turn = np.unwrap(moving.lean_azimuth_rad.to_numpy())
    rate = np.polyfit(moving.time_s, turn, 1)[0] / (2 * math.pi)
    assert rate == pytest.approx(ECCENTRIC_HZ, rel=0.01)


@shares_a_long_run
def test_a_short_run_feeds_crushes_and_discharges_fragments(short_run):
    out = short_run
    assert out["status"] == "ok", out.get("reason")
    r = out["responses"]
    assert r["replaced_rocks"] >= 1 and r["broken_bond_fraction"] > 0  # at least one meta-particle broke
    # spheres wholly inside their hosts fill less of them than a dense packing does (0.64)
    assert 0.1 < r["meta_solid_fraction"] < 0.64
    assert r["discharged_pieces"] >= 2 and r["product_bonded_fraction"] > 0  # fragments left the chamber
    assert r["mass_flow_kg_s"] > 0 and r["product_p50_m"] > 0
    for key in ("power_W", "mantle_force_N", "mantle_vertical_force_N", "hydroset_pressure_Pa", "specific_energy_J_kg"):
        assert math.isfinite(r[key]), key
    assert r["power_W"] > 0 and r["mantle_vertical_force_N"] > 0
    assert r["steady_cycles"] >= 2  # so each steady mean has a standard error from the scatter between cycles
    for key in ("mass_flow_se_kg_s", "power_se_W", "hydroset_pressure_se_Pa"):
        assert r[key] > 0, key
    # the test level's softened rock: modulus and bond strength divided alike (the same strain to break)
    params = json.loads((Path(out["run_dir"]) / "params.json").read_text())["params"]
    soft = params["modulus_reduction"]
    assert soft == 5.0
    assert out["diagnostics"]["rock_young_modulus_Pa"] == pytest.approx(params["young_modulus_Pa"] / soft)
    assert out["diagnostics"]["bond_tensile_strength_Pa"] == pytest.approx(params["bond_tensile_strength_Pa"] / soft)
    series = pd.read_csv(f"{out['run_dir']}/series.csv")
    machine = series[series.series == "machine"]
    assert machine.discharged_mass_kg.is_monotonic_increasing
    assert machine.fed_mass_kg.iloc[-1] > machine.fed_mass_kg.iloc[0]  # the feed kept coming
    # every discharged piece is listed: those of the steady window give the run's own P50 and P80
    pieces = series[series.series == "product_pieces"]
    assert len(pieces) == r["discharged_pieces"]
    steady = pieces[pieces.time_s >= r["steady_window_start_s"] - 1e-12]
    for q, key in ((0.5, "product_p50_m"), (0.8, "product_p80_m")):
        assert cc.mass_percentile(steady.size_m, steady.mass_kg, q) == pytest.approx(r[key], rel=1e-9)
    # the pieces weigh what was discharged; every kilogram fed is in the machine, discharged or counted lost
    share = out["diagnostics"]["sector_share"]
    assert pieces.mass_kg.sum() == pytest.approx(machine.discharged_mass_kg.iloc[-1] * share, rel=1e-9)
    assert abs(r["mass_balance_error"]) < 0.01
    psd = series[series.series == "product_psd"]  # the steady window's product, finest sieve first
    assert psd.sieve_m.is_monotonic_increasing and psd.passing.is_monotonic_increasing
    assert psd.passing.iloc[-1] == pytest.approx(1.0)
    # the final particles carry the size of their piece (what the report colours the crusher section by):
    # never below the sphere's own diameter nor above the largest feed rock; one size per clump or fragment
    particles = series[series.series == "particles"]
    feed_max = params["size_m"] * (1 + params["size_spread"])
    assert len(particles) and (particles.piece_size_m >= 2 * particles.radius_m * (1 - 1e-9)).all()
    assert particles.piece_size_m.max() <= feed_max * 1.001
    for key in ("clump", "fragment"):
        pieces = particles[(particles[key] >= 0) & ((particles.fragment < 0) if key == "clump" else True)]
        assert (pieces.groupby(key).piece_size_m.nunique() == 1).all()


@shares_a_long_run
def test_the_mantle_force_beats_at_the_eccentric_frequency(short_run):
    r = short_run["responses"]
    assert r["pressure_frequency_Hz"] == pytest.approx(ECCENTRIC_HZ, rel=0.15)


@shares_a_long_run
def test_a_free_mantle_spins_by_the_rocks_torque_and_yade_turns_it_so(short_run):
    out = short_run
    assert out["status"] == "ok", out.get("reason")
    series = pd.read_csv(f"{out['run_dir']}/series.csv")
    machine, kin = series[series.series == "machine"], series[series.series == "kinematics"]
    t, spin, torque = (machine[c].to_numpy() for c in ("time_s", "spin_rad_s", "spin_torque_Nm"))
    params = json.loads((Path(out["run_dir"]) / "params.json").read_text())["params"]
    inertia, drag = params["mantle_inertia_kg_m2"], params["bearing_drag_Nm_s"]
    # the spin law: inertia x change of spin = the rocks' torque about the axis minus the bearing drag
    moving = t > params["mantle_start_s"] + 0.002
    dt = np.diff(t, prepend=0.0)
    assert spin[-1] == pytest.approx(np.sum(((torque - drag * spin) * dt)[moving]) / inertia, rel=0.05, abs=0.02)
    # YADE turns the mantle's facets with that spin (their angular velocity about the axis less the gyration's) ...
    at = np.interp(kin.time_s, t, spin)
    assert np.abs(kin.facet_spin_rad_s - at).max() < 0.01 * np.abs(spin).max() + 1e-6
    assert abs(kin.spin_angle_rad.iloc[-1]) > 0.01  # the rocks did turn it
    # ... but the facets stay over the sector: read back from their orientation, they have turned from where
    # the gyration alone has them by no more than one control interval's spin
    interval = 10 * out["diagnostics"]["dt_s"]
    assert np.abs(kin.facet_drift_rad).max() <= np.abs(spin).max() * interval * 1.01 + 1e-9
