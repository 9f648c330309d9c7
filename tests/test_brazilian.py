"""The Brazilian scene in real YADE: the responses calibration relies on are finite, positive and move the right way."""
import json
import math
from pathlib import Path

import pandas as pd
import pytest

from conftest import brazilian_study, requires_yade, write_study
from dem_cal import load_study, results_frame, run
from dem_cal.batch import run_dir_of

pytestmark = requires_yade


@pytest.fixture(scope="module")
def factorial(tmp_path_factory):
    """2x2 full factorial over bond tensile strength and Young's modulus, at the test fidelity (4 runs)."""
    folder = tmp_path_factory.mktemp("brazilian")
    study = load_study(write_study(folder, brazilian_study()))
    result = run(study)
    return study, result, results_frame(study)


def test_all_runs_finish_with_a_broken_disc(factorial):
    study, result, frame = factorial
    assert result.ok == 4 and result.failed == 0
    assert set(frame.stop_reason) == {"post_peak_drop"}
    for rid in frame.run_id:
        rd = run_dir_of(study, rid)
        res = json.loads((rd / "result.json").read_text())
        assert res["diagnostics"]["yade_version"] == "2023.02a"
        assert res["responses"]["particle_count"] > 100 and res["responses"]["bond_count"] > 2 * 100
        assert 0 < res["responses"]["broken_bond_fraction"] < 1
        header = (rd / "series.csv").read_text().splitlines()[0]
        assert header.startswith("series,time_s,platen_displacement_m,force_N,transverse_expansion_m")


def test_strength_and_stiffness_are_finite_and_positive(factorial):
    _, _, frame = factorial
    for col in ("tensile_strength_Pa", "stiffness_N_m", "apparent_young_modulus_Pa", "peak_force_N"):
        values = frame[col].astype(float)
        assert all(math.isfinite(v) and v > 0 for v in values), (col, values.tolist())
    # sigma_t = 2F/(pi D t) on the test disc (D = 40 mm, t = 12 mm)
    ratio = frame.tensile_strength_Pa / (2 * frame.peak_force_N / (math.pi * 0.04 * 0.012))
    assert ratio.tolist() == pytest.approx([1.0] * 4)


def test_tensile_strength_rises_with_bond_strength(factorial):
    _, _, frame = factorial
    for _, level in frame.groupby("young_modulus_Pa"):
        level = level.sort_values("bond_tensile_strength_Pa")
        low, high = level.tensile_strength_Pa.tolist()
        assert high > 1.3 * low, (low, high)


def test_the_share_of_tension_breaks_falls_as_the_bonds_grow_strong_in_tension_against_shear(factorial):
    """With the shear strength fixed (40 MPa), a bond three times as strong in tension (10 -> 30 MPa) breaks
    in shear more often; the share is (tension + 0.5) / (all + 1) of the run's break counts."""
    study, _, frame = factorial
    shares = {}
    for _, row in frame.iterrows():
        r = json.loads((run_dir_of(study, row.run_id) / "result.json").read_text())["responses"]
        tension, shear = r["tensile_bond_breaks"], r["shear_bond_breaks"]
        assert r["tensile_break_share"] == pytest.approx((tension + 0.5) / (tension + shear + 1.0))
        shares[(row.young_modulus_Pa, row.bond_tensile_strength_Pa)] = r["tensile_break_share"]
    for modulus in {e for e, _ in shares}:
        assert shares[(modulus, 3.0e7)] < shares[(modulus, 1.0e7)] - 0.05, shares


def test_stiffness_and_apparent_modulus_rise_with_young_modulus(factorial):
    _, _, frame = factorial
    for _, level in frame.groupby("bond_tensile_strength_Pa"):
        level = level.sort_values("young_modulus_Pa")
        k_low, k_high = level.stiffness_N_m.tolist()
        e_low, e_high = level.apparent_young_modulus_Pa.tolist()
        assert k_high > 1.5 * k_low, (k_low, k_high)  # the modulus was tripled
        assert e_high > 1.5 * e_low, (e_low, e_high)


