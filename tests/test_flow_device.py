"""Flow device: clump templates, bulk-flow estimators, and small real YADE runs."""
import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, SCENES, requires_yade

sys.path.insert(0, str(SCENES))
import clump_templates as ct  # noqa: E402
import flow_measures as fm  # noqa: E402

SHAPES = sorted((SCENES / "shapes").glob("*.stl"))


def slab_union(r, c):
    """Volume and inertia (axial, transverse) of two spheres of radius r, centres c apart, by 1-D slabs."""
    x = np.linspace(-c / 2 - r, c / 2 + r, 400001)
    a2 = np.maximum(np.maximum(r * r - (x + c / 2) ** 2, r * r - (x - c / 2) ** 2), 0)  # disc radius^2
    dx = x[1] - x[0]
    volume = np.sum(math.pi * a2) * dx
    axial = np.sum(math.pi * a2 ** 2 / 2) * dx
    transverse = np.sum(math.pi * a2 ** 2 / 4 + math.pi * a2 * x ** 2) * dx
    return volume, axial, transverse


@pytest.mark.parametrize("c", [1.0, 0.5, 0.2])
def test_union_mass_properties_match_the_analytic_values(c):
    r = 0.5
    volume, tensor_centroid, tensor = ct.mass_properties(np.array([[-c / 2, 0, 0], [c / 2, 0, 0]]), np.array([r, r]))
    v_ref, ix, iy = slab_union(r, c)
    lens = math.pi * (4 * r + c) * (2 * r - c) ** 2 / 12
    assert v_ref == pytest.approx(2 * 4 / 3 * math.pi * r ** 3 - lens, rel=1e-6)  # the reference itself
    assert volume == pytest.approx(v_ref, rel=2e-3)
    assert np.allclose(tensor_centroid, 0, atol=1e-3)
    assert tensor[0, 0] == pytest.approx(ix, rel=3e-3)
    assert tensor[1, 1] == pytest.approx(iy, rel=3e-3) and tensor[2, 2] == pytest.approx(iy, rel=3e-3)


@pytest.mark.parametrize("path", SHAPES, ids=[p.stem for p in SHAPES])
def test_templates_stay_inside_the_rock_and_fill_it_better_with_more_spheres(path):
    tri = ct.read_stl(path)
    unit = (math.pi / 6 / ct.mesh_volume(tri)) ** (1 / 3)
    fills = []
    for n in (1, 7):
        t = ct.fit_template(tri, n)
        assert t["volume_unit"] == pytest.approx(math.pi / 6, rel=2e-3)  # unit equivalent-volume diameter
        fills.append(t["fill_fraction"])
        # every member sphere, put back in the rock's frame, lies inside the rock surface
        rock = tri * unit - (tri * unit).reshape(-1, 3).mean(axis=0)
        centres = (np.asarray(t["positions"]) + t["rock_origin"]) / t["clump_scale"]
        radii = np.asarray(t["radii"]) / t["clump_scale"]
        probes = np.vstack([centres + 0.97 * radii[:, None] * e for e in np.vstack([np.eye(3), -np.eye(3)])])
        assert np.all(ct.winding_number(probes, rock) > 0.5)
    assert fills[0] <= fills[1] + 1e-9
    if path.stem != "sphere":
        assert fills[1] > 0.7 and fills[0] < 0.6  # one sphere is a poor rock, seven are a fair one


def test_stl_reader_reads_binary_and_ascii_alike(tmp_path):
    tri = ct.read_stl(SCENES / "shapes" / "rock_b.stl")
    binary = tmp_path / "rock.stl"
    with open(binary, "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", len(tri)))
        for t in tri:
            f.write(struct.pack("<3f", 0, 0, 0) + t.astype("<f4").tobytes() + b"\0\0")
    assert np.allclose(ct.read_stl(binary), tri, atol=1e-6)
    broken = tmp_path / "broken.stl"
    broken.write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nendloop\n")
    with pytest.raises(ValueError, match="not an STL"):
        ct.read_stl(broken)


