"""Bonded meta-particles (fragments, sieve sizes, strength distributions, host replacement) and the
single-particle compression scene (small real YADE runs)."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from conftest import ROOT, SCENES, requires_yade

sys.path.insert(0, str(SCENES))
import meta_particles as mp  # noqa: E402


def grid_of_spheres(nx, ny, nz, r=1.0):
    idx = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1).reshape(-1, 3)
    return idx * 2.0 * r, np.full(len(idx), r)


def test_fragments_are_the_components_of_the_intact_bond_graph():
    # 7 spheres: a bonded triangle (0,1,2), a bonded pair (3,4) and two loose ones (5, 6)
    centres = np.array([[0, 0, 0], [2, 0, 0], [1, 1.7, 0], [10, 0, 0], [12, 0, 0], [20, 0, 0], [30, 0, 0]], float)
    radii = np.ones(7)
    masses = np.array([1, 1, 1, 2, 2, 0.5, 0.25])
    edges = [(0, 1), (1, 2), (2, 0), (3, 4)]
    pieces = mp.fragments(centres, radii, masses, edges, rock_density=1.0)
    assert [p["spheres"] for p in pieces] == [2, 3, 1, 1]
    assert [p["mass_kg"] for p in pieces] == [4.0, 3.0, 0.5, 0.25]
    assert pieces[0]["diameter_m"] == pytest.approx((6 * 4.0 / math.pi) ** (1 / 3))
    # breaking the pair's bond splits it; no bond at all leaves single spheres
    assert len(mp.fragments(centres, radii, masses, edges[:3], 1.0)) == 5
    assert len(mp.fragments(centres, radii, masses, [], 1.0)) == 7
    # the pair is a rod (sieve 2, it passes end-on), the triangle is not
    assert mp.passing(pieces, [2.0, 100.0]) == pytest.approx([4.75 / 7.75, 1.0])


def test_components_of_a_chain_and_a_ring():
    assert len(set(mp.components(6, [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]))) == 1
    labels = mp.components(6, [(0, 1), (1, 2), (2, 0), (3, 4), (4, 5), (5, 3)])
    assert len(set(labels)) == 2 and labels[0] == labels[2] != labels[3] == labels[5]


@pytest.mark.parametrize("shape, expected", [
    ((1, 1, 1), 2.0),                           # one sphere: its diameter
    ((5, 1, 1), 2.0),                           # a rod passes end-on
    ((3, 4, 5), 8.0),                           # a block: upright, the intermediate dimension
    ((6, 5, 1), (10.0 + 2.0) / math.sqrt(2)),   # a flat plate passes turned 45 degrees
])
def test_sieve_size_of_simple_shapes(shape, expected):
    centres, radii = grid_of_spheres(*shape)
    assert mp.sieve_size(mp.principal_dimensions(centres, radii)) == pytest.approx(expected, rel=1e-9)


def test_principal_dimensions_do_not_depend_on_orientation():
    centres, radii = grid_of_spheres(3, 4, 6)
    rot = mp.clump_templates.random_rotation(np.random.default_rng(3))
    assert mp.principal_dimensions(centres @ rot.T, radii) == pytest.approx(mp.principal_dimensions(centres, radii))


def box_mesh(a, b, c):
    """Closed triangle mesh of an a x b x c box centred on the origin, faces wound outwards."""
    x = np.array([[sx * a, sy * b, sz * c] for sx in (-0.5, 0.5) for sy in (-0.5, 0.5) for sz in (-0.5, 0.5)])
    hull = ConvexHull(x)
    tri = x[hull.simplices]
    outward = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), tri.mean(axis=1)) > 0
    tri[~outward] = tri[~outward][:, ::-1]
    return tri


def test_a_rock_is_laid_on_its_most_stable_face_whatever_its_orientation():
    ct = mp.clump_templates
    box = box_mesh(3.0, 2.0, 1.0) + np.array([5.0, -2.0, 7.0])
    assert ct.mesh_centroid(box) == pytest.approx([5.0, -2.0, 7.0])
    assert ct.mesh_volume(box) == pytest.approx(6.0)
    rng = np.random.default_rng(4)
    for _ in range(20):  # standing on end or on a side, it ends lying flat: its height is its thinnest extent
        turned = box @ ct.random_rotation(rng).T
        laid = turned @ ct.resting_rotation(turned).T
        assert np.ptp(laid[:, :, 2]) == pytest.approx(1.0, abs=1e-9)
    # a generated rock: lying on that face its centre is lower than on any other face of its hull
    rock = ct.random_rock(11, aspect=(1.0, 0.8, 0.5))
    laid = rock @ ct.resting_rotation(rock).T
    height = ct.mesh_centroid(laid)[2] - laid[:, :, 2].min()
    for _ in range(20):
        other = rock @ ct.random_rotation(rng).T
        assert ct.mesh_centroid(other)[2] - other[:, :, 2].min() >= height - 1e-12
    for a in ([0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [1.0, 0.0, 0.0]):  # turning a face straight up down: a half turn
        r = ct.rotation_between(np.array(a), -np.array(a))
        assert r @ a == pytest.approx(-np.array(a)) and r @ r.T == pytest.approx(np.eye(3))


def test_bimodal_radii_hold_the_asked_volume_of_fines():
    r = mp.fraction_radii(100000, 1e-3, 0.35, 0.3, 0.0, np.random.default_rng(2))
    fine = r < 0.5e-3
    v = r ** 3
    assert v[fine].sum() / v.sum() == pytest.approx(0.3, abs=0.01)
    assert set(np.round(r * 1e5).astype(int)) == {35, 100}


def test_fill_keeps_only_spheres_inside_the_rock():
    centres, radii = grid_of_spheres(10, 10, 10, r=0.05)
    cell = (centres, radii, 1.0)  # a simple-cubic "cell" of edge 1
    rock = mp.union_depth(np.array([[0.0, 0.0, 0.0]]), np.array([0.4]))
    c, r = mp.fill(rock, (-0.4,) * 3, (0.4,) * 3, cell, np.random.default_rng(0))
    assert len(r) > 50
    assert np.all(np.linalg.norm(c, axis=1) + r <= 0.4 + 1e-12)  # wholly inside
    c2, r2 = mp.fill(rock, (-0.4,) * 3, (0.4,) * 3, cell, np.random.default_rng(0), protrusion=1.0)
    assert len(r2) > len(r) and np.all(np.linalg.norm(c2, axis=1) <= 0.4 + 1e-12)  # centres inside


def test_triangle_distances_inside_beyond_an_edge_and_beyond_a_corner():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    points = [(0.2, 0.2, 0.5),    # over the face: its height
              (0.2, 0.2, -0.3),   # under it
              (0.5, -1.0, 0.0),   # beyond the edge a-b, in the plane
              (1.0, 1.0, 1.0),    # beyond the edge b-c: to its midpoint
              (-1.0, -1.0, 0.0)]  # beyond the corner a
    got = mp.triangle_distances(np.array(points), a, b, c)[:, 0]
    assert got == pytest.approx([0.5, 0.3, 1.0, math.sqrt(0.5 + 1.0), math.sqrt(2.0)])
    # against brute force over samples of the triangle
    rng = np.random.default_rng(3)
    uv = rng.random((200000, 2))
    uv[uv.sum(axis=1) > 1] = 1 - uv[uv.sum(axis=1) > 1]
    samples = uv[:, :1] * (b - a) + uv[:, 1:] * (c - a)
    probe = rng.normal(size=(20, 3))
    brute = np.linalg.norm(probe[:, None] - samples[None], axis=2).min(axis=1)
    assert mp.triangle_distances(probe, a, b, c)[:, 0] == pytest.approx(brute, abs=5e-3)


@requires_yade
@pytest.mark.parametrize("model", ["jcfpm", "moment"])
def test_host_replacement_bonds_each_meta_particle_to_itself_only(tmp_path, model):
    out = subprocess.run(["/usr/bin/python3", str(ROOT / "tests" / "yade_checks" / "meta_particle_hosts.py"),
                          str(tmp_path), model], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(got["clusters"]) == 10 and got["total_bonds"] > 100
    # the cell tiles along each of its own edges: no tile overlaps its neighbour (the packing's own
    # overlaps are ~1e-4 of a radius); tiled with its x edge, this cell's spheres overlapped by 0.42 of
    # their radii's sum and its ten meta-particles had 471 bonds against 402
    assert got["tile_overlap"] < 0.01, got["cell_edges_m"]
    assert got["near_pairs"] > 0  # neighbours were within the bonding range...
    assert got["foreign_bonds"] == 0 and got["wall_bonds"] == 0  # ...and still no bond crosses
    # the spheres protruding from a host (protrusion 0.5) are trimmed to the room: the new meta-particles
    # overlap their neighbours and the floor no more than their hosts did (untrimmed, the first round's
    # spheres went 0.12 mm into the floor its hosts rested on)
    assert got["trimmed_spheres"] > 0
    for (spheres_before, floor_before), (spheres_after, floor_after) in got["overlaps_m"]:
        assert spheres_after <= spheres_before + 1e-6 and floor_after <= floor_before + 1e-6
    for c in got["clusters"]:
        assert c["bonds"] >= c["spheres"] - 1  # enough to hold together
        assert c["mass"] == pytest.approx(c["host_mass"], rel=1e-12)  # mass kept
        assert np.linalg.norm(np.subtract(c["centroid"], c["host_pos"])) < 0.1 * 0.01  # in the host's place
    # under gravity on the floor the meta-particles keep their shape: bonded distances within 0.1 %
    assert got["broken"] == 0
    assert got["max_distance_change"] < 1e-3


@pytest.fixture(scope="module")
def weak_and_strong(tmp_path_factory):
    """Two test-fidelity runs on the same rocks, bond strengths 2x apart, side by side.  Both build the same
    packing cell at once (the cache's write is atomic), which takes no longer than one run building it
    for the other."""
    from concurrent.futures import ThreadPoolExecutor

    from dem_cal.trying import try_scene

    work = tmp_path_factory.mktemp("single_particle")
    runs = {"weak": {"bond_tensile_strength_Pa": 1.5e7}, "strong": {"bond_tensile_strength_Pa": 3e7}}
    with ThreadPoolExecutor(2) as pool:
        futures = {k: pool.submit(try_scene, "single_particle", v, "test", 1, work, 600) for k, v in runs.items()}
        return {k: f.result() for k, f in futures.items()}


@requires_yade
def test_a_compression_run_breaks_the_rocks_and_reports_finite_forces(weak_and_strong):
    out = weak_and_strong["strong"]
    assert out["status"] == "ok", out.get("reason")
    r = out["responses"]
    assert r["rocks_broken"] == r["rocks_tested"] == 3
    for key in ("median_break_force_N", "median_peak_force_N", "median_break_energy_J", "median_strength_Pa"):
        assert math.isfinite(r[key]) and r[key] > 0, key
    assert r["median_peak_force_N"] >= r["median_break_force_N"]
    assert 0 < r["broken_bond_fraction"] < 1
    assert 0.3 < r["packing_density"] < 0.75
    import pandas as pd

    series = pd.read_csv(f"{out['run_dir']}/series.csv")
    rocks = series[series.series == "rocks"]
    assert len(rocks) == 3 and (rocks.fragments >= 1).all()
    pieces = series[series.series == "fragments"]
    # every fragment is listed: per rock their masses add up to the rock's mass
    assert pieces.groupby("rock").mass_kg.sum().to_numpy() == pytest.approx(rocks.mass_kg.to_numpy(), rel=1e-9)
    assert (pieces.sieve_m > 0).all() and (pieces.diameter_m > 0).all()
    psd = series[series.series == "fragment_psd"]
    assert psd.passing_fraction.is_monotonic_increasing and psd.passing_fraction.iloc[-1] == pytest.approx(1.0)
    curve = series[(series.series == "force_displacement") & (series.rock == 0)]
    assert curve.force_N.max() == pytest.approx(rocks.peak_force_N.iloc[0])


@requires_yade
def test_stronger_bonds_give_higher_break_forces(weak_and_strong):
    weak, strong = (weak_and_strong[k]["responses"] for k in ("weak", "strong"))
    assert strong["median_break_force_N"] > 1.3 * weak["median_break_force_N"]
    assert strong["spheres_per_rock"] == weak["spheres_per_rock"]  # the same rocks


@pytest.fixture(scope="module")
def one_rock_both_bonds(tmp_path_factory):
    """The same default-level rock (seed 0, equal bond strengths) crushed with each bond model, side by side."""
    from concurrent.futures import ThreadPoolExecutor

    from dem_cal.trying import try_scene

    work = tmp_path_factory.mktemp("one_rock")
    sets = {"rocks": 1, "bond_strength_cv": 0.0, "post_break_strain": 0.15}
    with ThreadPoolExecutor(2) as pool:
        futures = {m: pool.submit(try_scene, "single_particle", {**sets, "bond_model": m}, "default", 0, work, 900)
                   for m in ("jcfpm", "moment")}
        return {m: f.result() for m, f in futures.items()}


@requires_yade
def test_a_rock_with_moment_bonds_splits_into_major_fragments(one_rock_both_bonds):
    moment = one_rock_both_bonds["moment"]
    assert moment["status"] == "ok", moment.get("reason")
    rock = moment["responses"]
    assert rock["median_major_fragments"] >= 2  # two or more pieces of >= 10 % of the rock's mass each
    assert rock["median_largest_fragment_fraction"] <= 0.9
    jcfpm = one_rock_both_bonds["jcfpm"]["responses"]  # reported, not asserted
    print("same rock, JCFpm: %s major fragments, largest %.3f; moment bond: %s, largest %.3f"
          % (jcfpm.get("median_major_fragments"), jcfpm.get("median_largest_fragment_fraction", float("nan")),
             rock["median_major_fragments"], rock["median_largest_fragment_fraction"]))


def kumar_study(**overrides):
    import yaml

    data = yaml.safe_load((ROOT / "examples" / "single_particle_kumar.yaml").read_text())
    data["targets"] = []
    data.update(overrides)
    return data


def test_the_kumar_example_loads_with_one_target_per_size_class():
    from dem_cal.study import load_study

    study = load_study(ROOT / "examples" / "single_particle_kumar.yaml")
    by = {(t.response, t.condition): t for t in study.targets}
    f = by[("median_break_force_N", "cu_16-19")]
    assert f.values_si == (4777.9,) and f.tolerance == pytest.approx(2 * 372.0)  # Delta = 2 x SE of the median
    assert sorted(by) == [("median_break_force_N", "cu_16-19"), ("median_break_force_N", "cu_9.5-11.2")]
    assert study.fixed["bond_strength_distribution"] == "weibull"


def test_choice_parameters_are_checked_and_cannot_be_factors(tmp_path):
    from conftest import write_study
    from dem_cal.errors import StudyError
    from dem_cal.study import load_study

    bad = kumar_study(fixed={"bond_strength_distribution": "lognormal"})
    with pytest.raises(StudyError, match=r"fixed.bond_strength_distribution.*one of \['equal', 'weibull', 'normal'\]"):
        load_study(write_study(tmp_path, bad))
    factor = kumar_study(factors=[{"name": "bond_strength_distribution", "low": 0, "high": 1, "unit": "-"}])
    with pytest.raises(StudyError, match="is a choice, not a number"):
        load_study(write_study(tmp_path, factor))
    report = kumar_study(report={"size_effect": {"size": "size_m", "response": "peak_force_N"}})
    with pytest.raises(StudyError, match="report.size_effect.response"):
        load_study(write_study(tmp_path, report))


@requires_yade
@pytest.mark.slow  # a whole study on real YADE
def test_a_single_particle_study_goes_from_plan_to_a_report_with_the_size_effect(tmp_path):
    from conftest import DEM_CAL, write_study

    lab = tmp_path / "lab.csv"
    lab.write_text("# source: synthetic numbers for a dem-cal test, not a measurement\n"
                   "size_class,median_break_force_N,median_break_force_se_N\nsmall,900,100\nlarge,2500,200\n")
    study = kumar_study(
        # one rock a run: with the moment bond one 9 mm and one 12 mm rock (seed 7) first broke at 352 and
        # 109 N, a single coarse rock being a draw; JCFpm's spread damage orders them by size
        fixed={"rocks": 1, "sphere_radius_m": 0.001, "cell_spheres": 300, "loading_rate_m_s": 0.1,
               "post_break_strain": 0.0, "bond_strength_distribution": "equal", "bond_model": "jcfpm"},
        conditions=[{"name": "small", "size_m": 0.009}, {"name": "large", "size_m": 0.012}],
        factors=[{"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 3.0e7, "unit": "Pa"}],
        responses=["median_break_force_N"], design_seeds=1,  # the one rock of seed 7 at every point
        plans=[{"name": "ff", "design": "full_factorial", "levels": 3}],
        surrogate={"kind": "polynomial", "terms": "linear", "selection": None, "q2_threshold": -1e9},  # plumbing, not quality
        calibration={"verify": ["min_f1"], "replicates": 1, "budget": 0},
        executor={"jobs": 2, "threads_per_job": 1, "timeout_s": 600, "retries": 0},
        targets=[{"response": "median_break_force_N", "file": str(lab), "per_condition": "size_class",
                  "column": "median_break_force_N", "scatter_column": "median_break_force_se_N", "unit": "N"}])
    path = write_study(tmp_path, study)
    out = subprocess.run([*DEM_CAL, "all", str(path)], capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    html = (tmp_path / "studies" / study["name"] / "report" / "report.html").read_text()
    assert "<h2>Size effect</h2>" in html and "Size effect: lab and simulated break force" in html

    from dem_cal import load_study
    from dem_cal.tables import size_effect_table
    from dem_cal.results import results_frame

    loaded = load_study(path)
    table = size_effect_table(loaded, results_frame(loaded)).set_index("condition")
    assert table.loc["large", "lab"] == 2500 and table.loc["large", "Delta"] == 400
    assert table.loc["small", "design runs n"] == 3 and table.loc["small", "verification n"] == 1
    # the same bonds break a larger rock at a larger force
    assert table.loc["large", "design runs mean"] > table.loc["small", "design runs mean"]


def test_the_kumar_summary_is_what_its_script_derives(tmp_path):
    out = tmp_path / "summary.csv"
    subprocess.run([sys.executable, str(ROOT / "lab_data" / "summarise_kumar2014.py"), str(out)], check=True,
                   capture_output=True)
    assert out.read_text() == (ROOT / "lab_data" / "kumar2014_single_particle_summary.csv").read_text()
