"""Dask executors: a real scheduler with two `dask worker` processes on localhost, real YADE runs."""
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from conftest import DEM_CAL, brazilian_study, requires_yade, write_study

pytestmark = requires_yade


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster():
    """``dask scheduler`` and two ``dask worker`` (one thread, one core each, no nanny) on localhost."""
    from dask.distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    time.sleep(1.0)
    workers = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--resources", "cores=1"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(2)]
    procs += workers
    with Client(address, timeout=30) as client:
        client.wait_for_workers(2, timeout=60)
    yield address, workers
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait()


def _status(path):
    out = subprocess.run([*DEM_CAL, "status", "--json", str(path)], capture_output=True, text=True)
    return json.loads(out.stdout)


def test_a_dask_batch_gives_the_responses_of_the_local_pool(tmp_path, dask_cluster):
    address, _ = dask_cluster
    one_factor = brazilian_study()["factors"][:1]  # two runs: one a worker
    path = write_study(tmp_path, brazilian_study(factors=one_factor))
    local = subprocess.run([*DEM_CAL, "run", str(path), "--study-dir", str(tmp_path / "local")],
                           capture_output=True, text=True, timeout=900)
    assert local.returncode == 0, local.stderr[-2000:]
    remote = subprocess.run([*DEM_CAL, "run", str(path), "--study-dir", str(tmp_path / "dask"),
                             "--executor", f"dask:{address}"], capture_output=True, text=True, timeout=900)
    assert remote.returncode == 0, remote.stderr[-2000:]
    assert "2 to run on 2 parallel jobs" in remote.stdout  # two workers with one core each
    from dem_cal import load_study
    from dem_cal.results import results_frame

    a = results_frame(load_study(path, tmp_path / "local")).set_index("run_id")
    b = results_frame(load_study(path, tmp_path / "dask")).set_index("run_id")
    assert len(a) == 2 and sorted(a.index) == sorted(b.index)
    for response in ("tensile_strength_Pa", "stiffness_N_m", "peak_force_N"):
        assert (a[response] == b.loc[a.index, response]).all()  # one thread: identical to the last digit


