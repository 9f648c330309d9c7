"""fit -> calibrate -> validate -> report on the fault-injection scene (y = x^2, no physics claimed):
the quality gate, the picked point, the verification runs and the report."""
import numpy as np
import pytest

from conftest import requires_yade, write_study
from dem_cal import load_study, run
from dem_cal.analysis import fit
from dem_cal.calibration import QualityGateError, calibrate, validate
from dem_cal.report import report

pytestmark = requires_yade


def study(tmp_path, terms):
    return load_study(write_study(tmp_path, {
        "name": "stages", "scene": "faulty", "factors": [{"name": "x", "low": 0.0, "high": 2.0, "unit": "m"}],
        "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 7, "seed": 2}],
        "surrogate": {"terms": terms, "q2_threshold": 0.9},
        "calibration": {"replicates": 1, "nsga2": {"pop_size": 12, "generations": 10}},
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
