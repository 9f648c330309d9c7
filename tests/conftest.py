"""Shared fixtures: study files written into temporary folders, and a scenes folder with faults."""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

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
# package it is skipped (pytest_runtest_setup).  The fault-injection scene runs without YADE.  A test that
# runs one YADE process at a time says so (``one_yade_process``): it may run beside another such test.
requires_yade = pytest.mark.yade
one_yade_process = pytest.mark.yade(processes=1)


def write_study(folder: Path, data: dict, name: str = "study.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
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


CORES = 2  # what the suite may keep busy at once: the 2-core machine (two YADE processes at most)


def cores_needed(item) -> int:
    """Cores a test keeps busy: ``@pytest.mark.yade(processes=1)`` for one YADE process at a time, a bare
    ``yade`` mark for two (a batch of two jobs, two runs side by side, two threads), 1 for the rest."""
    marker = item.get_closest_marker("yade")
    return 1 if marker is None else min(CORES, int(marker.kwargs.get("processes", CORES)))


class CoreTokens:
    """Tokens for the machine's cores, shared by the xdist workers of one run through file locks.

    A test holds as many tokens as the processes it keeps busy, so the two workers run two one-process
    YADE tests side by side but a two-job batch alone, and the machine never runs more than two YADE
    processes.  Two tokens are taken in a fixed order (no deadlock); one is polled for."""

    def __init__(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        self.files = [open(folder / f"core{i}", "a") for i in range(CORES)]
        self.held: list = []

    def acquire(self, n: int) -> None:
        import fcntl
        import time

        if n >= CORES:
            for f in self.files:
                fcntl.flock(f, fcntl.LOCK_EX)
                self.held.append(f)
            return
        while len(self.held) < n:
            for f in self.files:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    continue
                self.held.append(f)
                if len(self.held) == n:
                    return
            time.sleep(0.05)

    def release(self) -> None:
        import fcntl

        while self.held:
            fcntl.flock(self.held.pop(), fcntl.LOCK_UN)


@functools.lru_cache(maxsize=1)
def core_tokens() -> CoreTokens:
    import tempfile

    return CoreTokens(Path(tempfile.gettempdir()) / f"dem-cal-tests-{os.environ['PYTEST_XDIST_TESTRUNUID']}")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Under xdist a test runs once it holds its cores (setup, call and teardown: a module's YADE fixture
    runs in its first test's setup)."""
    if not os.environ.get("PYTEST_XDIST_TESTRUNUID"):
        return (yield)
    tokens = core_tokens()
    tokens.acquire(cores_needed(item))
    try:
        return (yield)
    finally:
        tokens.release()


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items) -> None:
    """The YADE tests of a module go to one worker (its module-scoped YADE fixture runs once); the other
    tests spread over both workers.  Trylast: it sees the items left after -m and -k deselected theirs."""
    for item in items:
        if item.get_closest_marker("yade"):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def pytest_runtest_setup(item) -> None:
    """A `yade` test is skipped without Debian's yade."""
    if item.get_closest_marker("yade") and not yade_available():
        pytest.skip("Debian's yade package is not installed")
