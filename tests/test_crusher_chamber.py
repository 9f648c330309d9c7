"""Cone crusher chamber geometry (no YADE): the profile reader and the nutating mantle's gaps."""
import math
import sys

import numpy as np
import pytest

from conftest import SCENES

sys.path.insert(0, str(SCENES))
import crusher_chamber as cc  # noqa: E402

CHAMBERS = SCENES / "chambers"


def test_the_shipped_profiles_read_back(tmp_path):
    mantle = cc.read_profile(CHAMBERS / "lab_mantle.csv")
    assert mantle.shape == (3, 2) and mantle[0, 1] == 0.0 and mantle[0, 0] == pytest.approx(0.1)
    for name in ("new", "worn", "worn_compensated"):
        concave = cc.read_profile(CHAMBERS / f"lab_concave_{name}.csv")
        assert np.all(np.diff(concave[:, 1]) > 0)
    # millimetres are read as such, a file listed top-down is sorted
    path = tmp_path / "mm.csv"
    path.write_text("# a comment\nr_mm,z_mm\n40,120\n100,0\n")
    assert cc.read_profile(path) == pytest.approx(np.array([[0.1, 0.0], [0.04, 0.12]]))


@pytest.mark.parametrize("text, words", [
    ("", "no header and no points"),
    ("r,z\n1,2\n3,4\n", "header must be 'r_m,z_m' or 'r_mm,z_mm'"),
    ("r_m,z_m\n0.1,0.0\n", "at least two points"),
    ("r_m,z_m\n0.1,0.0\n0.08,abc\n", "line 3: not numbers"),
    ("r_m,z_m\n0.1,0.0\n0.08\n", "line 3: two values expected"),
    ("r_m,z_m\n0.1,0.0\n-0.08,0.1\n", "line 3: a radius cannot be negative"),
    ("r_m,z_m\n0.1,0.0\n0.08,0.1\n0.07,0.05\n", "z must increase (or decrease) strictly"),
    ("r_m,z_m\n0.1,0.0\nnan,0.1\n", "values must be finite"),
])
def test_malformed_profiles_get_clear_errors(tmp_path, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(cc.ProfileError) as err:
        cc.read_profile(path)
    assert words in str(err.value) and "bad.csv" in str(err.value)


def test_a_missing_profile_says_so(tmp_path):
    with pytest.raises(cc.ProfileError, match="cannot be read"):
        cc.read_profile(tmp_path / "nothing.csv")


def test_the_shipped_stl_liners_are_the_profiles_they_were_revolved_from(tmp_path):
    for name in ("lab_mantle", "lab_concave_new"):
        assert cc.profile_from_stl(CHAMBERS / f"{name}.stl") == pytest.approx(
            cc.read_profile(CHAMBERS / f"{name}.csv"), abs=1e-7)
    # a binary STL of a part arc (a sector's liner) reads the same
    worn = cc.read_profile(CHAMBERS / "lab_concave_worn.csv")
    tris = cc.revolution_triangles(worn, np.linspace(-0.6, 0.6, 9)).astype("<f4")
    path = tmp_path / "worn.stl"
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + np.uint32(len(tris)).tobytes())
        for t in tris:
            f.write(np.zeros(3, "<f4").tobytes() + t.tobytes() + b"\0\0")
    assert cc.profile_from_stl(path) == pytest.approx(worn, abs=1e-6)


@pytest.mark.parametrize("change, words", [
    (lambda t: t + (0.005, 0.0, 0.0), "not a surface of revolution about the z axis: at z = -0.005 m"),
    (lambda t: t * 1000.0, "dem-cal reads an STL in m (was it written in mm?)"),
    (lambda t: 0.1 * t * (1.0, 1.0, 0.0) / np.hypot(t[..., :1], t[..., 1:2]), "1 height(s); a liner needs two"),
    (None, "not a readable STL"),
])
def test_malformed_stl_liners_get_clear_errors(tmp_path, change, words):
    from clump_templates import write_stl

    path = tmp_path / "bad.stl"
    if change is None:
        path.write_text("solid liner\n  facet normal 0 0 1\n")
    else:
        concave = cc.read_profile(CHAMBERS / "lab_concave_new.csv")
        write_stl(path, change(cc.revolution_triangles(concave, np.linspace(0.0, 1.0, 8))))
    with pytest.raises(cc.ProfileError) as err:
        cc.profile_from_stl(path)
    assert words in str(err.value) and "bad.stl" in str(err.value)


