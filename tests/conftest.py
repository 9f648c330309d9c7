"""Shared fixtures: study files written into temporary folders, and a scenes folder with faults."""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

# One BLAS thread in every test process, set before numpy loads: the two pytest-xdist workers share the two
# cores, and OpenBLAS's two threads in each spun against each other (the fast tier took 80 s of CPU and 54 s
# with one thread against 113 s and 70 s with two, at the same pace or a slower one).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "yade_scenes"
FAULTS = Path(__file__).resolve().parent / "fault_scenes"
DEM_CAL = [sys.executable, "-m", "dem_cal.cli"]


@functools.lru_cache(maxsize=1)
def yade_available() -> bool:
    probe = "import sys,glob; sys.path[:0]=glob.glob('/usr/lib/*/yade*/py'); import yade"
    try:
        return subprocess.run(["/usr/bin/python3", "-c", probe], capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def cli_in_process(*args) -> subprocess.CompletedProcess:
    """``dem-cal ARGS`` through click's test runner in this process, as a finished process would report it.

    The command is the one the executable runs, without the 2-3 s a new interpreter spends importing pandas,
    scikit-learn and matplotlib for a stage.  Tests of the executable itself (exit codes of a real process,
    signals, locks held by another process) start one with ``DEM_CAL``."""
    from click.testing import CliRunner

    from dem_cal.cli import main

    result = CliRunner().invoke(main, [str(a) for a in args])
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return subprocess.CompletedProcess(list(args), result.exit_code, result.stdout, result.stderr)


# A test that runs YADE is marked `yade` (deselect the tier with -m "not yade"); without Debian's yade
# package it is skipped (pytest_runtest_setup).  The fault-injection scene runs without YADE.
requires_yade = pytest.mark.yade


def shares_a_long_run(test):
    """A real-YADE test on a module's run of more than a minute (the scene page names its cost): the slow
    tier, which CI runs."""
    return requires_yade(pytest.mark.slow(test))


def write_study(folder: Path, data: dict, name: str = "study.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def scene_card(folder: Path, scene_name: str, values: dict, parameters=()) -> Path:
    """A material card of ``scene_name``'s rock at its test level with ``values`` changed, handing
    ``parameters`` to the studies that name it: what `dem-cal export --material` writes, without the study."""
    from dem_cal.cards import CARD_FORMAT, CARD_VERSION, scene_record
    from dem_cal.scenes import load_scene

    scene = load_scene(scene_name, SCENES)
    record, resolution = scene_record(scene, {**scene.defaults("test"), **values})
    card = {"format": CARD_FORMAT, "version": CARD_VERSION, "parameters": {n: record[n] for n in parameters},
            "scenes": {scene_name: record}, "resolution": {"fidelity": "test", "scenes": {scene_name: resolution}},
            "verification": {"congruent": True}}
    path = folder / f"card_{len(list(folder.glob('card_*.yaml')))}.yaml"
    path.write_text(yaml.safe_dump(card))
    return path


def brazilian_study(**overrides) -> dict:
    """A small valid Brazilian study at the test fidelity."""
    data = {
        "name": "small",
        "scene": "brazilian",
        "fidelity": "test",
        "fixed": {"density_kg_m3": 2650.0},
        "factors": [
            {"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 3.0e7, "unit": "Pa"},
            {"name": "young_modulus_Pa", "low": 1.5e10, "high": 4.5e10, "unit": "Pa", "log": True},
        ],
        "conditions": [{"name": "small_disc", "loading_rate_m_s": 0.05}],
        "responses": ["tensile_strength_Pa", "stiffness_N_m", "apparent_young_modulus_Pa", "peak_force_N"],
        "plans": [{"name": "ff", "design": "full_factorial"}],
        "seed": 3,
        "executor": {"jobs": 2, "threads_per_job": 1, "timeout_s": 300, "retries": 0},
    }
    data.update(overrides)
    return data


@pytest.fixture
def fault_scenes(tmp_path, monkeypatch) -> Path:
    """A scenes folder holding the fault-injection scene and the real scene_kit."""
    folder = tmp_path / "scenes"
    folder.mkdir()
    shutil.copy(FAULTS / "faulty.py", folder)
    shutil.copy(FAULTS / "faulty.json", folder)
    shutil.copy(SCENES / "scene_kit.py", folder)
    monkeypatch.setenv("DEM_CAL_SCENES_DIR", str(folder))
    return folder


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items) -> None:
    """Two xdist groups: the real-YADE scene tests on one worker, one after the other (two YADE runs at a time
    at most, the machine's limit); the orchestration tests (the CLI, numerics, and the fault scene, which
    mostly waits and imports YADE only to inject a NaN) on the other.  Without a YADE test selected
    (-m "not yade") the orchestration tests spread over both workers.  Trylast: it sees the items left after
    -m and -k deselected theirs."""
    if not any(item.get_closest_marker("yade") for item in items):
        return
    for item in items:
        scene = item.get_closest_marker("yade") and "fault_scenes" not in item.fixturenames
        item.add_marker(pytest.mark.xdist_group("yade" if scene else "orchestration"))


def pytest_runtest_setup(item) -> None:
    """A `yade` test is skipped without Debian's yade.  The orchestration worker yields the cores to the
    YADE runs (nice 10, for it and what it starts): the YADE tests are the suite's critical path."""
    if item.get_closest_marker("yade") and not yade_available():
        pytest.skip("Debian's yade package is not installed")
    if os.environ.get("PYTEST_XDIST_WORKER") and not item.get_closest_marker("yade") and os.nice(0) < 10:
        os.nice(10 - os.nice(0))
