"""Hardening: random kill -9 of the coordinator, a full disk, two runs on one study, determinism,
and parameter values that look like shell code."""
import json
import os
import random
import signal
import sqlite3
import subprocess
import time
from pathlib import Path

import pytest

from conftest import DEM_CAL, SCENES, requires_yade, write_study

pytestmark = requires_yade


def faulty_study(name, n=16, sleep_s=0.3, **extra):
    return {"name": name, "scene": "faulty", "fidelity": "test", "fixed": {"sleep_s": sleep_s},
            "factors": [{"name": "x", "low": -3.0, "high": 3.0, "unit": "m"}],
            "plans": [{"name": "lhs", "design": "latin_hypercube", "n": n, "seed": 4}],
            "executor": {"jobs": 2, "retries": 0, "timeout_s": 60}, **extra}


def ok_run_dirs(runs: Path) -> set[str]:
    out = set()
    for p in runs.glob("*/result.json"):
        try:
            if json.loads(p.read_text())["status"] == "ok":
                out.add(p.parent.name)
        except (OSError, ValueError):
            pass
    return out


def invocation_count(run_dir: Path) -> int:
    return len((run_dir / "invocations.log").read_text().splitlines())


def test_ten_random_kills_lose_nothing_and_rerun_nothing_finished(tmp_path, fault_scenes):
    path = write_study(tmp_path, faulty_study("kills"))
    study_dir = tmp_path / "studies" / "kills"
    runs = study_dir / "runs"
    rng = random.Random(20261213)
    # invocations of each run when it was first seen finished: it must never be started after that
    # (a run killed mid-way and started again before it finished legitimately has two)
    seen_finished: dict[str, int] = {}
    for kill in range(10):
        proc = subprocess.Popen([*DEM_CAL, "run", str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if kill % 3 == 0:  # during start-up, planning and the first store writes
            time.sleep(rng.uniform(0.05, 1.5))
        else:  # once a run has finished in this attempt, at a random moment of the next ones
            before = len(ok_run_dirs(runs))
            deadline = time.time() + 60
            while len(ok_run_dirs(runs)) == before and time.time() < deadline and proc.poll() is None:
                time.sleep(0.05)
            time.sleep(rng.uniform(0.0, 0.8))
        for r in ok_run_dirs(runs):
            seen_finished.setdefault(r, invocation_count(runs / r))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if (study_dir / "store.sqlite").exists():
            with sqlite3.connect(study_dir / "store.sqlite") as db:
                assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    final = subprocess.run([*DEM_CAL, "run", str(path)], capture_output=True, text=True, timeout=300)
    assert final.returncode == 0, final.stderr[-2000:]
    with sqlite3.connect(study_dir / "store.sqlite") as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        per_point = db.execute("SELECT j.point, COUNT(*), SUM(r.status = 'ok') FROM jobs j JOIN runs r "
                               "ON r.run_id = j.run_id GROUP BY j.point").fetchall()
    assert len(per_point) == 16 and all(n == 1 and ok == 1 for _, n, ok in per_point)
    invocations = {d.name: len((d / "invocations.log").read_text().splitlines()) for d in runs.iterdir()}
    assert len(invocations) == 16
    assert all(invocations[r] == n for r, n in seen_finished.items()), "a finished run ran again"
    assert len(seen_finished) >= 4  # the kills did land in the middle of the batch
    left = subprocess.run(["pgrep", "-f", str(fault_scenes / "faulty.py")], capture_output=True, text=True)
    assert left.stdout.strip() == ""


@pytest.mark.parametrize("free_bytes", [512, 12 * 1024])
def test_a_full_disk_fails_the_runs_with_a_reason_and_the_batch_goes_on(tmp_path, fault_scenes, free_bytes):
    disk = tmp_path / "small_disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        (disk / "filler").write_bytes(b"\0" * (64 * 1024 - free_bytes))  # params.json fits, or not even that
        path = write_study(tmp_path, faulty_study("full_disk", n=3, sleep_s=0.0))
        study_dir = tmp_path / "studies" / "full_disk"
        study_dir.mkdir(parents=True)
        (study_dir / "runs").symlink_to(disk)  # the run directories are on the full disk, the store is not
        out = subprocess.run([*DEM_CAL, "run", str(path)], capture_output=True, text=True, timeout=300)
        assert out.returncode == 1, out.stderr[-2000:]  # runs failed, the batch itself finished
        status = json.loads(subprocess.run([*DEM_CAL, "status", "--json", str(path)], capture_output=True,
                                           text=True).stdout)
        assert status["counts"].get("failed") == 3
        for r in status["runs"]:  # the coordinator could not write the run, or YADE could not write its result
            assert r["failure_class"] in ("io_error", "crash"), r
        assert "Traceback" not in out.stderr
        if free_bytes < 4096:
            assert out.stderr.count("No space left on device") == 3
    finally:
        subprocess.run(["umount", str(disk)])


def test_two_runs_on_one_study_wait_their_turn_and_run_nothing_twice(tmp_path, fault_scenes):
    path = write_study(tmp_path, faulty_study("together", n=6, sleep_s=0.5))
    first = subprocess.Popen([*DEM_CAL, "run", str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    second = subprocess.run([*DEM_CAL, "run", "--wait", str(path)], capture_output=True, text=True, timeout=300)
    first.communicate(timeout=300)
    assert first.returncode == 0 and second.returncode == 0, second.stderr
    assert "6 already done" in second.stdout or "0 to run" in second.stdout
    runs = tmp_path / "studies" / "together" / "runs"
    assert all(len((d / "invocations.log").read_text().splitlines()) == 1 for d in runs.iterdir())
    with sqlite3.connect(tmp_path / "studies" / "together" / "store.sqlite") as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_values_that_look_like_shell_code_never_reach_a_shell(tmp_path):
    from dem_cal.trying import try_scene

    import shutil

    odd = tmp_path / "rock 'a'; touch PWNED; $(touch PWNED2) `touch PWNED3`.stl"
    shutil.copy(SCENES / "shapes" / "sphere.stl", odd)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        out = try_scene("flow_device", {"shape_stl": odd.name, "clump_count": 40, "clump_spheres": 1,
                                        "max_time_s": 0.5, "door_open_time_s": 0.1, "min_discharged_fraction": 0.0},
                        "test", 0, tmp_path / "work", 300)
    finally:
        os.chdir(cwd)
    assert out["status"] in ("ok", "failed")  # whatever the physics of 0.5 s, the run itself happened
    params = json.loads((Path(out["run_dir"]) / "params.json").read_text())["params"]
    assert params["shape_stl"] == str(odd.resolve())
    for name in ("PWNED", "PWNED2", "PWNED3"):
        assert not list(tmp_path.rglob(name)) and not Path(name).exists()


# Relative difference between a two-thread and a one-thread run of the same run id on the same cached
# packing, at the test fidelity (README, Hardening): OpenMP sums contact forces in another order.
THREADS_TOLERANCE = {"peak_force_N": 0.05, "stiffness_N_m": 0.05, "apparent_young_modulus_Pa": 0.05}


def test_one_thread_repeats_to_the_last_digit_and_two_threads_stay_within_tolerance(tmp_path):
    from dem_cal.trying import try_scene

    # one work folder: the packing built by the first run is the cache every later run reads, as in a study
    runs = {name: try_scene("brazilian", {}, "test", 3, tmp_path, 600, threads)
            for name, threads in (("one_a", 1), ("one_b", 1), ("two", 2))}
    assert all(r["status"] == "ok" for r in runs.values())
    assert runs["one_a"]["responses"] == runs["one_b"]["responses"]
    for response, tol in THREADS_TOLERANCE.items():
        one, two = runs["one_a"]["responses"][response], runs["two"]["responses"][response]
        assert abs(two / one - 1) < tol, (response, one, two)
