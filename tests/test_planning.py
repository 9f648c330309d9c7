"""Run ids: pinned, content-addressed, shared between plans, changed only by what changes a result."""
from conftest import brazilian_study, write_study
from dem_cal import load_study
from dem_cal.planning import expand, plan, run_id
from dem_cal.store import Store


def test_run_id_is_pinned():
    # a change of hashing must never be silent: it would orphan every stored run
    assert run_id("brazilian", "abc", {"x_m": 1.0, "n": 2}, 3, "test") == "1130c45605caf9be"
    assert run_id("brazilian", "abc", {"n": 2, "x_m": 1.0}, 3, "test") == "1130c45605caf9be"
    assert run_id("brazilian", "abc", {"x_m": 1.0000001, "n": 2}, 3, "test") != "1130c45605caf9be"


def ids(study_path):
    return {(pp.name, j[0], j[1], j[2]): j[3] for pp in expand(load_study(study_path)) for j in pp.jobs}


def test_changing_a_bound_changes_only_the_affected_runs(tmp_path):
    data = brazilian_study()
    before = ids(write_study(tmp_path, data))
    data["factors"][0]["high"] = 3.5e7  # only the runs at the high level of this factor change
    after = ids(write_study(tmp_path, data))
    changed = {k for k in before if before[k] != after[k]}
    assert len(before) == 4 and len(changed) == 2


def test_editing_the_scene_changes_every_run_id(tmp_path, fault_scenes):
    data = {"name": "f", "scene": "faulty", "factors": [{"name": "x", "low": -1, "high": 1, "unit": "m"}],
            "plans": [{"name": "p", "design": "full_factorial", "levels": 3}]}
    path = write_study(tmp_path, data)
    before = set(ids(path).values())
    with open(fault_scenes / "scene_kit.py", "a") as f:
        f.write("\n# an edit of a helper the scene imports\n")
    after = set(ids(path).values())
    assert len(before) == 3 and not before & after


def test_augmented_plan_reuses_the_runs_of_its_base(tmp_path):
    data = brazilian_study(plans=[{"name": "ff", "design": "full_factorial"},
                                  {"name": "ccd", "design": "augment_ccd", "base": "ff", "alpha": "faced",
                                   "center": 2}], replicates=2)
    study = load_study(write_study(tmp_path, data))
    result = plan(study)
    assert result.plans == {"ff": 4, "ccd": 10}
    assert result.jobs == (4 + 10) * 2
    # the 4 base points are shared; the two centre points are seed replicates of each other
    assert result.runs == (4 + 4 + 2) * 2
    again = plan(study)  # idempotent
    assert again.runs == result.runs
    with Store(study.study_dir / "store.sqlite") as store:
        assert store.counts()["pending"] == result.runs
        kinds = [p["kind"] for p in store.plan_points("ccd")]
    assert kinds.count("axial") == 4 and kinds.count("center") == 2


def test_only_two_level_and_definitive_screening_plans_count_as_screening_plans():
    from dem_cal.study import is_screening, is_two_level

    assert is_two_level({"design": "plackett_burman"})
    assert is_two_level({"design": "full_factorial"}) and is_two_level({"design": "full_factorial", "levels": [2, 2]})
    assert not is_two_level({"design": "full_factorial", "levels": 3})
    assert not is_two_level({"design": "full_factorial", "levels": [2, 3]})
    assert not is_two_level({"design": "box_behnken"})
    assert is_screening({"design": "definitive_screening"}) and not is_two_level({"design": "definitive_screening"})
    assert not is_screening({"design": "box_behnken"})


def test_design_seeds_spread_the_points_over_packings_and_keep_shared_points_one_run(tmp_path):
    """design_seeds: 4 puts each point on one of 4 packings by a hash of its coded values, its replicates
    4 seeds further on; a point in two plans stays one run; the default keeps every point on seed."""
    data = brazilian_study(plans=[{"name": "ff", "design": "full_factorial", "levels": 3},
                                  {"name": "ccd", "design": "central_composite", "face": "faced", "center": 3}],
                           replicates=2, design_seeds=4)
    study = load_study(write_study(tmp_path, data))
    planned = {pp.name: pp for pp in expand(study)}
    seeds = {r["run_id"]: r["seed"] for pp in planned.values() for r in pp.runs}
    first = [seeds[j[3]] for j in planned["ff"].jobs if j[2] == 0]
    assert set(first) <= {3, 4, 5, 6} and len(set(first)) >= 3  # 9 points over 4 packings
    second = [seeds[j[3]] for j in planned["ff"].jobs if j[2] == 1]
    assert second == [s + 4 for s in first]
    centre = [seeds[j[3]] for j in planned["ccd"].jobs if planned["ccd"].points[j[0]]["kind"] == "center"]
    assert len(set(centre)) == 6  # 3 centre points x 2 replicates: six packings
    shared = {j[3] for j in planned["ff"].jobs} & {j[3] for j in planned["ccd"].jobs}
    assert len(shared) == 2 * 9  # the faced CCD's 9 points of the 3^2 grid (corners, axial, one centre)
    plain = load_study(write_study(tmp_path, {**data, "design_seeds": 1}))
    assert {r["seed"] for pp in expand(plain) for r in pp.runs} == {3, 4, 5, 6, 7, 8}  # centre repeats: 3..8
