"""Hypothesis-generated malformed study files and lab-data files: every one is refused with a clear
one-paragraph error and exit code 2, never a traceback, and nothing is written."""
import copy
import math
import subprocess

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import DEM_CAL, brazilian_study
from dem_cal import load_study
from dem_cal.errors import StudyError

TRIED = {"study": 0, "lab": 0}

junk = st.one_of(st.none(), st.booleans(), st.text(max_size=30), st.lists(st.integers(), max_size=3),
                 st.dictionaries(st.text(max_size=5), st.integers(), max_size=2))
non_numbers = junk.filter(lambda v: isinstance(v, bool) or not isinstance(v, (int, float)))
bad_floats = st.sampled_from([math.nan, math.inf, -math.inf])


def set_path(data, path, value):
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


NUMERIC_PATHS = [("factors", 0, "low"), ("factors", 0, "high"), ("factors", 1, "low"),
                 ("fixed", "density_kg_m3"), ("conditions", 0, "loading_rate_m_s"), ("executor", "timeout_s")]


@st.composite
def malformed_study(draw):
    """A copy of a valid study with one mutation that makes it invalid."""
    data = copy.deepcopy(brazilian_study(targets=[{"response": "tensile_strength_Pa", "value": 8.8, "unit": "MPa"}]))
    kind = draw(st.sampled_from(["type", "nan", "reversed", "negative", "unknown_scene", "unit", "duplicate",
                                 "missing", "unknown_key", "range", "target_unit", "bad_plan", "replicates",
                                 "bad_response", "log_nonpositive"]))
    if kind == "type":
        set_path(data, draw(st.sampled_from(NUMERIC_PATHS)), draw(non_numbers))
    elif kind == "nan":
        set_path(data, draw(st.sampled_from(NUMERIC_PATHS[:5])), draw(bad_floats))
    elif kind == "reversed":
        f = data["factors"][draw(st.integers(0, 1))]
        f["low"], f["high"] = f["high"], f["low"]
    elif kind == "negative":
        path = draw(st.sampled_from([("fixed", "density_kg_m3"), ("conditions", 0, "loading_rate_m_s"),
                                     ("executor", "timeout_s"), ("executor", "jobs")]))
        set_path(data, path, -draw(st.floats(0, 1e6, allow_nan=False)) if path[-1] != "jobs"
                 else -draw(st.integers(0, 100)))
    elif kind == "unknown_scene":
        data["scene"] = draw(st.text(min_size=1, max_size=20).filter(lambda s: s not in ("brazilian", "flow_device")))
    elif kind == "unit":
        data["factors"][0]["unit"] = draw(st.sampled_from(["MPa", "kPa", "psi", "N", "", "pa", "Pa/m"]))
    elif kind == "duplicate":
        data["factors"][1]["name"] = data["factors"][0]["name"]
    elif kind == "missing":
        del data[draw(st.sampled_from(["name", "scene", "factors", "plans"]))]
    elif kind == "unknown_key":
        key = draw(st.text(min_size=1, max_size=12).filter(lambda k: k not in brazilian_study() and k not in
                                                            ("description", "study_dir", "replicates", "seed",
                                                             "screening", "surrogate", "calibration", "targets",
                                                             "report", "fidelity", "responses")))
        data[key] = draw(junk)
    elif kind == "range":
        data["fixed"]["density_kg_m3"] = draw(st.sampled_from([0.0, 1e9, 99.0, 10001.0]))
    elif kind == "target_unit":
        data["targets"][0]["unit"] = draw(st.text(max_size=6).filter(lambda u: u not in ("MPa", "Pa", "kPa",
                                                                                            "GPa", "N", "kN", "m",
                                                                                            "mm", "kg", "g", "s",
                                                                                            "m/s", "N/m", "-", "rad",
                                                                                            "kg/m^3", "kg/s", "g/s",
                                                                                            "W", "deg")))
    elif kind == "bad_plan":
        data["plans"][0]["design"] = draw(st.text(max_size=15).filter(lambda d: d not in (
            "plackett_burman", "fractional_factorial", "full_factorial", "central_composite", "box_behnken",
            "latin_hypercube", "augment_ccd", "foldover")))
    elif kind == "replicates":
        data["replicates"] = draw(st.integers(-5, 0))
    elif kind == "bad_response":
        data["responses"] = [draw(st.text(min_size=1, max_size=20).filter(
            lambda r: r not in ("tensile_strength_Pa", "stiffness_N_m", "apparent_young_modulus_Pa", "peak_force_N",
                                "broken_bond_fraction", "tensile_bond_breaks", "shear_bond_breaks",
                                "displacement_at_peak_m", "particle_count", "bond_count", "simulated_time_s")))]
    elif kind == "log_nonpositive":
        data["factors"][0].update(low=-draw(st.floats(0, 1e7, allow_nan=False)), high=2e7, log=True)
    return kind, data


def assert_refused(path, tmp_path):
    with pytest.raises(StudyError) as err:
        load_study(path)
    message = str(err.value)
    assert message.startswith(str(path)) and "\n" not in message and len(message) < 1200
    assert "Traceback" not in message
    assert not (tmp_path / "studies").exists()  # nothing written
    assert err.value.exit_code == 2


@settings(max_examples=220, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=malformed_study())
def test_malformed_study_files_are_refused_clearly(tmp_path, case):
    kind, data = case
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    assert_refused(path, tmp_path)
    TRIED["study"] += 1


LAB_HEADER = "# source: fuzz\nrock,property,value,unit\n"


@st.composite
def malformed_lab_file(draw):
    kind = draw(st.sampled_from(["no_rows", "not_numeric", "wrong_column", "bytes", "empty"]))
    if kind == "no_rows":
        return kind, (LAB_HEADER + "granite,other,8.8,MPa\n").encode()
    if kind == "not_numeric":
        value = draw(st.text(alphabet="abcxyz-+/ ", min_size=1, max_size=8))
        return kind, (LAB_HEADER + f"granite,BTS,{value},MPa\n").encode()
    if kind == "wrong_column":
        return kind, "# source: fuzz\nrock,property,val,unit\ngranite,BTS,8.8,MPa\n".encode()
    if kind == "bytes":
        return kind, draw(st.binary(min_size=1, max_size=64)) + b"\xff\xfe\x00"
    return kind, b""


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=malformed_lab_file())
def test_malformed_lab_files_are_refused_clearly(tmp_path, case):
    kind, content = case
    (tmp_path / "lab.csv").write_bytes(content)
    data = brazilian_study(targets=[{"response": "tensile_strength_Pa", "file": "lab.csv", "column": "value",
                                     "where": {"property": "BTS"}, "unit": "MPa"}])
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data))
    assert_refused(path, tmp_path)
    TRIED["lab"] += 1


@pytest.mark.parametrize("content", [b"name: x\nscene: \xff\xfe brazilian\n", b"a" * 1_100_000, b"[1, 2",
                                     b"- just\n- a list\n", b"name: {unclosed"])
def test_broken_files_through_the_cli_exit_2_without_a_traceback(tmp_path, content):
    path = tmp_path / "study.yaml"
    path.write_bytes(content)
    out = subprocess.run([*DEM_CAL, "plan", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and out.stderr.startswith("error: ") and out.stderr.count("\n") == 1
    assert not (tmp_path / "studies").exists()


def test_the_fuzzers_tried_at_least_200_inputs():
    # runs after the two property tests in file order; with -k selecting it alone it is skipped
    if TRIED["study"] == 0:
        pytest.skip("the property tests did not run in this session")
    assert TRIED["study"] + TRIED["lab"] >= 200
