"""One study, two tests: a Brazilian disc and a UCS cylinder share the bond factors (conditions that name
their scene).  The study file is checked per scene; a real test-level study goes through the whole method
(design, fit, calibration, verification of both tests at the pick, report), in the slow tier with the other
whole studies on real YADE (screening is tests/test_pipeline.py's)."""
import json
import subprocess

import pytest

from conftest import DEM_CAL, requires_yade, write_study
from dem_cal import load_study
from dem_cal.errors import StudyError
from dem_cal.planning import expand

STUDY = {
    "name": "two_specimens", "scene": "brazilian", "fidelity": "test",
    "fixed": {"density_kg_m3": 2650.0, "assumed_poisson_ratio": 0.22},
    "factors": [
        {"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 4.0e7, "unit": "Pa", "log": True},
        {"name": "young_modulus_Pa", "low": 1.5e10, "high": 6.0e10, "unit": "Pa", "log": True},
    ],
    "conditions": [{"name": "disc"}, {"name": "cylinder", "scene": "ucs"}],
    "responses": ["tensile_strength_Pa", "ucs_Pa", "specimen_young_modulus_Pa", "broken_bond_fraction"],
    "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 6, "seed": 3}],
    "seed": 5,
    "executor": {"jobs": 2, "timeout_s": 300, "retries": 0},
    "surrogate": {"terms": "linear", "q2_threshold": 0.3},  # six points: strengths and moduli near linear in log
    # a 1 % Delta on sigma_t (seed scatter ~20 % at this level): the first verification misses and the budget
    # buys one sequential round (2 design points at both tests + the pick at both: 6 runs)
    "calibration": {"verify": ["min_f1"], "replicates": 1, "budget": 6},
    "targets": [{"response": "tensile_strength_Pa", "value": 6.0, "unit": "MPa", "tolerance": 0.01},
                {"response": "ucs_Pa", "condition": "cylinder", "value": 25.0, "unit": "MPa", "tolerance": 0.15},
                {"response": "specimen_young_modulus_Pa", "value": 20.0, "unit": "GPa", "tolerance": 0.15}],
}


def test_each_condition_runs_its_own_scene_with_the_shared_factors(tmp_path):
    study = load_study(write_study(tmp_path, STUDY))
    assert [s.name for s in study.scenes] == ["brazilian", "ucs"]
    runs = {r["run_id"]: r for pp in expand(study) for r in pp.runs}
    by_scene = {s: [r for r in runs.values() if r["scene"] == s] for s in ("brazilian", "ucs")}
    assert len(by_scene["brazilian"]) == len(by_scene["ucs"]) == 6
    # the factors reach both scenes; a fixed value reaches the scene that has it
    assert {r["params"]["young_modulus_Pa"] for r in by_scene["ucs"]} == \
        {r["params"]["young_modulus_Pa"] for r in by_scene["brazilian"]}
    assert "assumed_poisson_ratio" not in by_scene["ucs"][0]["params"]
    assert by_scene["ucs"][0]["params"]["height_m"] == 0.04  # the ucs scene's own test level
    assert study.measures("cylinder", "ucs_Pa") and not study.measures("disc", "ucs_Pa")


@pytest.mark.parametrize("change, where, words", [
    (lambda s: s["conditions"][1].update(scene="nope"), "conditions[1].scene", "unknown scene 'nope'"),
    (lambda s: s["factors"].append({"name": "thickness_m", "low": 0.01, "high": 0.02, "unit": "m"}),
     "factors[2].name", "'thickness_m' is not a parameter of scene 'ucs'"),
    (lambda s: s["conditions"][1].update(thickness_m=0.01), "conditions[1].thickness_m",
     "not a parameter of scene 'ucs'"),
    (lambda s: s["targets"][1].update(condition="disc"), "targets[1].response",
     "no condition it applies to measures 'ucs_Pa'"),
    (lambda s: s["responses"].append("mass_flow_kg_s"), "responses[4]", "not a response of scene"),
])
def test_a_test_that_cannot_measure_or_take_a_value_is_refused_by_name(tmp_path, change, where, words):
    data = json.loads(json.dumps(STUDY))
    change(data)
    with pytest.raises(StudyError) as err:
        load_study(write_study(tmp_path, data))
    assert where in str(err.value) and words in str(err.value)


@requires_yade
@pytest.mark.slow
def test_a_disc_and_a_cylinder_calibrate_together_and_both_are_verified(tmp_path):
    """The whole method on two tests: plan -> runs -> fit -> calibrate -> verification -> a sequential round
    -> report (resuming a study is tests/test_resume.py's)."""
    path = write_study(tmp_path, STUDY)
    out = subprocess.run([*DEM_CAL, "all", str(path)], capture_output=True, text=True, timeout=1200)
    assert out.returncode in (0, 4), out.stderr[-3000:]  # 4: verified, not congruent
    status = json.loads(subprocess.run([*DEM_CAL, "status", "--json", str(path)], capture_output=True,
                                       text=True).stdout)
    assert {r["plan"] for r in status["runs"]} == {"lhs", "@round1", "@validate"}
    assert status["counts"]["failed"] == 0 and "round 1: 2 points, 6 runs" in out.stdout
    from dem_cal.store import Store

    study = load_study(path)
    with Store(study.study_dir / "store.sqlite") as store:
        fitted, val = store.analysis("fit"), store.analysis("validate")
    assert {"tensile_strength_Pa@disc", "ucs_Pa@cylinder", "specimen_young_modulus_Pa@cylinder"} <= set(
        fitted["models"])
    assert "ucs_Pa@disc" not in fitted["models"] and "tensile_strength_Pa@cylinder" not in fitted["models"]
    # UCS rises with the bond strength across the design (a bonded rock, not a pile)
    assert fitted["models"]["ucs_Pa@cylinder"]["q2"] > 0.5
    checks = val["points"]["min_f1"]["checks"]
    assert set(checks) == {"tensile_strength_Pa@disc", "ucs_Pa@cylinder", "specimen_young_modulus_Pa@cylinder"}
    assert all(len(c["y_sim_runs"]) == 1 and c["y_sim_mean"] > 0 for c in checks.values())
    assert [r["round"] for r in val["rounds"]] == [1] and val["round_runs"] == 6
    html = (study.study_dir / "report" / "report.html").read_text()
    assert "brazilian, ucs" in html and "ucs_Pa@cylinder" in html and "Pragmatic congruence" in html
    assert "Sequential rounds: 1, 6 runs" in html
    assert html.count("data:image/png;base64,") >= 5
