"""Fault injection into the orchestration: every failing run is recorded with its class, the batch goes on.

The scene here is ``fault_scenes/faulty.py``, run by Debian's python3 through the real
scene_kit; it simulates nothing and claims no physics, and needs YADE only for its NaN body (mode 4).
"""
import json
import os
import subprocess
import time
from pathlib import Path

import pytest

from conftest import DEM_CAL, requires_yade, write_study
from dem_cal import load_study, run, status
from dem_cal.runner import _die_with, execute_run, write_params
from dem_cal.scenes import load_scene


def one_run(tmp_path, mode, timeout_s=60.0, sleep_s=0.0):
    scene = load_scene("faulty")
    rd = tmp_path / f"run{mode}"
    write_params(rd, {"run_id": f"r{mode}", "scene": "faulty", "scene_hash": "-", "seed": 0, "fidelity": "test",
                      "params": {"mode": mode, "x": 2.0, "sleep_s": sleep_s}})
    return execute_run(rd, scene.script, timeout_s=timeout_s), rd


@pytest.mark.parametrize("mode,klass,words", [
    (0, None, None),
    (1, "scene_error", "injected scene error"),
    (2, "crash", "signal 6"),
    pytest.param(4, "exploded", "non-finite", marks=requires_yade),
    (5, "bad_result", "unreadable"),
    (6, "no_breakage", "never failed"),
])
def test_each_fault_is_classified(tmp_path, fault_scenes, mode, klass, words):
    out, rd = one_run(tmp_path, mode)
    assert out["failure_class"] == klass
    if klass is None:
        assert out["status"] == "ok" and out["responses"] == {"y": 4.0}
    else:
        assert out["status"] == "failed" and words in out["reason"]
        assert out["log_tail"] and (rd / "yade.log").exists()


def test_a_hung_run_is_killed_with_its_whole_process_tree(tmp_path, fault_scenes):
    t0 = time.time()
    out, rd = one_run(tmp_path, 3, timeout_s=3.0)
    assert out["failure_class"] == "timeout" and time.time() - t0 < 30
    pid = int((rd / "invocations.log").read_text().split()[0])
    time.sleep(0.5)
    assert not os.path.exists(f"/proc/{pid}")
    grandchild = Path(f"/proc/{int((rd / 'grandchild.pid').read_text())}/stat")
    alive = grandchild.exists() and grandchild.read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie is dead
    assert not alive, f"the run's grandchild ({grandchild.parent}) is left running"


@requires_yade
def test_batch_goes_on_and_records_failures(tmp_path, fault_scenes):
    data = {"name": "faults", "scene": "faulty", "fidelity": "test",
            "factors": [{"name": "x", "low": -1.0, "high": 1.0, "unit": "m"}],
            "conditions": [{"name": f"m{m}", "mode": m} for m in (0, 1, 2, 3, 4, 6)],
            "plans": [{"name": "p", "design": "full_factorial", "levels": 2}],
            "executor": {"jobs": 2, "timeout_s": 4, "retries": 1}}
    study = load_study(write_study(tmp_path, data))
    events = []
    res = run(study, on_event=lambda kind, d: events.append((kind, d.get("failure_class"))))
    assert res.total == 12 and res.ok == 2 and res.failed == 10
    # crash and timeout are retried once (2 runs each), deterministic failures are not
    assert res.retried == 4
    s = status(study)
    failed = s.table[s.table.status == "failed"]
    by_class = failed.groupby("condition")["failure_class"].first().to_dict()
    assert s.table.loc[s.table.condition == "m0", "status"].tolist() == ["ok", "ok"]
    assert by_class == {"m1": "scene_error", "m2": "crash", "m3": "timeout", "m4": "exploded",
                        "m6": "no_breakage"}
    assert s.table.loc[s.table.condition == "m0", "y"].tolist() == [1.0, 1.0]
    # a rerun runs nothing: failed runs stay failed until --retry-failed
    again = run(study)
    assert again.skipped == 12 and again.ok == again.failed == 0
    retried = run(study, plans=["p"], retry_failed=True)
    assert retried.failed == 10 and retried.ok == 0


def test_a_second_run_on_a_busy_study_refuses(tmp_path, fault_scenes):
    data = {"name": "busy", "scene": "faulty", "factors": [{"name": "sleep_s", "low": 2.0, "high": 2.5, "unit": "s"}],
            "plans": [{"name": "p", "design": "full_factorial"}], "executor": {"jobs": 2}}
    path = write_study(tmp_path, data)
    env = {**os.environ, "DEM_CAL_SCENES_DIR": str(fault_scenes)}
    first = subprocess.Popen([*DEM_CAL, "run", str(path)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    runs = load_study(path).study_dir / "runs"
    deadline = time.monotonic() + 30
    while len(list(runs.glob("*/invocations.log"))) < 2:  # both runs started: the first holds the study's lock
        assert time.monotonic() < deadline and first.poll() is None, "the first run never started its two runs"
        time.sleep(0.05)
    second = subprocess.run([*DEM_CAL, "run", str(path)], env=env, capture_output=True, text=True)
    assert second.returncode == 4 and "another `dem-cal run`" in second.stderr
    assert first.wait(60) == 0
    counts = [len((d / "invocations.log").read_text().splitlines()) for d in runs.iterdir()]
    assert counts == [1, 1]
    waited = subprocess.run([*DEM_CAL, "run", "--wait", str(path)], env=env, capture_output=True, text=True)
    assert waited.returncode == 0 and "2 already done" in waited.stdout
    assert json.loads(subprocess.run([*DEM_CAL, "status", "--json", str(path)], env=env, capture_output=True,
                                     text=True).stdout)["counts"]["ok"] == 2


def test_a_child_whose_coordinator_died_before_it_could_arm_ends_itself():
    """The race behind an orphan: the coordinator dies between fork and prctl, so no signal comes."""
    gone = subprocess.Popen(["sleep", "30"], preexec_fn=_die_with(os.getpid() + 1))  # a parent that is not ours
    assert gone.wait(timeout=10) == 1
    alive = subprocess.Popen(["sleep", "0.2"], preexec_fn=_die_with(os.getpid()))
    assert alive.wait(timeout=10) == 0
