"""No open doors: what dem-cal's Dask executors listen on, and who may connect (dem_cal/executors.py)."""
import os
import subprocess
import time
from pathlib import Path

import pytest

from conftest import DEM_CAL, brazilian_study, write_study

LOOPBACK = ("127.0.0.1", "::1", "[::1]")


def descendants(pid: int) -> set[int]:
    """The process and all its children, from /proc."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    family, grew = {pid}, True
    while grew:
        kids = {p for p, pp in parents.items() if pp in family} - family
        family |= kids
        grew = bool(kids)
    return family


def listeners(pids: set[int]) -> list[str]:
    """Local addresses (host:port) of the TCP sockets those processes listen on (``ss -ltnpH``)."""
    out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
    found = []
    for line in out.splitlines():
        cols = line.split()
        if any(f"pid={p}," in line for p in pids):
            found.append(cols[3])
    return found


def test_a_local_cluster_batch_listens_on_loopback_only(tmp_path, fault_scenes):
    study = {"name": "doors", "scene": "faulty", "fidelity": "test", "fixed": {"sleep_s": 2.0},
             "factors": [{"name": "x", "low": 1.0, "high": 3.0, "unit": "m"}],
             "plans": [{"name": "ff", "design": "full_factorial"}],
             "executor": {"kind": "dask", "workers": 2, "retries": 0}}
    path = write_study(tmp_path, study)
    proc = subprocess.Popen([*DEM_CAL, "run", str(path), "--dashboard"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    seen = set()
    while proc.poll() is None:
        seen.update(listeners(descendants(proc.pid)))
        time.sleep(0.3)
    out, err = proc.communicate()
    assert proc.returncode == 0, err[-2000:]
    assert len(seen) >= 3, seen  # the scheduler, its dashboard and the workers were seen listening...
    assert all(addr.rsplit(":", 1)[0] in LOOPBACK for addr in seen), seen  # ...on loopback alone
    assert "Dask dashboard: http://127.0.0.1:" in out


def test_without_the_flag_a_local_cluster_starts_no_dashboard(tmp_path, fault_scenes):
    study = {"name": "quiet", "scene": "faulty", "fidelity": "test",
             "factors": [{"name": "x", "low": 1.0, "high": 3.0, "unit": "m"}],
             "plans": [{"name": "ff", "design": "full_factorial"}],
             "executor": {"kind": "dask", "workers": 1, "retries": 0}}
    out = subprocess.run([*DEM_CAL, "run", str(write_study(tmp_path, study))], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "dashboard" not in out.stdout.lower()


def test_a_tls_scheduler_accepts_the_batch_and_refuses_a_client_without_the_certificate():
    from dask.distributed import Client
    from distributed.security import Security

    from dem_cal.executors import make_executor

    executor, _ = make_executor({"kind": "dask", "tls": True, "workers": 1, "threads_per_job": 1})
    try:
        address = executor.client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        assert executor.client.submit(sum, [1, 2]).result(timeout=60) == 3  # the batch's own client
        with pytest.raises((OSError, TimeoutError)):  # a certificate of another authority: the handshake fails
            Client(address, security=Security.temporary(), timeout=3)
        with pytest.raises((OSError, TimeoutError)):  # no TLS at all
            Client(address.replace("tls://", "tcp://"), timeout=3)
        with pytest.raises(TypeError, match="ssl_context"):  # no certificate: Dask will not even try
            Client(address, timeout=3)
    finally:
        executor.shutdown()


def test_the_slurm_job_script_carries_tls_and_names_files_not_certificates(tmp_path):
    from dem_cal import load_study
    from dem_cal.executors import jobqueue_cluster

    data = brazilian_study(executor={"kind": "slurm", "scale": 2,
                                     "cluster": {"cores": 4, "shared_temp_directory": str(tmp_path / "tls")}})
    cluster = jobqueue_cluster(load_study(write_study(tmp_path, data)).executor)
    try:
        script = cluster.job_script()
        assert cluster.scheduler_address.startswith("tls://")
    finally:
        cluster.close()
    for flag in ("--tls-ca-file", "--tls-cert", "--tls-key", "tls://"):
        assert flag in script, flag
    assert "BEGIN" not in script and "PRIVATE" not in script
    files = list((tmp_path / "tls").iterdir())
    assert files and all(f.stat().st_mode & 0o077 == 0 for f in files)  # readable by their owner only


def test_an_insecure_cluster_is_the_user_configs_choice(tmp_path, monkeypatch):
    from dem_cal import load_study
    from dem_cal.executors import jobqueue_cluster

    config = tmp_path / "config.yaml"
    config.write_text("executor:\n  insecure: true\n")
    monkeypatch.setenv("DEM_CAL_CONFIG", str(config))
    data = brazilian_study(executor={"kind": "slurm", "cluster": {"cores": 4}})
    cluster = jobqueue_cluster(load_study(write_study(tmp_path, data)).executor)
    try:
        assert "--tls" not in cluster.job_script()
    finally:
        cluster.close()


@pytest.mark.parametrize("address, words", [
    ("dask:tcp://10.1.2.3:8786", "plain tcp:// to 10.1.2.3"),
    ("dask:tls://10.1.2.3:8786", "needs ca_file, cert and key"),
])
def test_a_remote_scheduler_without_protection_is_refused_in_one_line(tmp_path, monkeypatch, address, words):
    monkeypatch.setenv("DEM_CAL_CONFIG", str(tmp_path / "none.yaml"))
    path = write_study(tmp_path, brazilian_study())
    out = subprocess.run([*DEM_CAL, "run", str(path), "--executor", address], capture_output=True, text=True,
                         env={**os.environ})
    assert out.returncode == 2, out.stderr
    assert words in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert not (tmp_path / "studies").exists()


def test_insecure_true_in_the_user_config_lets_a_plain_remote_address_through(tmp_path, monkeypatch):
    from dem_cal import load_study
    from dem_cal.executors import with_executor

    config = tmp_path / "config.yaml"
    config.write_text("executor:\n  insecure: true\n")
    monkeypatch.setenv("DEM_CAL_CONFIG", str(config))
    study = with_executor(load_study(write_study(tmp_path, brazilian_study())), "dask:tcp://10.1.2.3:8786")
    assert study.executor["address"] == "tcp://10.1.2.3:8786" and study.executor["insecure"] is True
