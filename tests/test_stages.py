"""fit -> calibrate -> validate -> report on the fault-injection scene (y = x^2, no physics claimed):
the quality gate, the picked point, the verification runs and the report."""
import dataclasses

import numpy as np
import pytest

from conftest import write_study
from dem_cal import load_study, run
from dem_cal.analysis import fit
from dem_cal.calibration import calibrate, validate
from dem_cal.errors import QualityGateError
from dem_cal.report import report



def study(tmp_path, terms):
    return load_study(write_study(tmp_path, {
        "name": "stages", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
        "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 7, "seed": 2}],
        "surrogate": {"terms": terms, "q2_threshold": 0.9},
        "calibration": {"replicates": 1, "verify": ["min_f1"], "nsga2": {"pop_size": 12, "generations": 10}},
        "targets": [{"response": "y", "value": 2.25, "unit": "-", "tolerance": 0.02}],
        "executor": {"jobs": 2}}))


def test_calibrate_refuses_a_poor_surrogate(tmp_path, fault_scenes):
    st = study(tmp_path, ["x^3"])  # y = x^2 seen through a pure cubic: a poor model
    run(st)
    q2 = fit(st)["models"]["y@c0"]["q2"]
    assert q2 < 0.9
    with pytest.raises(QualityGateError, match=r"'y' at condition 'c0' has Q\^2 = .*Augment the design"):
        calibrate(st)


def test_calibrate_validate_and_report(tmp_path, fault_scenes):
    st = study(tmp_path, "quadratic")
    run(st)
    assert fit(st)["models"]["y@c0"]["q2"] == pytest.approx(1.0)
    cal = calibrate(st)
    x = cal["picks"]["min_f1"]["natural"]["x"]
    assert x == pytest.approx(1.5, abs=1e-3)  # y = x^2 = 2.25 inside [0, 2]
    val = validate(st)
    check = val["points"]["min_f1"]["checks"]["y@c0"]
    assert val["congruent"] == {"min_f1": True}
    assert check["y_sim_mean"] == pytest.approx(x * x) and check["delta"] == pytest.approx(0.045)
    again = validate(st)  # the verification runs are not run twice
    assert again["points"]["min_f1"]["runs"] == val["points"]["min_f1"]["runs"]
    html = report(st).read_text()
    for section in ("Screening", "Surrogates", "Calibration", "Verification", "congruent"):
        assert section in html
    assert np.isfinite(cal["picks"]["min_f1"]["f1"])


def test_the_robust_pick_is_the_most_likely_to_verify_and_says_how_likely(tmp_path, fault_scenes):
    """y = x^2 + N(0, 0.2^2) per run, three seeds a point: the probability at each pick is what the fit's
    residual sigma, its pure error (the scatter between the seeds of a point), leverage and the
    verification's three replicates give (recomputed here), the robust pick
    beats every other pick on it, and an unreachable target leaves every pick improbable."""
    st = load_study(write_study(tmp_path, {
        "name": "noisy", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
        "fixed": {"noise_m2": 0.2}, "replicates": 3,
        "plans": [{"name": "ff", "design": "full_factorial", "levels": 5}],
        "surrogate": {"terms": "quadratic", "selection": None, "q2_threshold": 0.5},
        "calibration": {"replicates": 3, "nsga2": {"pop_size": 12, "generations": 10}},
        "targets": [{"response": "y", "value": 2.25, "unit": "-", "tolerance": 0.1}],
        "executor": {"jobs": 2}}))
    run(st)
    fit(st)
    cal = calibrate(st)
    picks = cal["picks"]
    assert set(picks) >= {"max_probability", "min_f1"}
    from scipy import stats

    from dem_cal.calibration import objectives

    frame_x = np.linspace(-1, 1, 5).repeat(3)  # the design in coded units, three seeds a point
    surrogate = objectives(st).models["y@c0"]
    s = surrogate.model
    A = np.column_stack([np.ones_like(frame_x), frame_x, frame_x ** 2])
    resid = surrogate.y - s.predict(surrogate.X)
    sigma = np.sqrt(resid @ resid / (len(resid) - 3))
    runs = surrogate.y.reshape(5, 3)  # the runs in design order, three seeds a point
    scatter = ((runs - runs.mean(axis=1, keepdims=True)) ** 2).sum() / (15 - 5)
    for p in picks.values():
        x = p["coded"]["x"]
        a = np.array([1.0, x, x * x])
        sd = np.sqrt(sigma ** 2 * a @ np.linalg.inv(A.T @ A) @ a + max(0.0, sigma ** 2 - scatter) + scatter / 3)
        mean = float(s.predict(np.array([[x]]))[0])
        expected = stats.t.cdf((2.475 - mean) / sd, 12) - stats.t.cdf((2.025 - mean) / sd, 12)
        assert p["probability"] == pytest.approx(expected, rel=1e-6)
        assert 0 < p["probability"] < 1
        assert picks["max_probability"]["probability"] >= p["probability"] - 1e-12
    # a target beyond the reach of y = x^2 on [0, 2]: nothing is likely to verify
    st.targets[0] = dataclasses.replace(st.targets[0], values_si=(9.0,))
    far = calibrate(st)
    assert all(p["probability"] < 1e-6 for p in far["picks"].values())


