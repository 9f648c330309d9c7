"""Held-out conditions (predicted at verification, never calibrated on), the report's expectation
checks, and the lab units of HPGR data.  Orchestration only: the fault-injection scene computes
y = x^2 and simulates nothing."""
import math

import pandas as pd
import pytest

from conftest import cli_in_process, write_study


def holdout_study(**overrides) -> dict:
    data = {
        "name": "held_out", "scene": "faulty", "fidelity": "test",
        "factors": [{"name": "x", "low": 0.5, "high": 2.0, "unit": "m"}],
        "conditions": [{"name": "fit_here", "sleep_s": 0.0},
                       {"name": "predict_here", "sleep_s": 0.01, "holdout": True}],
        "responses": ["y"],
        "plans": [{"name": "ff", "design": "full_factorial", "levels": 5}],
        "surrogate": {"kind": "polynomial", "terms": "quadratic", "selection": None, "q2_threshold": -1e9},
        "calibration": {"verify": ["min_f1"], "replicates": 1, "budget": 0},
        "executor": {"jobs": 2, "threads_per_job": 1, "timeout_s": 120, "retries": 0},
        # the lab says y = 1.44 where the model is fitted, and 1.0 at the held-out test: the
        # calibrated x = 1.2 predicts 1.44 there, which the held-out check must call a miss
        "targets": [{"response": "y", "condition": "fit_here", "value": 1.44, "unit": "-",
                     "tolerance_kind": "relative", "tolerance": 0.05},
                    {"response": "y", "condition": "predict_here", "value": 1.0, "unit": "-",
                     "tolerance_kind": "relative", "tolerance": 0.05}],
    }
    data.update(overrides)
    return data


def test_held_out_conditions_are_predicted_not_calibrated_on(tmp_path, fault_scenes):
    from dem_cal import load_study
    from dem_cal.results import results_frame
    from dem_cal.store import Store

    path = write_study(tmp_path, holdout_study())
    out = cli_in_process("all", path)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    study = load_study(path)
    frame = results_frame(study)
    design = frame[~frame.plan.str.startswith("@")]
    assert set(design.condition) == {"fit_here"} and len(design) == 5  # the design skips the held-out test
    verification = frame[frame.plan == "@validate"]
    assert set(verification.condition) == {"fit_here", "predict_here"}  # the verification predicts it
    with Store(study.study_dir / "store.sqlite") as store:
        cal, val = store.analysis("calibrate"), store.analysis("validate")
    assert cal["picks"]["min_f1"]["natural"]["x"] == pytest.approx(1.2, abs=0.02)  # fitted on fit_here only
    point = val["points"]["min_f1"]
    assert point["checks"]["y@fit_here"]["congruent"] and not point["checks"]["y@fit_here"]["held_out"]
    assert point["checks"]["y@predict_here"]["held_out"]
    assert point["held_out_congruent"] == {"y@predict_here": False}  # 1.44 is not 1.0 +- 5 %
    assert val["congruent"] == {"min_f1": True}  # judged on what it was calibrated on
    html = (study.study_dir / "report" / "report.html").read_text()
    assert "Held-out predictions (min_f1): 0 of 1 congruent" in html
    assert "Predicted against measured" in html


def test_a_check_only_target_is_not_an_objective_but_is_verified(tmp_path, fault_scenes):
    """A target with calibrate: false (here one that would pull x to 1.0) leaves the calibration alone
    and is checked at verification like a held-out one."""
    from dem_cal.calibration import _target_pairs
    from dem_cal.study import load_study

    data = holdout_study(conditions=[{"name": "fit_here", "sleep_s": 0.0}])
    data["targets"] = [data["targets"][0], {"response": "y", "condition": "fit_here", "value": 1.0, "unit": "-",
                                            "tolerance_kind": "relative", "tolerance": 0.05, "calibrate": False}]
    study = load_study(write_study(tmp_path, data))
    assert [t.calibrate for t in study.targets] == [True, False]
    assert [(t.values_si[0], c) for t, c in _target_pairs(study)] == [(1.44, "fit_here")]
    assert len(_target_pairs(study, holdout=True)) == 2
    data["targets"] = [data["targets"][1]]
    from dem_cal.errors import StudyError

    with pytest.raises(StudyError, match="targets.*at least one must be calibrated on"):
        load_study(write_study(tmp_path, data))


