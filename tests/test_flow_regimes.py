"""A two-regime flow-device study from plan to report: every point runs at both sliding-plane angles,
targets come one per regime from a lab file, and congruence is judged in both regimes at once."""
import json
import subprocess

import pytest

from conftest import DEM_CAL, requires_yade, write_study

pytestmark = [requires_yade, pytest.mark.slow]  # a whole study on real YADE

LAB = """# source: synthetic regime file for a dem-cal test (format of lab_data/README.md, not a measurement)
regime,plane_angle_deg,mass_flow_rate_kg_s_mean,mass_flow_rate_kg_s_std,mass_flow_rate_kg_s_n,repose_angle_deg_mean,repose_angle_deg_std,repose_angle_deg_n
steep,40,1.3,0.15,3,30,4,3
shallow,30,1.3,0.15,3,30,4,3
"""

STUDY = {
    "name": "regimes", "scene": "flow_device", "fidelity": "test",
    "fixed": {"clump_count": 150, "clump_spheres": 1, "shape_stl": "sphere.stl", "max_time_s": 2.5},
    "factors": [{"name": "friction_coefficient", "low": 0.2, "high": 0.8, "unit": "-"},
                {"name": "rolling_friction_coefficient", "low": 0.0, "high": 0.2, "unit": "-"}],
    "conditions": [{"name": "steep", "plane_angle_rad": 0.698}, {"name": "shallow", "plane_angle_rad": 0.524}],
    "responses": ["mass_flow_kg_s", "repose_angle_rad"],
    "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 5, "seed": 2}],
    "seed": 4,
    "executor": {"jobs": 2, "timeout_s": 300, "retries": 0},
    # five points per regime: the Q^2 gate is not what this test is about
    "surrogate": {"terms": "linear", "selection": None, "q2_threshold": -1.0e6},
    "calibration": {"verify": ["min_f1"], "replicates": 1, "budget": 0, "nsga2": {"pop_size": 16, "generations": 10}},
    "targets": [
        {"response": "mass_flow_kg_s", "file": "regimes.csv", "per_condition": "regime",
         "column": "mass_flow_rate_kg_s_mean", "scatter_column": "mass_flow_rate_kg_s_std", "unit": "kg/s"},
        {"response": "repose_angle_rad", "file": "regimes.csv", "per_condition": "regime",
         "column": "repose_angle_deg_mean", "scatter_column": "repose_angle_deg_std", "unit": "deg"},
    ],
}


def test_two_regime_study_goes_from_plan_to_report(tmp_path):
    (tmp_path / "regimes.csv").write_text(LAB)
    path = write_study(tmp_path, STUDY)
    out = subprocess.run([*DEM_CAL, "all", str(path)], capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    status = json.loads(subprocess.run([*DEM_CAL, "status", "--json", str(path)], capture_output=True,
                                       text=True).stdout)
    runs = [r for r in status["runs"] if r["plan"] == "lhs"]
    assert len(runs) == 10 and {r["condition"] for r in runs} == {"steep", "shallow"}
    assert status["counts"]["failed"] == 0

    from dem_cal import load_study
    from dem_cal.store import Store

    study = load_study(path)
    # one target per regime, Delta = 2 sigma of the regime's row, in SI
    deltas = {(t.response, t.condition): (t.values_si[0], t.tolerance) for t in study.targets}
    assert deltas[("repose_angle_rad", "steep")] == pytest.approx((0.5236, 0.1396), rel=1e-3)
    with Store(study.study_dir / "store.sqlite") as store:
        fitted, val = store.analysis("fit"), store.analysis("validate")
    assert set(fitted["models"]) >= {f"{r}@{c}" for r in STUDY["responses"] for c in ("steep", "shallow")}
    checks = val["points"]["min_f1"]["checks"]
    assert set(checks) == {f"{r}@{c}" for r in STUDY["responses"] for c in ("steep", "shallow")}
    # congruent overall only if congruent in every regime
    point = val["points"]["min_f1"]
    assert point["congruent"] == all(c["congruent"] for c in checks.values())
    html = (study.study_dir / "report" / "report.html").read_text()
    assert "steep" in html and "shallow" in html
