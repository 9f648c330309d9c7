"""kill -9 of `dem-cal run` mid-batch: the rerun runs only what is missing; nothing listens on a port."""
import os
import signal
import sqlite3
import subprocess
import time

from conftest import DEM_CAL, brazilian_study, requires_yade, write_study
from dem_cal import load_study, results_frame

pytestmark = requires_yade


def finished(runs_dir):
    return {d.name for d in runs_dir.glob("*") if (d / "result.json").exists()
            and '"status": "ok"' in (d / "result.json").read_text()}


def invocations(runs_dir):
    return {d.name: len((d / "invocations.log").read_text().splitlines())
            for d in runs_dir.glob("*") if (d / "invocations.log").exists()}


def listeners_of(pids):
    out = subprocess.run(["ss", "-H", "-ltunp"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if any(f"pid={p}," in line for p in pids)
            or ":9000 " in line or ":21000 " in line]


def test_kill_minus_9_then_resume(tmp_path):
    data = brazilian_study(name="resume", plans=[{"name": "ff", "design": "full_factorial", "levels": [2, 2]}])
    path = write_study(tmp_path, data)
    study = load_study(path)
    runs_dir = study.study_dir / "runs"
    coordinator = subprocess.Popen([*DEM_CAL, "run", str(path)], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
    seen_listeners = []
    deadline = time.time() + 240
    while len(finished(runs_dir)) < 2 and time.time() < deadline:
        pids = [p.split()[0] for d in runs_dir.glob("*/invocations.log") for p in d.read_text().splitlines()]
        seen_listeners += listeners_of(pids)
        time.sleep(0.3)
    done_before = finished(runs_dir)
    os.kill(coordinator.pid, signal.SIGKILL)
    coordinator.wait()
    assert 2 <= len(done_before) < 4
    assert seen_listeners == []
    time.sleep(1.0)
    # the YADE children die with their coordinator (no orphan keeps writing)
    orphans = subprocess.run(["pgrep", "-f", str(runs_dir)], capture_output=True, text=True).stdout.split()
    assert orphans == []
    with sqlite3.connect(study.study_dir / "store.sqlite") as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"

    out = subprocess.run([*DEM_CAL, "run", str(path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    frame = results_frame(study)
    assert (frame.status == "ok").all() and len(frame) == 4 and frame.run_id.is_unique
    counts = invocations(runs_dir)
    assert all(counts[rid] == 1 for rid in done_before), counts  # nothing finished ran again
    assert sum(counts.values()) <= 4 + 2  # at most the two runs in flight at the kill ran twice
    third = subprocess.run([*DEM_CAL, "run", str(path)], capture_output=True, text=True, timeout=120)
    assert "4 already done" in third.stdout and invocations(runs_dir) == counts
