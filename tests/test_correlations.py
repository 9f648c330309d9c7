"""Beverloo fit and the Zhou et al. (2002) repose correlation."""
import math

import numpy as np
import pytest

from conftest import ROOT
from dem_cal.correlations import beverloo_fit, beverloo_rate, zhou_repose_angle


@pytest.mark.parametrize("depth", [None, 0.1])
def test_beverloo_fit_recovers_c_and_k(depth):
    outlets = np.array([0.02, 0.03, 0.04, 0.05, 0.06])
    rates = beverloo_rate(outlets, 0.58, 1.5, 1500.0, 0.005, depth)
    noise = 1 + np.array([0.01, -0.01, 0.005, 0.0, -0.005])
    fit = beverloo_fit(outlets, rates * noise, 1500.0, 0.005, depth)
    assert fit.C == pytest.approx(0.58, rel=0.05) and fit.k == pytest.approx(1.5, abs=0.15)
    assert fit.exponent == (1.5 if depth else 2.5)


def test_beverloo_fit_needs_three_outlet_sizes():
    with pytest.raises(ValueError, match="three or more"):
        beverloo_fit([0.02, 0.02, 0.03], [1.0, 1.1, 2.0], 1500.0, 0.005)


def test_zhou_correlation_reproduces_its_worked_example():
    # mu_s = 0.2, mu_r = 1 mm (0.1 d), d = 10 mm gives about 19.7 degrees (Zhou et al. 2002, Powder Technol. 125, 45)
    assert math.degrees(zhou_repose_angle(0.2, 0.2, 1e-3, 1e-3, 0.01)) == pytest.approx(19.7, abs=0.05)


def test_the_beverloo_table_is_tabulated_from_the_runs_and_the_report_draws_the_stored_one(tmp_path):
    """Runs of the flow study's outlet sweep made from Beverloo's law (C 0.58, k 1.5 at one friction level,
    C 0.50 at the other, no YADE): `tabulate` recovers C and k per design point and stores them; the report
    draws the stored table and says so when it was never tabulated."""
    import pandas as pd

    from dem_cal import load_study
    from dem_cal.report import report
    from dem_cal.store import Store
    from dem_cal.tables import beverloo_table

    study = load_study(ROOT / "examples" / "flow_beverloo.yaml", study_dir=tmp_path / "s")
    outlets = [c.values["outlet_width_m"] for c in study.conditions]
    rows = [{"plan": "sweep", "point": point, "status": "ok", "friction_coefficient": mu, "condition": c.name,
             "outlet_width_m": w, "bulk_density_kg_m3": 1500.0,
             "mass_flow_kg_s": float(beverloo_rate(w, C, 1.5, 1500.0, 0.008, 0.064))}
            for point, (mu, C) in enumerate([(0.3, 0.58), (0.6, 0.50)]) for c, w in zip(study.conditions, outlets)]
    table = beverloo_table(study, pd.DataFrame(rows))
    assert table.C.tolist() == pytest.approx([0.58, 0.50], rel=1e-3)
    assert table.k.tolist() == pytest.approx([1.5, 1.5], rel=1e-3)
    with Store(study.study_dir / "store.sqlite") as store:  # what `tabulate` stores, from these rows
        store.save_analysis("tables", {"beverloo": table.to_dict(orient="records")})
    html = report(study).read_text()
    assert "<h2>Beverloo</h2>" in html and "Beverloo fits over the outlet sweep" in html and "0.58" in html
    with Store(study.study_dir / "store.sqlite") as store:
        store.save_analysis("tables", {})
    assert "not tabulated" in report(study).read_text()
