"""Study files: every bad input gives one clear error with file, key path and reason; nothing is written."""
import copy
import json
import math
import subprocess
import sys

import pytest
import yaml

from conftest import DEM_CAL, ROOT, brazilian_study, write_study
from dem_cal import STUDY_SCHEMA, load_study
from dem_cal.errors import StudyError


def mutate(path, value):
    """Set (or with value=DELETE remove) the item at a dotted/indexed path of a valid study."""
    data = brazilian_study()
    keys = path.replace("]", "").replace("[", ".").split(".")
    node = data
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = int(keys[-1]) if keys[-1].isdigit() else keys[-1]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return data


DELETE = object()

CASES = [
    # (key to change, new value, key path in the message, words of the reason)
    ("facotrs", [], "facotrs", "unknown key 'facotrs'"),
    ("name", DELETE, "(top level)", "missing required key 'name'"),
    ("scene", "brazil", "scene", "unknown scene 'brazil'"),
    ("fidelity", "ultra", "fidelity", "fidelity levels"),
    ("factors[0].name", "bond_strength", "factors[0].name", "not a parameter of scene 'brazilian'"),
    ("factors[0].low", "ten", "factors[0].low", "must be of type number"),
    ("factors[0].low", 5.0e7, "factors[0]", "low must be below high"),
    ("factors[0].high", 5.0e9, "factors[0].high", "allowed range"),
    ("factors[0].unit", "MPa", "factors[0].unit", "convert the bounds to Pa"),
    ("factors[1].name", "bond_tensile_strength_Pa", "factors[1].name", "listed twice"),
    ("factors[0].colour", "red", "factors[0].colour", "unknown key 'colour'"),
    ("factors[1].low", -1.0, "factors[1].low", "allowed range"),
    ("conditions[0].diameter_m", 5.0, "conditions[0].diameter_m", "allowed range"),
    ("conditions[0].young_modulus_Pa", 3e10, "conditions[0].young_modulus_Pa", "is a factor"),
    ("conditions[0].loading_rate_m_s", "fast", "conditions[0].loading_rate_m_s", "must be a number in m/s"),
    ("responses[0]", "strength", "responses[0]", "not a response"),
    ("plans[0].design", "taguchi", "plans[0].design", "must be one of"),
    ("plans[0].face", "faced", "plans[0].face", "takes only"),
    ("plans[0].factors", ["nope"], "plans[0].factors[0]", "not a factor of this study"),
    ("replicates", 0, "replicates", "less than the minimum"),
    ("executor.jobs", 0, "executor.jobs", "less than the minimum"),
    ("executor.timeout_s", -5, "executor.timeout_s", "less than or equal to the minimum"),
    ("executor.kind", "kubernetes", "executor.kind", "must be one of"),
    ("fixed.density_kg_m3", float("nan"), "fixed.density_kg_m3", "must be finite"),
    ("fixed.nonsense", 1.0, "fixed.nonsense", "not a parameter"),
]


@pytest.mark.parametrize("key,value,where,words", CASES, ids=[c[0] + ":" + str(c[1])[:12] for c in CASES])
def test_bad_study_names_key_and_reason(tmp_path, key, value, where, words):
    path = write_study(tmp_path, mutate(key, value))
    with pytest.raises(StudyError) as err:
        load_study(path)
    message = str(err.value)
    assert message.startswith(str(path) + ": ")
    assert f": {where}: " in message, message
    assert words in message, message
    assert list(tmp_path.iterdir()) == [path]  # nothing written


def test_plan_options_and_bases(tmp_path):
    cases = [
        ([{"name": "a", "design": "augment_ccd", "base": "zz"}], "plans[0].base", "not an earlier plan"),
        ([{"name": "a", "design": "foldover"}], "plans[0]", "needs 'base'"),
        ([{"name": "a", "design": "latin_hypercube"}], "plans[0]", "needs 'n'"),
        ([{"name": "a", "design": "full_factorial"}, {"name": "a", "design": "full_factorial"}],
         "plans[1].name", "used twice"),
    ]
    for plans, where, words in cases:
        path = write_study(tmp_path, brazilian_study(plans=plans))
        with pytest.raises(StudyError, match=words) as err:
            load_study(path)
        assert f": {where}: " in str(err.value)