def test_losing_a_worker_mid_batch_loses_nothing_and_reruns_nothing_finished(tmp_path, fault_scenes, dask_cluster):
    address, workers = dask_cluster
    study = {"name": "lose_worker", "scene": "faulty", "fidelity": "test", "fixed": {"sleep_s": 2.0},
             "factors": [{"name": "x", "low": -2.0, "high": 2.0, "unit": "m"}],
             "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 8, "seed": 1}],
             "executor": {"kind": "dask", "address": address, "retries": 0, "timeout_s": 120}}
    path = write_study(tmp_path, study)
    runs = tmp_path / "studies" / "lose_worker" / "runs"
    batch = subprocess.Popen([*DEM_CAL, "run", str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(runs.glob("*/result.json"))) < 2:
        time.sleep(0.2)
    finished_before = {p.parent.name for p in runs.glob("*/result.json")}
    assert len(finished_before) >= 2
    os.kill(workers[0].pid, signal.SIGKILL)  # a node dies, with whatever it was running
    out, err = batch.communicate(timeout=300)
    assert batch.returncode == 0, err[-2000:]
    status = _status(path)
    assert status["counts"].get("ok") == 8 and not status["counts"].get("failed")
    invocations = {d.name: len((d / "invocations.log").read_text().splitlines()) for d in runs.iterdir()}
    assert all(invocations[r] == 1 for r in finished_before)  # nothing that had finished ran again
    assert sum(invocations.values()) <= 8 + 1  # at most the run the dead worker held was started twice
    for d in runs.iterdir():
        assert json.loads((d / "result.json").read_text())["status"] == "ok"


def test_results_shipped_back_from_workers_without_a_shared_file_system(tmp_path, fault_scenes):
    study = {"name": "ship", "scene": "faulty", "fidelity": "test",
             "factors": [{"name": "x", "low": 1.0, "high": 3.0, "unit": "m"}],
             "plans": [{"name": "ff", "design": "full_factorial"}],
             "executor": {"kind": "dask", "workers": 2, "ship_results": True, "retries": 0}}
    path = write_study(tmp_path, study)
    out = subprocess.run([*DEM_CAL, "run", str(path)], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "DEM_CAL_SCENES_DIR": str(fault_scenes)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert "dashboard" not in out.stdout.lower()  # none unless asked
    runs = sorted((tmp_path / "studies" / "ship" / "runs").iterdir())
    assert len(runs) == 2
    for d in runs:
        result = json.loads((d / "result.json").read_text())
        x = json.loads((d / "params.json").read_text())["params"]["x"]
        assert result["responses"]["y"] == pytest.approx(x * x)
        assert (d / "yade.log").exists() and (d / "invocations.log").exists()


def test_slurm_job_script_rendered_from_a_study_file(tmp_path):
    from dem_cal import load_study
    from dem_cal.executors import jobqueue_cluster

    data = brazilian_study(executor={"kind": "slurm", "threads_per_job": 2, "scale": 3,
                                     "cluster": {"cores": 8, "memory": "16GB", "walltime": "04:00:00",
                                                 "queue": "compute", "account": "rockmech",
                                                 "setup": "source $HOME/dem-cal/.venv/bin/activate"}})
    study = load_study(write_study(tmp_path, data))
    cluster = jobqueue_cluster(study.executor)
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    assert script.startswith("#!/usr/bin/env bash")
    for line in ("#SBATCH -p compute", "#SBATCH -A rockmech", "#SBATCH --cpus-per-task=8", "#SBATCH -t 04:00:00",
                 "source $HOME/dem-cal/.venv/bin/activate", "--nthreads=4", "--resources=cores=8"):
        assert line in script, line


def test_user_config_supplies_the_cluster_resources(tmp_path, monkeypatch):
    from dem_cal import load_study

    config = tmp_path / "config.yaml"
    config.write_text("executor:\n  cluster: {cores: 16, memory: 64GB, setup: module load yade}\n")
    monkeypatch.setenv("DEM_CAL_CONFIG", str(config))
    data = brazilian_study(executor={"kind": "slurm", "cluster": {"walltime": "01:00:00"}})
    st = load_study(write_study(tmp_path, data))
    assert st.executor["cluster"] == {"cores": 16, "memory": "64GB", "setup": "module load yade",
                                      "walltime": "01:00:00"}


def test_a_bad_executor_override_is_a_clear_error(tmp_path):
    path = write_study(tmp_path, brazilian_study())
    out = subprocess.run([*DEM_CAL, "run", str(path), "--executor", "kubernetes"], capture_output=True, text=True)
    assert out.returncode == 2 and "--executor" in out.stderr and "dask:tcp://HOST:PORT" in out.stderr
    assert not (tmp_path / "studies").exists()


def test_ctrl_c_cancels_the_dask_batch_and_a_rerun_resumes(tmp_path, fault_scenes):
    study = {"name": "interrupt", "scene": "faulty", "fidelity": "test", "fixed": {"sleep_s": 3.0},
             "factors": [{"name": "x", "low": -2.0, "high": 2.0, "unit": "m"}],
             "plans": [{"name": "lhs", "design": "latin_hypercube", "n": 6, "seed": 2}],
             "executor": {"kind": "dask", "workers": 2, "retries": 0}}
    path = write_study(tmp_path, study)
    runs = tmp_path / "studies" / "interrupt" / "runs"
    env = {**os.environ, "DEM_CAL_SCENES_DIR": str(fault_scenes)}
    # SIGINT as a terminal's foreground process gets it: a shell's background job (as a CI may run the suite)
    # inherits SIGINT ignored, and Python keeps an inherited SIG_IGN
    batch = subprocess.Popen([*DEM_CAL, "run", str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=env, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and not list(runs.glob("*/result.json")):
        time.sleep(0.2)
    finished_before = {p.parent.name for p in runs.glob("*/result.json")}
    batch.send_signal(signal.SIGINT)
    _, err = batch.communicate(timeout=120)
    assert batch.returncode == 130, err[-2000:]
    assert "resumes" in err
    time.sleep(1.0)
    left = subprocess.run(["pgrep", "-f", str(fault_scenes / "faulty.py")], capture_output=True, text=True)
    assert left.stdout.strip() == "", "YADE processes survived the Ctrl-C"
    again = subprocess.run([*DEM_CAL, "run", str(path)], capture_output=True, text=True, timeout=300, env=env)
    assert again.returncode == 0, again.stderr[-2000:]
    assert _status(path)["counts"].get("ok") == 6
    invocations = {d.name: len((d / "invocations.log").read_text().splitlines()) for d in runs.iterdir()}
    assert all(invocations[r] == 1 for r in finished_before)