def test_sequential_rounds_add_points_where_verification_is_likely_until_it_is_congruent(tmp_path, fault_scenes):
    """Kriging through three points of y = x^2 misses y = 2.25 +- 1 %: the first verification fails; each
    round adds two points (the executor's jobs) where the refitted surrogate most likely meets the target, and
    the rounds stop at the first congruent verification, inside the budget, every round in the store.  (A
    straight line instead stays biased: its P(congruent) creeps from 0.04 to 0.09 over four rounds.)"""
    from dem_cal.calibration import sequential_validate
    from dem_cal.store import Store

    st = load_study(write_study(tmp_path, {
        "name": "rounds", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
        "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 3, "seed": 2}],
        "surrogate": {"kind": "kriging", "q2_threshold": -1.0e6},
        "calibration": {"replicates": 1, "budget": 30, "nsga2": {"pop_size": 12, "generations": 10}},
        "targets": [{"response": "y", "value": 2.25, "unit": "-", "tolerance": 0.01}],
        "executor": {"jobs": 2}}))
    run(st)
    fit(st)
    calibrate(st)
    first = validate(st)
    assert first["congruent"] == {"max_probability": False}
    res = sequential_validate(st, st.calibration["budget"])
    assert res["congruent"] == {"max_probability": True}
    assert 1 <= len(res["rounds"]) and res["round_runs"] == 3 * len(res["rounds"]) <= 30
    with Store(st.study_dir / "store.sqlite") as store:
        plans = {p["plan"] for p in store.plans()}
        assert {f"@round{r['round']}" for r in res["rounds"]} <= plans
        assert store.analysis("validate")["rounds"] == res["rounds"]
    x = res["points"]["max_probability"]["natural"]["x"]
    assert abs(x * x / 2.25 - 1) <= 0.01


def calibrated_square_study(folder, target: float):
    """y = x^2 on x in [0, 2], Kriging through three LHS points, two jobs, one verification seed: fitted and
    calibrated against y = ``target`` +- 1 %."""
    data = {"name": "rounds", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
            "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 3, "seed": 2}],
            "surrogate": {"kind": "kriging", "q2_threshold": -1.0e6},
            "calibration": {"replicates": 1, "nsga2": {"pop_size": 12, "generations": 10}},
            "targets": [{"response": "y", "value": target, "unit": "-", "tolerance": 0.01}],
            "executor": {"jobs": 2}}
    st = load_study(write_study(folder, data))
    run(st)
    fit(st)
    calibrate(st)
    return st


def test_a_budget_short_of_a_full_batch_buys_a_smaller_round(tmp_path, fault_scenes):
    """Two jobs and one verification seed make a full round cost 3 runs; a budget of 2 buys one point and
    its verification, and a budget of 1 (nothing left after the verification) none."""
    from dem_cal.calibration import sequential_validate

    st = calibrated_square_study(tmp_path, 2.25)
    assert validate(st)["congruent"] == {"max_probability": False}
    assert sequential_validate(st, 1)["rounds"] == []
    res = sequential_validate(st, 2)
    assert [(r["points"], r["runs"]) for r in res["rounds"]] == [(1, 2)] and res["round_runs"] == 2