def test_one_thread_runs_are_deterministic_and_a_series_is_its_specimens(factorial, tmp_path):
    """A run of two specimens: the first is, bit for bit, what a fresh one-specimen process gives at the run's
    seed, the second what one gives at its own seed (nothing of the first survives the reset); responses are
    their mean."""
    study, _, frame = factorial
    first = frame.iloc[0]
    from dem_cal.runner import execute_run, write_params

    params = json.loads((run_dir_of(study, first.run_id) / "params.json").read_text())["params"]
    outs = []
    for k, (seed, specimens) in enumerate(((3, 2), (3 + 7919, 1), (3, 1))):
        row = {"run_id": f"r{k}", "scene": "brazilian", "scene_hash": study.scene.code_hash(), "seed": seed,
               "fidelity": "test", "params": {**params, "specimens": specimens}}
        write_params(tmp_path / row["run_id"], row)
        outs.append(execute_run(tmp_path / row["run_id"], study.scene.script, threads=1, timeout_s=300,
                                cache_dir=tmp_path / "cache"))
        assert outs[-1]["status"] == "ok", outs[-1].get("reason")
    series = pd.read_csv(tmp_path / "r0" / "series.csv")
    peaks = series[series.series == "force_displacement"].groupby("specimen").force_N.max()
    assert peaks[0] == outs[2]["responses"]["peak_force_N"] and peaks[1] == outs[1]["responses"]["peak_force_N"]
    assert peaks[0] == pytest.approx(first.peak_force_N, rel=0.01)  # the study's own run of these parameters
    sigma = 2 * peaks.to_numpy() / (math.pi * 0.04 * 0.012)
    r = outs[0]["responses"]
    assert r["tensile_strength_Pa"] == pytest.approx(sigma.mean(), rel=1e-12)
    assert r["tensile_strength_cv"] == pytest.approx(sigma.std(ddof=1) / sigma.mean(), rel=1e-9)
    assert outs[0]["diagnostics"]["specimens"] == 2


def _legacy_vtk(path):
    """A legacy ASCII VTK file read plainly: point count, line count, the names of its point fields."""
    lines = path.read_text().splitlines()
    points = next(int(line.split()[1]) for line in lines if line.startswith("POINTS"))
    cells = [int(line.split()[1]) for line in lines if line.startswith("LINES")]
    fields = [line.split()[1] for line in lines if line.split()[:1] in (["SCALARS"], ["VECTORS"])]
    return points, (cells or [0])[0], fields


def test_vtk_frames_hold_every_particle_and_the_intact_bonds(tmp_path):
    """A `test`-level disc with VTK frames every 1000 steps: each frame's spheres are the disc's particles
    with radius, velocity, fragment, broken-bond count and clump; its bonds are lines, fewer at the end than
    made; frames.pvd names only files that exist; the last frame matches the run's particles series."""
    from dem_cal.trying import try_scene

    out = try_scene("brazilian", workdir=tmp_path, vtk_every_steps=1000)
    assert out["status"] == "ok"
    folder = Path(out["run_dir"]) / "vtk"
    index = (folder / "frames.pvd").read_text()
    files = [part.split('"')[0] for part in index.split('file="')[1:]]
    assert files and all((folder / f).exists() for f in files)
    spheres = sorted(folder.glob("run-spheres-*.vtk"))
    bonds = sorted(folder.glob("run-intrs-*.vtk"))
    assert len(spheres) >= 3 and len(bonds) == len(spheres)
    count = out["responses"]["particle_count"]
    for path in spheres:
        points, _, fields = _legacy_vtk(path)
        assert points == count
        assert fields == ["radius", "velocity", "fragment", "broken_bonds", "clump"]
    made = out["responses"]["bond_count"]
    intact = [_legacy_vtk(path)[1] for path in bonds]
    assert made >= intact[0] and intact == sorted(intact, reverse=True) and intact[-1] < made
    assert intact[-1] == round(made * (1 - out["responses"]["broken_bond_fraction"]))
    series = pd.read_csv(folder.parent / "series.csv")
    particles = series[series.series == "particles"]
    assert len(particles) == count
    assert particles.broken_bonds.sum() == 2 * (made - intact[-1])  # each broken bond counts at both spheres
