"""The whole method on real YADE at the test fidelity with screening: screen -> CCD on the active factors ->
fit -> calibrate -> verification runs -> report.  Slow, with the other whole studies on real YADE
(tests/test_two_specimens.py runs the method without screening on two tests); the default tier runs
screening's mechanics on the fault scene (tests/test_cli.py)."""
import json

import pytest

from conftest import DEM_CAL, requires_yade, write_study
import subprocess

pytestmark = [requires_yade, pytest.mark.slow]

STUDY = {
    "name": "e2e", "scene": "brazilian", "fidelity": "test",
    "factors": [
        {"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 4.0e7, "unit": "Pa", "log": True},
        {"name": "young_modulus_Pa", "low": 1.5e10, "high": 6.0e10, "unit": "Pa", "log": True},
        {"name": "stiffness_ratio", "low": 0.15, "high": 0.45, "unit": "-"},
        {"name": "friction_coefficient", "low": 0.37, "high": 0.84, "unit": "-"},
    ],
    "responses": ["tensile_strength_Pa", "apparent_young_modulus_Pa", "broken_bond_fraction"],
    "plans": [{"name": "screen", "design": "plackett_burman"},
              {"name": "rsm", "design": "central_composite", "factors_from": "screen", "face": "faced", "center": 1}],
    "seed": 5,
    "executor": {"jobs": 2, "timeout_s": 300, "retries": 0},
    "surrogate": {"q2_threshold": 0.3},
    "calibration": {"verify": ["min_f1"], "replicates": 1, "budget": 0, "nsga2": {"pop_size": 24, "generations": 30},
                    "second_objective": {"w2": [0.5]}},
    "targets": [{"response": "tensile_strength_Pa", "value": 8.8, "unit": "MPa", "tolerance": 0.1},
                {"response": "apparent_young_modulus_Pa", "value": 20, "unit": "GPa", "tolerance": 0.15}],
}


def test_all_stages_reach_a_verified_report(tmp_path):
    path = write_study(tmp_path, STUDY)
    out = subprocess.run([*DEM_CAL, "all", str(path)], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "active factors (union): bond_tensile_strength_Pa" in out.stdout
    status = json.loads(subprocess.run([*DEM_CAL, "status", "--json", str(path)], capture_output=True,
                                       text=True).stdout)
    plans = {r["plan"] for r in status["runs"]}
    assert plans == {"screen", "rsm", "@validate"} and status["counts"]["failed"] == 0
    from dem_cal import load_study
    from dem_cal.store import Store

    study = load_study(path)
    with Store(study.study_dir / "store.sqlite") as store:
        screen, fitted = store.analysis("screen"), store.analysis("fit")
        cal, val = store.analysis("calibrate"), store.analysis("validate")
    # the tensile strength is driven by the bond strength: screening must find it
    assert "bond_tensile_strength_Pa" in screen["responses"]["tensile_strength_Pa"]["active"]
    assert fitted["models"]["tensile_strength_Pa@c0"]["q2"] > 0.8
    pick = cal["picks"]["min_f1"]
    assert pick["f1"] < 0.05  # the surrogates can meet both targets inside the bounds
    check = val["points"]["min_f1"]["checks"]["tensile_strength_Pa@c0"]
    # the YADE run at the pick lands near its surrogate prediction
    assert abs(check["y_sim_mean"] / check["predicted"] - 1) < 0.15
    html = (study.study_dir / "report" / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5 and "Pragmatic congruence" in html
    # rerunning `all` resumes: no new YADE run
    again = subprocess.run([*DEM_CAL, "all", str(path)], capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and "0 to run" in again.stdout