def test_sequential_rounds_run_again_go_on_from_the_last_round_within_the_budget(tmp_path, fault_scenes):
    """A target no point reaches (y = 10 where y = x^2 <= 4) never verifies: with a budget of 2 one round;
    the same call again buys nothing (the budget counts the stored rounds); a budget of 4 buys round 2 as
    plan @round2, and round 1's point stays in its plan; the store counts every run it made, an earlier
    pick's verification included."""
    from dem_cal.calibration import sequential_validate
    from dem_cal.store import Store

    st = calibrated_square_study(tmp_path, 10.0)
    first = sequential_validate(st, 2)
    assert [r["round"] for r in first["rounds"]] == [1] and not any(first["congruent"].values())

    def round_points(store, plan):
        return [p["natural"] for p in store.plan_points(plan)]

    with Store(st.study_dir / "store.sqlite") as store:
        points = round_points(store, "@round1")
    assert sequential_validate(st, 2)["rounds"] == first["rounds"]
    more = sequential_validate(st, 4)
    assert [r["round"] for r in more["rounds"]] == [1, 2] and more["round_runs"] == 4
    with Store(st.study_dir / "store.sqlite") as store:
        assert round_points(store, "@round1") == points and len(round_points(store, "@round2")) == 1
        every = store.counts(every_run=True)
        assert every["ok"] == len(list((st.study_dir / "runs").iterdir())) >= store.counts()["ok"]


def test_identifiability_names_the_factor_the_target_does_not_depend_on(tmp_path, fault_scenes):
    """y = x^2 does not depend on sleep_s: the target pins x (the plausible set spans ~1 % of its range) and
    leaves sleep_s free over its whole range; the local sensitivity has rank 1 of 2."""
    st = load_study(write_study(tmp_path, {
        "name": "ident", "scene": "faulty",
        "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"},
                    {"name": "sleep_s", "low": 0.0, "high": 0.01, "unit": "s"}],
        "plans": [{"name": "ff", "design": "full_factorial", "levels": 3}],
        "surrogate": {"terms": "quadratic", "selection": None, "q2_threshold": 0.5},
        "calibration": {"replicates": 1, "nsga2": {"pop_size": 12, "generations": 10}},
        "targets": [{"response": "y", "value": 2.25, "unit": "-", "tolerance": 0.02}],
        "executor": {"jobs": 2}}))
    run(st)
    fit(st)
    ident = calibrate(st)["identifiability"]
    assert ident["pinned"] == ["x"] and ident["free"] == ["sleep_s"]
    assert ident["span"]["x"] < 0.05 and ident["span"]["sleep_s"] > 0.95
    assert ident["rank"] == 1
    assert ident["words"].startswith("the targets pin 1 of 2 factors (x)") and "sleep_s stays free" in ident["words"]


def test_identifiability_allows_for_the_surrogates_uncertainty(tmp_path, fault_scenes):
    """y = x^2 + offset + noise (sd 0.3 against a Delta of 0.045; three seeds a point): the point predictions'
    congruent set is a thin band, the plausible set (no target rules a point out, given the uncertainty of the
    fitted mean) over three times wider; x stays pinned, and the offset, worth a fifth of the noise over its
    range, stays free."""
    st = load_study(write_study(tmp_path, {
        "name": "ident_noise", "scene": "faulty",
        "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"},
                    {"name": "offset_m2", "low": 0.0, "high": 0.06, "unit": "m^2"}],
        "fixed": {"noise_m2": 0.3}, "replicates": 3,
        "plans": [{"name": "ff", "design": "full_factorial", "levels": 3}],
        "surrogate": {"terms": "quadratic", "selection": None, "q2_threshold": 0.0},
        "calibration": {"replicates": 1, "nsga2": {"pop_size": 12, "generations": 10}},
        "targets": [{"response": "y", "value": 2.25, "unit": "-", "tolerance": 0.02}],
        "executor": {"jobs": 2}}))
    run(st)
    fit(st)
    fit(st)
    ident = calibrate(st)["identifiability"]
    assert ident["plausible_share"] > 3 * ident["congruent_share"] > 0
    assert ident["pinned"] == ["x"] and ident["span"]["offset_m2"] > 0.95