def test_a_surface_enclosing_no_volume_is_refused():
    tri = ct.read_stl(SCENES / "shapes" / "rock_a.stl")
    with pytest.raises(ValueError):
        ct.fit_template(tri[: len(tri) // 2] * 0, 3)


@pytest.mark.parametrize("deg", [20.0, 30.0, 40.0])
def test_sigmoid_estimator_recovers_a_known_angle_from_a_synthetic_heap(deg):
    rng = np.random.default_rng(int(deg))
    x = np.linspace(0, 0.3, 20)
    s = 0.03
    h = 0.02 + 4 * s * math.tan(math.radians(deg)) / (1 + np.exp(-(x - 0.15) / s)) + rng.normal(0, 0.002, len(x))
    angle, fit = fm.repose_sigmoid(x, h)
    assert math.degrees(angle) == pytest.approx(deg, abs=2.5)
    assert fit["r2"] > 0.98


def test_linear_estimator_reads_a_straight_slope_and_the_sigmoid_reads_it_steeper():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 0.3, 20)
    h = np.clip(math.tan(math.radians(30)) * (x - 0.08), 0, 0.12) + 0.01 + rng.normal(0, 0.002, len(x))
    assert math.degrees(fm.repose_linear(x, h)) == pytest.approx(30, abs=1.5)
    # on a ramp between sharp plateaus the logistic's inflection slope is steeper: a documented bias
    assert math.degrees(fm.repose_sigmoid(x, h)[0]) > 30


def test_mass_flow_rate_is_the_slope_of_the_steady_window():
    t = np.linspace(0, 2, 201)
    m = np.clip(0.5 * (t - 0.1), 0, 0.6)  # 0.5 kg/s from t = 0.1 s until 0.6 kg are out
    rate, w0, w1 = fm.mass_flow_rate(t, m)
    assert rate == pytest.approx(0.5, rel=1e-6)
    assert w0 == pytest.approx(0.1 + 0.12 / 0.5, abs=0.011) and w1 == pytest.approx(0.1 + 0.48 / 0.5, abs=0.011)
    assert math.isnan(fm.mass_flow_rate(t, 0 * t)[0])


def test_wall_rebound_keeps_the_largest_distance_back_within_the_window():
    rebound = fm.WallRebound(wall_x=1.0, band=0.05, window=0.2)
    rebound.update([0, 1], [0.97, 0.5], time=0.1)  # rock 0 reaches the wall
    rebound.update([0, 1], [0.8, 0.98], time=0.2)  # rock 0 bounces 0.2 m back; rock 1 arrives
    rebound.update([0, 1], [0.6, 0.9], time=0.4)  # rock 0's window is over; rock 1 is 0.1 m back
    assert rebound.median_distance(1) == pytest.approx(0.2)
    assert rebound.median_distance() == pytest.approx(0.15)


@requires_yade
def test_clump_mass_and_inertia_in_yade_match_the_analytic_values(tmp_path):
    cases, refs = [], []
    for c in (1.0, 0.5):
        pos = np.array([[-c / 2, 0, 0], [c / 2, 0, 0]])
        volume, centroid, tensor = ct.mass_properties(pos, np.array([0.5, 0.5]))
        cases.append({"template": {"positions": (pos - centroid).tolist(), "radii": [0.5, 0.5],
                                   "volume_unit": volume, "inertia_unit": tensor.tolist()},
                      "size_m": 0.02, "density": 1000.0})
        v, ix, iy = slab_union(0.5, c)
        refs.append((1000 * v * 0.02 ** 3, sorted([ix, iy, iy])))
    path = tmp_path / "cases.json"
    path.write_text(json.dumps(cases))
    out = subprocess.run(["/usr/bin/python3", str(ROOT / "tests" / "yade_checks" / "clump_properties.py"), str(path)],
                         capture_output=True, text=True, timeout=120, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    for g, (mass, inertia) in zip(got, refs):
        assert g["mass"] == pytest.approx(mass, rel=3e-3)
        assert g["inertia"] == pytest.approx([i * 1000 * 0.02 ** 5 for i in inertia], rel=5e-3)


@pytest.fixture(scope="module")
def friction_pair(tmp_path_factory):
    """Two test-fidelity device runs, low and high particle friction, run side by side."""
    from concurrent.futures import ThreadPoolExecutor

    from dem_cal.trying import try_scene

    work = tmp_path_factory.mktemp("flow")
    runs = {"low": {"friction_coefficient": 0.2, "wall_friction_coefficient": 0.2}, "high": {"friction_coefficient": 0.9, "wall_friction_coefficient": 0.9}}
    with ThreadPoolExecutor(2) as pool:
        futures = {k: pool.submit(try_scene, "flow_device", v, "test", 1, work / k, 600) for k, v in runs.items()}
        out = {k: f.result() for k, f in futures.items()}
    for k, o in out.items():
        assert o["status"] == "ok", (k, o)
    results = {}
    for k, o in out.items():
        results[k] = json.loads((Path(o["run_dir"]) / "result.json").read_text())
        results[k]["run_dir"] = Path(o["run_dir"])
    return results


@requires_yade
def test_mass_flow_is_steady_and_falls_when_friction_rises(friction_pair):
    import pandas as pd

    low, high = friction_pair["low"], friction_pair["high"]
    for result in (low, high):
        assert result["responses"]["settled"] == 1.0 and result["diagnostics"]["end_reason"] == "settled"
    assert high["responses"]["mass_flow_kg_s"] < 0.85 * low["responses"]["mass_flow_kg_s"]
    # steady: inside the reported window the discharge curve is a straight line
    for result in (low, high):
        w0, w1 = result["diagnostics"]["flow_window_s"]
        assert 0 < w0 < w1
        series = pd.read_csv(result["run_dir"] / "series.csv")
        dis = series[series.series == "discharge"]
        part = dis[(dis.time_s >= w0) & (dis.time_s <= w1)]
        slope, icpt = np.polyfit(part.time_s, part.discharged_mass_kg, 1)
        resid = part.discharged_mass_kg - (slope * part.time_s + icpt)
        assert 1 - resid.var() / part.discharged_mass_kg.var() > 0.98
        assert slope == pytest.approx(result["responses"]["mass_flow_kg_s"], rel=1e-6)


@requires_yade
def test_repose_estimators_agree_on_a_real_settled_bed(friction_pair):
    for result in friction_pair.values():
        sig, lin = result["responses"]["repose_angle_rad"], result["responses"]["repose_angle_linear_rad"]
        assert 0.1 < sig < 1.0 and 0.1 < lin < 1.0
        assert abs(sig - lin) < math.radians(10)
        assert result["diagnostics"]["sigmoid_fit"]["r2"] > 0.8
    # rougher rocks pile steeper
    assert friction_pair["high"]["responses"]["repose_angle_rad"] > friction_pair["low"]["responses"]["repose_angle_rad"]


def flow_study(tmp_path, **fixed):
    from conftest import write_study

    return write_study(tmp_path, {
        "name": "shapes", "scene": "flow_device", "fidelity": "test", "fixed": fixed,
        "factors": [{"name": "friction_coefficient", "low": 0.2, "high": 0.6, "unit": "-"}],
        "plans": [{"name": "ff", "design": "full_factorial"}]})


def test_a_users_stl_is_found_beside_the_study_and_its_content_names_the_runs(tmp_path):
    from dem_cal import load_study
    from dem_cal.planning import expand

    scan = tmp_path / "scans" / "my_rock.stl"
    scan.parent.mkdir()
    ct.write_stl(scan, ct.read_stl(SCENES / "shapes" / "rock_c.stl"), "scan")
    study = load_study(flow_study(tmp_path, shape_stl="scans/my_rock.stl"))
    assert study.fixed["shape_stl"] == str(scan.resolve())
    before = [r["run_id"] for p in expand(study) for r in p.runs]
    ct.write_stl(scan, ct.read_stl(SCENES / "shapes" / "rock_a.stl"), "scan")  # the user rescans the rock
    after = [r["run_id"] for p in expand(study) for r in p.runs]
    assert len(before) == 2 and not set(before) & set(after)
    shipped = load_study(flow_study(tmp_path, shape_stl="rock_b.stl"))
    assert shipped.fixed["shape_stl"] == "rock_b.stl"


@pytest.mark.parametrize("value, words", [("nowhere.stl", "no file"), (3.0, "must be a file name or path"),
                                          ("", "must be a file name or path")])
def test_a_bad_shape_file_names_the_key(tmp_path, value, words):
    from dem_cal import load_study
    from dem_cal.errors import StudyError

    with pytest.raises(StudyError) as err:
        load_study(flow_study(tmp_path, shape_stl=value))
    assert "fixed.shape_stl" in str(err.value) and words in str(err.value)


def test_a_file_parameter_cannot_be_a_factor(tmp_path):
    from conftest import write_study
    from dem_cal import load_study
    from dem_cal.errors import StudyError

    path = write_study(tmp_path, {"name": "x", "scene": "flow_device", "fidelity": "test",
                                  "factors": [{"name": "shape_stl", "low": 0, "high": 1, "unit": "-"}],
                                  "plans": [{"name": "ff", "design": "full_factorial"}]})
    with pytest.raises(StudyError, match="is a file, not a number"):
        load_study(path)