def test_a_study_needs_a_condition_that_is_not_held_out(tmp_path, fault_scenes):
    from dem_cal.errors import StudyError
    from dem_cal.study import load_study

    data = holdout_study(conditions=[{"name": "only", "sleep_s": 0.0, "holdout": True}])
    with pytest.raises(StudyError, match="every condition is held out"):
        load_study(write_study(tmp_path, data))


def test_expectations_are_checked_in_the_study_file(tmp_path, fault_scenes):
    from dem_cal.errors import StudyError
    from dem_cal.study import load_study

    good = {"expectations": [{"x": "x", "response": "y", "trend": "increasing"}]}
    load_study(write_study(tmp_path, holdout_study(report=good)))
    fixed = {"expectations": [{"x": "mode", "response": "y", "trend": "increasing"}]}
    with pytest.raises(StudyError, match=r"report.expectations\[0\].x.*factor or take two or more values"):
        load_study(write_study(tmp_path, holdout_study(report=fixed)))
    unknown = {"expectations": [{"x": "x", "response": "z", "trend": "increasing"}]}
    with pytest.raises(StudyError, match=r"report.expectations\[0\].response"):
        load_study(write_study(tmp_path, holdout_study(report=unknown)))


def test_the_hpgr_cheek_plate_study_needs_the_order_of_its_choices(tmp_path):
    from dem_cal.errors import StudyError
    from dem_cal.study import load_study
    import yaml
    from conftest import ROOT

    data = yaml.safe_load((ROOT / "examples" / "hpgr_cheek_plates.yaml").read_text())
    del data["report"]["expectations"][0]["order"]
    with pytest.raises(StudyError, match=r"expectations\[0\].order.*\['cheek_plates', 'open'\]"):
        load_study(write_study(tmp_path, data), study_dir=tmp_path / "s")


def test_expectation_verdicts_from_the_level_means(tmp_path, fault_scenes):
    from dem_cal.tables import expectation_table
    from dem_cal.study import load_study

    spec = {"expectations": [{"x": "x", "response": "y", "trend": "increasing"},
                             {"x": "x", "response": "y", "trend": "decreasing"}]}
    study = load_study(write_study(tmp_path, holdout_study(report=spec)))
    rows = [{"plan": "ff", "status": "ok", "x": x, "y": y} for x, y in
            [(0.5, 1.0), (0.5, 1.2), (1.0, 2.0), (2.0, 1.9), (3.0, 5.0)]]
    table = expectation_table(study, pd.DataFrame(rows))
    # means 1.1, 2.0, 1.9, 5.0: up, down, up -> not at every step, but mostly (rho 0.8)
    assert list(table.verdict) == ["mostly", "does not hold"]
    assert table["x=0.5"].iloc[0] == pytest.approx(1.1)
    # two runs at 0.5 give a standard error (sd 0.141 / sqrt 2 = 0.1); one run gives none, and its steps
    # cannot be told from noise: none of the three is counted as beyond 2 SE
    assert table["SE x=0.5"].iloc[0] == pytest.approx(0.1)
    assert math.isnan(table["SE x=1"].iloc[0])
    assert list(table["steps beyond 2 SE"]) == ["0 of 3", "0 of 3"]
    monotone = pd.DataFrame([{"plan": "ff", "status": "ok", "x": x, "y": x * x} for x in (0.5, 1.0, 2.0)])
    assert list(expectation_table(study, monotone).verdict) == ["holds", "does not hold"]
    # two seeds a level, SE 0.1 each: 1.0 -> 1.1 is within 2 SE of the difference (0.28), 1.1 -> 2.0 is not
    seeds = pd.DataFrame([{"plan": "ff", "status": "ok", "x": x, "y": m + d} for x, m in ((0.5, 1.0), (1.0, 1.1),
                                                                                     (2.0, 2.0)) for d in (-0.1, 0.1)])
    table = expectation_table(study, seeds)
    assert list(table["steps beyond 2 SE"]) == ["1 of 2", "1 of 2"]
    assert table["SE x=2"].iloc[0] == pytest.approx(0.1)