def test_ccd_axial_points_outside_the_scene_range_are_refused_at_plan_time(tmp_path):
    from dem_cal.planning import expand

    study = brazilian_study(factors=[{"name": "stiffness_ratio", "low": 0.02, "high": 0.9, "unit": "-"},
                                     {"name": "damping", "low": 0.1, "high": 0.5, "unit": "-"}],
                            plans=[{"name": "c", "design": "central_composite", "alpha": "rotatable"}])
    with pytest.raises(StudyError, match="outside the allowed range of scene 'brazilian'.*inscribed or faced"):
        expand(load_study(write_study(tmp_path, study)))


def test_target_files_are_checked(tmp_path):
    good = {"response": "tensile_strength_Pa", "file": str(ROOT / "lab_data/granite_tensile_strength_summary.csv"),
            "column": "value", "where": {"property": "average Brazilian tensile strength BTS0"}, "unit": "MPa"}
    study = load_study(write_study(tmp_path, brazilian_study(targets=[good])))
    assert study.targets[0].values_si == (8.8e6,)
    for change, words in [({"file": "missing.csv"}, "does not exist"), ({"column": "val"}, "not a column"),
                          ({"unit": "furlong"}, "unknown unit"), ({"where": {"property": "x"}}, "no numeric value")]:
        path = write_study(tmp_path, brazilian_study(targets=[{**good, **change}]))
        with pytest.raises(StudyError, match=words):
            load_study(path)


def test_unreadable_files(tmp_path):
    (tmp_path / "bin.yaml").write_bytes(b"name: \xff\xfe\n")
    (tmp_path / "bad.yaml").write_text("name: [unclosed\n")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    for name, words in [("bin.yaml", "UTF-8"), ("bad.yaml", "not valid YAML at line"), ("list.yaml", "mapping"),
                        ("none.yaml", "no such file")]:
        with pytest.raises(StudyError, match=words):
            load_study(tmp_path / name)


