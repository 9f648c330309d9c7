"""The benchmarks' resume: a run that finished in an earlier benchmark's folder is read back, not run again,
only when its parameters, seed and level are those asked for, and the time two runs shared is measured."""
import json
import os
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from side_by_side import finished_run, overlap  # noqa: E402

PARAMS = {"max_time_s": 0.5, "replacement": "at_time", "surface_protrusion": 1.0}


def write_run(folder: Path, status: str = "ok", started: float = 1.8e9, ended: float = 1.8e9 + 600) -> Path:
    run = folder / "abc123"
    run.mkdir(parents=True)
    (run / "params.json").write_text(json.dumps({"params": PARAMS, "seed": 4, "fidelity": "test",
                                                 "scene_hash": "f00d"}))
    (run / "yade.log").write_text(f"--- dem-cal: python scene.py {run} (threads=1) at {time.ctime(started - 900)}\n"
                                  "a failed first try\n"
                                  f"--- dem-cal: python scene.py {run} (threads=1) at {time.ctime(started)}\n")
    (run / "result.json").write_text(json.dumps({"status": status, "responses": {"product_p50_m": 0.01},
                                                 "diagnostics": {}}))
    os.utime(run / "result.json", (ended, ended))
    return run


def test_a_finished_run_with_the_same_parameters_seed_and_level_is_read_back(tmp_path):
    run = write_run(tmp_path)
    out = finished_run(tmp_path, dict(PARAMS), 4, "test")
    assert out["reused"] and out["run_dir"] == str(run) and out["scene_hash"] == "f00d"
    assert out["responses"]["product_p50_m"] == 0.01
    # its span runs from the last start its log records to its result file
    assert out["ran_from"] == pytest.approx(1.8e9, abs=1) and out["ran_to"] == pytest.approx(1.8e9 + 600)


@pytest.mark.parametrize("params, seed, level", [({**PARAMS, "surface_protrusion": 0.0}, 4, "test"),
                                                 (PARAMS, 5, "test"), (PARAMS, 4, "default")])
def test_any_other_run_is_run_again(tmp_path, params, seed, level):
    write_run(tmp_path)
    assert finished_run(tmp_path, params, seed, level) is None


def test_a_failed_or_unfinished_run_is_run_again(tmp_path):
    write_run(tmp_path, status="failed")
    assert finished_run(tmp_path, PARAMS, 4, "test") is None
    (tmp_path / "abc123" / "result.json").unlink()
    assert finished_run(tmp_path, PARAMS, 4, "test") is None


def test_overlap_is_the_share_of_the_shorter_run_spent_beside_the_other():
    long, short = {"ran_from": 0.0, "ran_to": 100.0}, {"ran_from": 80.0, "ran_to": 120.0}
    assert overlap(long, short) == pytest.approx(0.5) == overlap(short, long)
    assert overlap(long, {"ran_from": 10.0, "ran_to": 20.0}) == 1.0
    assert overlap(long, {"ran_from": 200.0, "ran_to": 300.0}) == 0.0