def test_a_material_card_carries_the_verified_rock_into_another_study(tmp_path, fault_scenes):
    """`dem-cal export --material` writes the YAML card of a verified pick (values with units, resolution,
    verdict, run ids, hashes); a study naming it runs with those values (its own factors win); a study
    with the card and no factors verifies the rock with the very runs of the original verification; a
    card made at another resolution is refused unless the study says what to do."""
    import hashlib
    import subprocess
    import sys

    import yaml

    from dem_cal.errors import StudyError
    from dem_cal.planning import expand

    data = {**yaml.safe_load(study(tmp_path, "quadratic").path.read_text()), "fixed": {"offset_m2": 0.05}}
    data["targets"][0]["value"] = 2.3  # y = x^2 + 0.05
    st = load_study(write_study(tmp_path, data))
    run(st)
    fit(st)
    calibrate(st)
    original = validate(st)["points"]["min_f1"]
    cli = subprocess.run([sys.executable, "-m", "dem_cal.cli", "export", str(st.path), "--material", "min_f1"],
                         capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    path = st.study_dir / "material_card.yaml"
    assert cli.stdout.strip() == f"wrote {path}"
    card = yaml.safe_load(path.read_text())
    x = card["parameters"]["x"]["value"]
    assert card["pick"] == "min_f1" and card["verification"]["congruent"] is True
    assert x * x + 0.05 == pytest.approx(2.3, rel=0.02) and card["scenes"]["faulty"]["x"]["unit"] == "m"
    assert card["resolution"] == {"fidelity": "default", "scenes": {"faulty": {"offset_m2": {"value": 0.05,
                                                                                            "unit": "m^2"}}}}
    assert card["verification"]["runs"] == original["runs"]
    assert card["study_sha256"] == hashlib.sha256(st.path.read_bytes()).hexdigest()
    assert card["code"]["scenes"] == st.code_hashes()

    (tmp_path / "b").mkdir()
    rel = "../studies/stages/material_card.yaml"
    keep = {k: data[k] for k in ("scene", "targets", "calibration", "executor")}
    with pytest.raises(StudyError, match=r"is a rock of offset_m2 = 0.05 m\^2 .* runs it at 0 m\^2 .*"
                                         r"resolution: card"):
        load_study(write_study(tmp_path / "b", {"name": "again", **keep, "material": rel}))
    again = load_study(write_study(tmp_path / "b", {"name": "again", **keep,
                                                    "material": {"card": rel, "resolution": "card"}}))
    assert again.fixed == {"x": x, "offset_m2": 0.05} and not again.factors
    repeat = validate(again)["points"]["material"]
    assert repeat["runs"] == original["runs"] and repeat["congruent"] is True
    assert repeat["checks"]["y@c0"]["y_sim_runs"] == original["checks"]["y@c0"]["y_sim_runs"]
    assert '<h2>material: <span class="verdict-yes">congruent</span></h2>' in report(again).read_text()
    unscaled = load_study(write_study(tmp_path / "b", {
        "name": "user", "scene": "faulty", "fixed": {"offset_m2": 0.1}, "material": {"card": rel,
                                                                                      "resolution": "unscaled"},
        "factors": [{"name": "sleep_s", "low": 0.0, "high": 0.01, "unit": "s"}],
        "plans": [{"name": "ff", "design": "full_factorial", "levels": 2}]}))
    runs = [r for pp in expand(unscaled) for r in pp.runs]
    assert {r["params"]["x"] for r in runs} == {x} and {r["params"]["sleep_s"] for r in runs} == {0.0, 0.01}
    assert {r["params"]["offset_m2"] for r in runs} == {0.1}
    (tmp_path / "b" / "notacard.yaml").write_text("parameters: {}\n")
    with pytest.raises(StudyError, match="material: notacard.yaml is not a dem-cal material card"):
        load_study(write_study(tmp_path / "b", {"name": "again", **keep, "material": "notacard.yaml"}))
    with pytest.raises(StudyError, match="plans: a study without factors verifies its material card"):
        load_study(write_study(tmp_path / "b", {"name": "again", **keep, "material": rel,
                                                "plans": [{"name": "ff", "design": "full_factorial"}]}))

def test_a_definitive_screening_finds_the_active_factors_and_its_runs_feed_the_surface(tmp_path, fault_scenes):
    """y = x^2 + offset: a definitive screening design (9 runs for 3 factors) flags x and offset and not the
    sleep; the faced CCD on the two active factors (the sleep at its centre) shares the centre run and the
    fold-over pair that holds the sleep at 0, and the surrogate is fitted on the runs of both plans."""
    from dem_cal.analysis import screen
    from dem_cal.store import Store

    st = load_study(write_study(tmp_path, {
        "name": "dsd", "scene": "faulty",
        "factors": [{"name": "x", "low": 1.0, "high": 2.0, "unit": "m"},
                    {"name": "offset_m2", "low": 0.0, "high": 1.0, "unit": "m^2"},
                    {"name": "sleep_s", "low": 0.0, "high": 0.01, "unit": "s"}],
        "plans": [{"name": "screen", "design": "definitive_screening"},
                  {"name": "rsm", "design": "central_composite", "factors_from": "screen", "face": "faced",
                   "center": 1}],
        "executor": {"jobs": 2}}))
    run(st)
    result = screen(st)
    assert result["plan"] == "screen" and result["active_union"] == ["x", "offset_m2"]
    y = result["responses"]["y"]["conditions"]["c0"]
    assert y["method"] == "anova" and y["dof_error"] == 5 and y["runs"] == 9
    run(st)
    with Store(st.study_dir / "store.sqlite") as store:
        runs = {p: {r["run_id"] for r in store.runs_of([p])} for p in ("screen", "rsm")}
    assert len(runs["screen"]) == 9 and len(runs["rsm"]) == 9 and len(runs["screen"] & runs["rsm"]) == 3
    assert fit(st)["models"]["y@c0"]["runs"] == 15


def test_a_response_calibrated_at_two_conditions_is_reported_per_condition(tmp_path, fault_scenes):
    """y = x^2 + offset at two offsets, a target at each: the report's picks table keeps one column per
    response and condition, each in the response's unit."""
    st = load_study(write_study(tmp_path, {
        "name": "two", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
        "conditions": [{"name": "low", "offset_m2": 0.0}, {"name": "high", "offset_m2": 0.5}],
        "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 6, "seed": 2}],
        "surrogate": {"terms": "quadratic"},
        "calibration": {"replicates": 1, "verify": ["min_f1"], "nsga2": {"pop_size": 12, "generations": 5}},
        "targets": [{"response": "y", "condition": "low", "value": 2.25, "unit": "-", "tolerance": 0.05},
                    {"response": "y", "condition": "high", "value": 2.75, "unit": "-", "tolerance": 0.05}],
        "executor": {"jobs": 2}}))
    run(st)
    fit(st)
    calibrate(st)
    html = report(st).read_text()
    assert "y@low [m^2]" in html and "y@high [m^2]" in html


def test_the_second_objective_weighs_the_response_the_study_names(tmp_path, fault_scenes):
    """f2 = w2 * wall time / max + (1 - w2) * the named response: with w2 = 0 it is that response's surrogate
    itself (here y, the fault scene's only response); a response the study does not measure is refused."""
    from dem_cal.calibration import objectives
    from dem_cal.errors import StudyError

    data = {"name": "f2", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
            "plans": [{"name": "ff", "design": "full_factorial", "levels": 5}],
            "surrogate": {"terms": "quadratic", "selection": None, "q2_threshold": 0.5},
            "calibration": {"second_objective": {"w2": [0.0], "response": "y"}, "nsga2": {"pop_size": 12,
                                                                                          "generations": 5}},
            "targets": [{"response": "y", "value": 2.25, "unit": "-", "tolerance": 0.1}]}
    st = load_study(write_study(tmp_path, data))
    run(st)
    fit(st)
    obj = objectives(st)
    X = np.linspace(-1, 1, 7)[:, None]
    assert obj.f2(X, 0.0) == pytest.approx(obj.predict("y@c0", X))
    assert list(calibrate(st)["fronts"]) == ["f1_f2_w2=0"]
    data["calibration"]["second_objective"]["response"] = "broken_bond_fraction"
    with pytest.raises(StudyError, match=r"second_objective.response.*'broken_bond_fraction'"):
        load_study(write_study(tmp_path, data, "bad.yaml"))