@pytest.fixture(scope="module")
def chamber():
    mantle = cc.read_profile(CHAMBERS / "lab_mantle.csv")
    concave = cc.read_profile(CHAMBERS / "lab_concave_new.csv")
    pivot, throw = 0.6, 0.006
    gamma = cc.nutation_for_throw(mantle, concave, pivot, throw)
    return mantle, concave, pivot, throw, gamma


def test_gaps_at_the_close_and_open_side_over_a_cycle(chamber):
    mantle, concave, pivot, throw, gamma = chamber
    assert gamma == pytest.approx(math.atan(throw / (2 * pivot)), rel=0.1)  # ~ throw / (2 x pivot height)
    css = cc.gap_at(mantle, concave, pivot, gamma, 0.0, 0.0)
    phases = np.linspace(0, 2 * math.pi, 8, endpoint=False)
    # wherever the close side is, the gap there is the CSS and opposite it CSS + throw
    for phase in phases:
        assert cc.gap_at(mantle, concave, pivot, gamma, phase, phase) == pytest.approx(css, abs=2e-5)
        assert cc.gap_at(mantle, concave, pivot, gamma, phase, phase + math.pi) == pytest.approx(css + throw, abs=2e-5)
    # seen from one place, the gap opens and closes once per eccentric revolution
    seen = np.array([cc.gap_at(mantle, concave, pivot, gamma, phase, 0.0) for phase in np.linspace(0, math.pi, 7)])
    assert np.all(np.diff(seen) > 0) and seen[0] == pytest.approx(css, abs=2e-5)
    assert seen[-1] == pytest.approx(css + throw, abs=2e-5)


def test_raising_the_mantle_sets_the_css(chamber):
    mantle, concave, pivot, throw, gamma = chamber
    lift = cc.mantle_lift_for_css(mantle, concave, pivot, gamma, 0.008)
    assert lift > 0  # a smaller CSS: the mantle goes up into the narrowing chamber
    assert cc.gap_at(mantle + (0.0, lift), concave, pivot, gamma, 0.0, 0.0) == pytest.approx(0.008, abs=2e-5)
    with pytest.raises(ValueError, match="no mantle height"):
        cc.mantle_lift_for_css(mantle, concave, pivot, gamma, 0.2)


def test_wear_opens_the_css_and_the_compensated_liner_restores_it(chamber):
    mantle, concave, pivot, throw, gamma = chamber
    css = {name: cc.gap_at(mantle, cc.read_profile(CHAMBERS / f"lab_concave_{name}.csv"), pivot, gamma, 0.0, 0.0)
           for name in ("new", "worn", "worn_compensated")}
    assert css["worn"] > css["new"] + 0.001
    assert css["worn_compensated"] == pytest.approx(css["new"], abs=5e-5)


def test_the_product_size_a_mass_fraction_passes_weighs_pieces_by_mass():
    # pieces of 1, 2 and 3 mm weighing 1, 1 and 2 g: half the mass passes 2 mm, 80 % passes 2.6 mm
    sizes, masses = [0.003, 0.001, 0.002], [2.0, 1.0, 1.0]
    assert cc.mass_percentile(sizes, masses, 0.5) == pytest.approx(0.002)
    assert cc.mass_percentile(sizes, masses, 0.8) == pytest.approx(0.0026)
    assert math.isnan(cc.mass_percentile([], [], 0.5))


def test_the_scenes_kinematics_set_the_css_and_the_throw_and_refuse_an_impossible_chamber():
    """`Kinematics` turns the crusher's parameters into the mantle's tilt and lift: the close side setting
    and the throw it was asked for, on the shipped chamber; a throw the liners cannot give is a ChamberError."""
    import json

    p = {n: s["default"] for n, s in json.loads((SCENES / "cone_crusher.json").read_text())["parameters"].items()}
    k = cc.Kinematics(p, str(CHAMBERS))
    close, open_ = k.gaps(0.0)
    assert close == pytest.approx(p["css_m"], rel=1e-3) and open_ - close == pytest.approx(p["throw_m"], rel=0.05)
    assert np.linalg.norm(k.axis(1.0)) == pytest.approx(1.0) and k.close_azimuth(k.start) == 0.0
    with pytest.raises(cc.ChamberError, match="chamber"):
        cc.Kinematics({**p, "throw_m": 10.0}, str(CHAMBERS))
    with pytest.raises(cc.ChamberError):
        cc.Kinematics({**p, "concave_profile": "no_such_liner.csv"}, str(CHAMBERS))