def test_an_expectation_above_a_threshold_judges_only_the_levels_beyond_it(tmp_path, fault_scenes):
    """Capacity that rises with speed and then falls: 'decreasing above' the optimum holds, overall it does not."""
    from dem_cal.tables import expectation_table
    from dem_cal.study import load_study

    spec = {"expectations": [{"x": "x", "response": "y", "trend": "decreasing", "above": 1.0},
                             {"x": "x", "response": "y", "trend": "decreasing"}]}
    study = load_study(write_study(tmp_path, holdout_study(report=spec)))
    rows = pd.DataFrame([{"plan": "ff", "status": "ok", "x": x, "y": y}
                         for x, y in [(0.5, 1.0), (1.0, 3.0), (2.0, 2.5), (3.0, 2.0)]])
    table = expectation_table(study, rows)
    assert list(table.verdict) == ["holds", "does not hold"]
    assert table.expectation.iloc[0] == "y decreasing with x above 1"
    assert "x=0.5" not in table.columns or math.isnan(table["x=0.5"].iloc[0])
    # the levels read left to right in their order, though the first row starts above 0.5
    assert [c for c in table.columns if c.startswith("x=")] == ["x=0.5", "x=1", "x=2", "x=3"]


def test_an_expectation_may_compare_some_values_of_a_choice(tmp_path):
    from dem_cal.errors import StudyError
    from dem_cal.study import load_study
    import yaml
    from conftest import ROOT

    data = yaml.safe_load((ROOT / "examples" / "hpgr_cheek_plates.yaml").read_text())
    data["report"]["expectations"][0]["order"] = ["open", "shut"]
    with pytest.raises(StudyError, match=r"expectations\[0\].order.*list two or more of them"):
        load_study(write_study(tmp_path, data), study_dir=tmp_path / "s")
    data["report"]["expectations"][0]["order"] = ["cheek_plates", "open"]
    data["report"]["expectations"][0]["above"] = 1.0
    with pytest.raises(StudyError, match=r"expectations\[0\].above.*not a number"):
        load_study(write_study(tmp_path, data), study_dir=tmp_path / "s")


@pytest.mark.parametrize("unit, value, si", [("t/h", 36.0, 10.0), ("kWh/t", 1.0, 3600.0), ("N/mm^2", 2.0, 2.0e6),
                                             ("t/m^3", 2.5, 2500.0), ("t s/(h m^3)", 200.0, 200 / 3.6),
                                             ("kW", 7.5, 7500.0)])
def test_hpgr_lab_units_convert_to_si(unit, value, si):
    from dem_cal.units import UNIT_FACTORS

    assert value * UNIT_FACTORS[unit] == pytest.approx(si)


def test_declared_heat_maps_are_drawn_one_panel_per_group(tmp_path, fault_scenes):
    import dataclasses

    from dem_cal.report import _Figures, _maps
    from dem_cal.study import load_study

    study = load_study(write_study(tmp_path, holdout_study()))
    study.scene = dataclasses.replace(study.scene, maps={"pmap": ["angle_rad", "y_m", "normal_stress_Pa", "roll"]})
    run = study.study_dir / "runs" / "r1"
    run.mkdir(parents=True)
    lines = ["series,roll,angle_rad,y_m,normal_stress_Pa"]
    lines += [f"pmap,{k},{a},{y},{k * 10 + a + y}" for k in (0, 1) for a in (0.0, 0.1, 0.2) for y in (0.01, 0.03)]
    (run / "series.csv").write_text("\n".join(lines) + "\n")
    figs = _Figures(tmp_path / "figs")
    _maps(figs, study, pd.Series({"run_id": "r1", "point_kind": "factorial", "condition": "fit_here"}))
    blocks = figs.take()
    assert len(blocks) == 1 and "pmap of run r1" in blocks[0]["caption"]
    assert (tmp_path / "figs" / "map_pmap.png").stat().st_size > 1000
