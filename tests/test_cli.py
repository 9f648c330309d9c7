"""The CLI end to end on the fault-injection scene (fast; the physics is tested elsewhere)."""
import json
import re
import subprocess

import pandas as pd
import pytest

from conftest import DEM_CAL, cli_in_process, write_study


COMMANDS = ["plan", "run", "status", "export", "all", "scenes", "try", "schema", "check", "screen", "fit",
            "calibrate", "validate", "report"]


def cli(*args):
    """`dem-cal ARGS` in a new process (the environment, with the fault scenes' folder, is inherited)."""
    return subprocess.run([*DEM_CAL, *map(str, args)], capture_output=True, text=True)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command):
    out = cli_in_process(command, "--help")
    assert out.returncode == 0 and "Usage:" in out.stdout


def test_the_installed_command_lists_every_command():
    out = cli("--help")
    assert out.returncode == 0 and all(c in out.stdout for c in COMMANDS)


def test_try_prints_responses_as_json(fault_scenes, tmp_path):
    out = cli("try", "faulty", "--set", "x=3", "--json", "--workdir", tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["responses"] == {"y": 9.0}
    bad = cli("try", "faulty", "--set", "x=30")
    assert bad.returncode == 2 and "allowed range [-10, 10]" in bad.stderr


def test_all_then_status_and_export(fault_scenes, tmp_path):
    study = write_study(tmp_path, {
        "name": "cli", "scene": "faulty", "factors": [{"name": "x", "low": -2.0, "high": 2.0, "unit": "m"}],
        "conditions": [{"name": "ok"}, {"name": "broken", "mode": 6}],
        "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 3, "seed": 1}]})
    out = cli_in_process("all", study)
    assert out.returncode == 0, out.stderr
    assert "3 ok, 3 failed" in out.stdout and "no_breakage" in out.stderr
    # not a terminal (a pipe, nohup, CI): a line per finished run, the last one 6/6
    progress = [line for line in out.stderr.splitlines() if "runs finished" in line]
    assert len(progress) == 6 and progress[-1].strip().startswith("6/6 runs finished, 3 failed")
    assert all(re.search(r"about \d+ s left$", line) for line in progress)
    assert (tmp_path / "studies" / "cli" / "report" / "report.html").exists()
    frame = pd.read_csv(tmp_path / "studies" / "cli" / "results.csv")
    ok = frame[frame.condition == "ok"]
    assert (ok.y - ok.x ** 2).abs().max() < 1e-12
    assert set(frame[frame.condition == "broken"].failure_class) == {"no_breakage"}
    assert cli_in_process("export", study, "-o", tmp_path / "r.parquet").returncode == 0
    parquet = pd.read_parquet(tmp_path / "r.parquet")
    assert list(parquet.columns) == list(frame.columns) and len(parquet) == 6
    status = json.loads(cli_in_process("status", "--json", study).stdout)
    assert status["counts"] == {"pending": 0, "running": 0, "ok": 3, "failed": 3}
    assert {r["coded_x"] for r in status["runs"]} == set(frame.coded_x)


def test_all_reports_a_two_level_sweep_too_small_to_screen(fault_scenes, tmp_path):
    """Two levels of one factor, two seeds each: no error estimate for a screening, and no plan needs one."""
    study = write_study(tmp_path, {
        "name": "two", "scene": "faulty", "factors": [{"name": "x", "low": -2.0, "high": 2.0, "unit": "m"}],
        "replicates": 2, "plans": [{"name": "two", "design": "full_factorial", "levels": 2}]})
    out = cli_in_process("all", study)
    assert out.returncode == 0, out.stderr
    assert "leaves no error estimate" in out.stderr and "goes on without it" in out.stderr
    assert (tmp_path / "studies" / "two" / "report" / "report.html").exists()
    # a plan that takes its factors from the screening still stops there
    (tmp_path / "b").mkdir()
    needs = write_study(tmp_path / "b", {
        "name": "needs", "scene": "faulty", "factors": [{"name": "x", "low": -2.0, "high": 2.0, "unit": "m"}],
        "replicates": 2, "plans": [{"name": "two", "design": "full_factorial", "levels": 2},
                                   {"name": "rs", "design": "central_composite", "factors_from": "screen"}]})
    stopped = cli_in_process("all", needs)
    assert stopped.returncode != 0 and "leaves no error estimate" in stopped.stderr
    assert "goes on without it" not in stopped.stderr
    # a bad study file gets its key and reason from `all` too, not a traceback
    (tmp_path / "b" / "study.yaml").write_text((tmp_path / "b" / "study.yaml").read_text().replace(
        "central_composite", "ccd"))
    bad = cli_in_process("all", needs)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "'ccd'" in bad.stderr


def test_all_reports_when_a_condition_keeps_too_few_runs_for_a_surrogate(fault_scenes, tmp_path):
    """The high level fails in one condition: one finished run there, no surrogate, the report still comes."""
    study = write_study(tmp_path, {
        "name": "few", "scene": "faulty", "factors": [{"name": "x", "low": -2.0, "high": 2.0, "unit": "m"}],
        "conditions": [{"name": "ok"}, {"name": "half", "mode": 7}],
        "plans": [{"name": "two", "design": "full_factorial", "levels": 2}]})
    out = cli_in_process("all", study)
    assert out.returncode == 0, out.stderr
    assert "3 ok, 1 failed" in out.stdout and "no surrogate for y@ok" not in out.stderr
    assert "no surrogate for y@half: 1 finished run(s), a linear model needs 2" in out.stderr
    assert (tmp_path / "studies" / "few" / "report" / "report.html").exists()