def test_cli_gives_exit_code_2_and_no_traceback(tmp_path):
    path = write_study(tmp_path, mutate("factors[0].unit", "MPa"))
    out = subprocess.run([*DEM_CAL, "plan", str(path)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and "factors[0].unit" in out.stderr
    assert not (tmp_path / "studies").exists()


def test_published_schema_matches_the_code():
    published = json.loads((ROOT / "docs" / "study.schema.json").read_text())
    assert published == json.loads(json.dumps(STUDY_SCHEMA))


def test_the_schema_names_the_designs_and_resolution_rules_the_code_knows():
    from dem_cal.cards import RESOLUTION_RULES
    from dem_cal.study import DESIGN_OPTIONS

    plan = STUDY_SCHEMA["properties"]["plans"]["items"]["properties"]
    assert plan["design"]["enum"] == sorted(DESIGN_OPTIONS)
    card = STUDY_SCHEMA["properties"]["material"]["oneOf"][1]["properties"]
    assert card["resolution"]["enum"] == list(RESOLUTION_RULES)


def test_example_study_is_valid():
    study = load_study(ROOT / "examples" / "brazilian_granite.yaml")
    assert [p["name"] for p in study.plans] == ["screen", "rsm"] and study.plan("screen")["design"] == \
        "definitive_screening"
    assert study.plan("rsm")["factors_from"] == "screen" and study.screening["plan"] == "screen"
    assert study.design_seeds == study.calibration["replicates"] == 4
    assert study.targets[1].tolerance_kind == "replicates" and len(study.targets[1].values_si) == 5
    assert copy.deepcopy(study.raw)["scene"] == "brazilian"


def test_try_refuses_shell_like_values(tmp_path):
    out = subprocess.run([*DEM_CAL, "try", "brazilian", "--set", "young_modulus_Pa=$(touch pwned); 'x'",
                          "--workdir", str(tmp_path / "w")], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 2 and "must be a number" in out.stderr
    assert not (tmp_path / "pwned").exists() and not (tmp_path / "w").exists()


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))


def test_old_names_load_under_the_current_ones_with_a_deprecation_message(tmp_path):
    """A study written before the names were unified still loads: every old name is a declared alias, a
    friction angle becomes its coefficient, and each old name used says so."""
    from dem_cal.errors import DeprecatedName

    study = brazilian_study(factors=[
        {"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 3.0e7, "unit": "Pa"},
        {"name": "friction_angle_rad", "low": 0.4, "high": 0.7, "unit": "rad"}],
        fixed={"radius_spread": 0.2}, plans=[{"name": "ff", "design": "full_factorial",
                                              "factors": ["friction_angle_rad"]}])
    with pytest.warns(DeprecatedName) as caught:
        loaded = load_study(write_study(tmp_path, study))
    friction = loaded.factors[1]
    assert (friction.name, friction.unit) == ("friction_coefficient", "-")
    assert (friction.low, friction.high) == pytest.approx((math.tan(0.4), math.tan(0.7)))
    assert loaded.fixed["sphere_radius_spread"] == 0.2 and "radius_spread" not in loaded.fixed
    assert loaded.plans[0]["factors"] == ["friction_coefficient"]
    said = " ".join(str(w.message) for w in caught)
    assert "'friction_angle_rad' is the old name of 'friction_coefficient'" in said and "tan" in said
    assert "'radius_spread' is the old name of 'sphere_radius_spread'" in said
    out = subprocess.run([*DEM_CAL, "check", str(tmp_path / "study.yaml")], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and "dem-cal: deprecated name:" in out.stderr and "Traceback" not in out.stderr
    from dem_cal.scenes import load_scene
    from dem_cal.trying import scene_params

    with pytest.warns(DeprecatedName):
        params = scene_params(load_scene("flow_device"), {"friction_pp": 0.3}, "test")
    assert params["friction_coefficient"] == 0.3 and "friction_pp" not in params


def test_old_response_names_and_an_old_card_load_too(tmp_path):
    from dem_cal.errors import DeprecatedName

    flow = {"name": "flow", "scene": "flow_device", "fidelity": "test",
            "fixed": {"restitution_pp": 0.4, "side_wall_friction": 0.2},
            "factors": [{"name": "friction_pp", "low": 0.2, "high": 0.6, "unit": "-"}],
            "responses": ["mass_flow_rate_kg_s"], "plans": [{"name": "ff", "design": "full_factorial"}],
            "targets": [{"response": "mass_flow_rate_kg_s", "value": 0.08, "unit": "kg/s", "tolerance": 0.1}]}
    with pytest.warns(DeprecatedName):
        loaded = load_study(write_study(tmp_path, flow))
    assert loaded.responses == ["mass_flow_kg_s"] and loaded.targets[0].response == "mass_flow_kg_s"
    assert loaded.fixed["restitution"] == 0.4 and loaded.fixed["side_wall_friction_coefficient"] == 0.2
    assert loaded.factors[0].name == "friction_coefficient"
    from dem_cal.cards import CARD_FORMAT, CARD_VERSION
    from dem_cal.scenes import load_scene

    size = load_scene("brazilian").defaults("default")  # a card written with the old names, at this resolution
    resolution = {"particle_radius_m": {"value": size["sphere_radius_m"], "unit": "m"},
                  "radius_spread": {"value": size["sphere_radius_spread"], "unit": "-"}}
    card = tmp_path / "old_card.yaml"
    card.write_text(yaml.safe_dump({
        "format": CARD_FORMAT, "version": CARD_VERSION,
        "parameters": {"friction_angle_rad": {"value": 0.55, "unit": "rad"},
                       "young_modulus_Pa": {"value": 6.3e10, "unit": "Pa"}},
        "resolution": {"fidelity": "default", "scenes": {"brazilian": resolution}}}))
    verify = {"name": "card", "scene": "brazilian", "fidelity": "default", "material": card.name,
              "responses": ["tensile_strength_Pa"]}
    with pytest.warns(DeprecatedName, match="friction_angle_rad"):
        loaded = load_study(write_study(tmp_path, verify, "verify.yaml"))
    assert loaded.fixed["friction_coefficient"] == pytest.approx(math.tan(0.55))


def test_one_vocabulary_across_scenes():
    """No scene declares a name another scene retired; a unit suffix means one unit everywhere (N/m is
    `_N_m`, a torque's N m is `_Nm`)."""
    from dem_cal.scenes import available_scenes, load_scene
    from dem_cal.units import unit_from_name

    decls = [load_scene(n) for n in available_scenes()]
    retired = {old for d in decls for old in d.aliases}
    for d in decls:
        names = {**{n: p.unit for n, p in d.parameters.items()}, **{n: r.get("unit", "-") for n, r in d.responses.items()}}
        assert not retired & set(names), (d.name, retired & set(names))
        for name, unit in names.items():
            assert unit_from_name(name) in ("-", unit), (d.name, name, unit)
