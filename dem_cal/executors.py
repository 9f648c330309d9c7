"""Executors: where runs execute, behind the ``concurrent.futures`` interface.

The batch coordinator only calls ``submit(execute_run, run_dir, script, threads,
timeout, cache)``, waits on the futures and alone writes the store.  Kinds:

- ``local``: a thread pool on this machine, each thread waiting on one YADE process;
- ``dask``: a Dask cluster, an existing scheduler (``address``) or a ``LocalCluster``
  started here (``workers``); each run is one task;
- ``slurm`` / ``pbs``: a Dask cluster of batch jobs through ``dask-jobqueue``, with the
  job resources from the study's ``executor.cluster`` or the user config file.

Run directories live on a file system the workers share with the coordinator (the
default: clusters have one, and results, series and logs are then where a local run
would put them, with no copying).  With ``ship_results: true`` a worker runs in its
own scratch folder and sends ``result.json``, ``series.csv`` and the logs back.

What listens where (a Dask client that reaches a scheduler runs any Python as its
owner, so no door is left open): a ``LocalCluster`` binds its scheduler and workers to
127.0.0.1, with no dashboard unless asked (``dashboard: true`` or ``--dashboard``: then
on 127.0.0.1 too), and with TLS when asked (``tls: true``); SLURM and PBS clusters
listen on the cluster network, always with TLS and mutual authentication (the user
config's ``certificates``, or a temporary CA made for the batch, its files for the
workers written with mode 0600 into ``shared_temp_directory``); a scheduler given by
address is reached over ``tls://`` with the user config's certificates, or over plain
``tcp://`` only on loopback or when the user config says ``insecure: true``.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from dem_cal.errors import StudyError

if TYPE_CHECKING:
    from dem_cal.study import Study

SHIPPED_FILES = ("result.json", "series.csv", "yade.log", "invocations.log")


def effective_jobs(jobs: int, threads_per_job: int, cores: int | None = None) -> int:
    """Parallel runs so that jobs x threads never exceeds the cores."""
    cores = cores or os.cpu_count() or 1
    return max(1, min(int(jobs), cores // max(1, int(threads_per_job))))


def local_pool(jobs: int) -> Executor:
    """A pool of threads, each waiting on one YADE process (the work is in the processes)."""
    return ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="dem-cal-run")


def run_or_reuse(run_dir: str, script: str, threads: int, timeout_s: float, cache_dir: str) -> dict:
    """A worker's task: the finished result if the run directory holds one, else a YADE run.

    A worker that dies after YADE wrote result.json but before the scheduler heard
    back gets its task resubmitted; reading the result instead of rerunning keeps
    a finished run from running twice.
    """
    from dem_cal.runner import execute_run, read_finished

    finished = read_finished(Path(run_dir))
    if finished is not None:
        return {**finished, "reused": True}
    return execute_run(run_dir, script, threads, timeout_s, cache_dir)


def run_shipped(params_json: str, script_name: str, threads: int, timeout_s: float) -> dict:
    """A worker's task without a shared file system: run in scratch, return the outcome and the files."""
    from dem_cal.runner import execute_run
    from dem_cal.scenes import scenes_dir

    scratch = Path(tempfile.mkdtemp(prefix="dem-cal-run-"))
    try:
        (scratch / "params.json").write_text(params_json)
        cache = Path(os.environ.get("DEM_CAL_CACHE_DIR") or Path(tempfile.gettempdir()) / "dem-cal-cache")
        outcome = execute_run(str(scratch), str(scenes_dir() / script_name), threads, timeout_s, str(cache))
        files = {n: (scratch / n).read_bytes() for n in SHIPPED_FILES if (scratch / n).exists()}
        return {**outcome, "files": files}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def kill_runs_here() -> int:
    """Kill the YADE processes of this process (run on every worker when a batch is cancelled)."""
    from dem_cal.runner import kill_all

    return kill_all()


class DaskExecutor(Executor):
    """A ``concurrent.futures`` executor over a Dask client, one task per run.

    A task that Dask itself gives up on (its workers died too often) comes back as a
    ``crash`` outcome, which the batch retries like any crash.  Each task asks for
    ``threads`` of the workers' ``cores`` resource when the workers declare one, so
    a worker never runs more YADE threads than it has cores.
    """

    def __init__(self, client, cluster=None, threads: int = 1, ship_results: bool = False,
                 use_resources: bool = False, dashboard: bool = False):
        self.client = client
        self.show_dashboard = dashboard
        self.cluster = cluster
        self.threads = threads
        self.ship_results = ship_results
        self.resources = {"cores": threads} if use_resources else None
        self._tasks: dict[Future, object] = {}

    @property
    def dashboard(self) -> str | None:
        """The dashboard's link when one was asked for (Dask gives a link whether or not one runs)."""
        return getattr(self.client, "dashboard_link", None) if self.show_dashboard else None

    def submit(self, fn, *args, **kwargs) -> Future:
        """Submit ``execute_run(run_dir, script, threads, timeout_s, cache)`` as its worker-side task."""
        from dem_cal.runner import execute_run

        if fn is not execute_run:
            raise TypeError("DaskExecutor runs only execute_run (as run_or_reuse or run_shipped on the worker)")
        run_dir, script, threads, timeout_s, cache = args
        if self.ship_results:
            params = (Path(run_dir) / "params.json").read_text()
            task = self.client.submit(run_shipped, params, Path(script).name, threads, timeout_s, pure=False,
                                      resources=self.resources)
        else:
            task = self.client.submit(run_or_reuse, run_dir, script, threads, timeout_s, cache, pure=False,
                                      resources=self.resources)
        future: Future = Future()
        future.set_running_or_notify_cancel()
        self._tasks[future] = task

        def settle(t) -> None:
            try:
                outcome = t.result()
            except BaseException as exc:  # noqa: BLE001 - a lost task is a crashed run, retried by the batch
                outcome = {"status": "failed", "failure_class": "crash", "reason": f"Dask task lost: {exc!r}",
                           "responses": {}, "diagnostics": {}, "wall_time_s": None, "log_tail": ""}
            if "files" in outcome:
                for name, data in outcome.pop("files").items():
                    (Path(run_dir) / name).write_bytes(data)
            self._tasks.pop(future, None)
            future.set_result(outcome)

        task.add_done_callback(settle)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if cancel_futures and self._tasks:
            self.client.cancel(list(self._tasks.values()), force=True)
            try:
                self.client.run(kill_runs_here)
            except Exception:  # noqa: BLE001 - workers already gone: nothing left to kill
                pass
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(spec: dict) -> tuple[Executor, int]:
    """The executor of a study's ``executor`` section, and how many runs it runs at once."""
    kind = spec["kind"]
    if kind == "local":
        jobs = effective_jobs(spec["jobs"], spec["threads_per_job"])
        return local_pool(jobs), jobs
    if kind in ("dask", "slurm", "pbs"):
        return _dask_executor(spec)
    raise ValueError(f"unknown executor kind {kind!r}")


LOOPBACK = "127.0.0.1"
TLS_FOLDER = "~/.cache/dem-cal/tls"  # where a temporary CA's files for the batch jobs go (on the shared home)


def security(spec: dict):
    """Dask TLS with mutual authentication: the user config's ``certificates``, else a temporary CA for this batch.

    ``certificates`` holds ``ca_file``, ``cert`` and ``key`` (PEM files): the one
    certificate and key serve the scheduler, the workers and this client.
    """
    from distributed.security import Security

    files = spec.get("certificates")
    if not files:
        return Security.temporary()
    cert, key = files["cert"], files["key"]
    return Security(tls_ca_file=files["ca_file"], tls_client_cert=cert, tls_client_key=key,
                    tls_scheduler_cert=cert, tls_scheduler_key=key, tls_worker_cert=cert, tls_worker_key=key,
                    require_encryption=True)


def _dask_executor(spec: dict) -> tuple[DaskExecutor, int]:
    from dask.distributed import Client, LocalCluster

    threads = spec["threads_per_job"]
    cluster = None
    if spec["kind"] == "dask" and spec.get("address"):
        tls = spec["address"].startswith("tls://")
        client = Client(spec["address"], timeout=spec.get("connect_timeout_s", 30),
                        security=security(spec) if tls else None)
    elif spec["kind"] == "dask":
        cores = os.cpu_count() or 1
        workers = int(spec.get("workers") or max(1, cores // threads))
        per_worker = max(threads, cores // workers)
        sec = security(spec) if spec.get("tls") else None
        cluster = LocalCluster(n_workers=workers, threads_per_worker=max(1, per_worker // threads), processes=True,
                               resources={"cores": per_worker}, host=LOOPBACK, security=sec,
                               protocol="tls://" if sec else None,
                               dashboard_address=f"{LOOPBACK}:0" if spec.get("dashboard") else None)
        client = Client(cluster, security=sec)
    else:
        cluster = jobqueue_cluster(spec)
        cluster.scale(jobs=int(spec.get("scale", 1)))
        client = Client(cluster, security=cluster.security)
    info = client.scheduler_info()
    workers = info.get("workers", {})
    use_resources = bool(workers) and all("cores" in (w.get("resources") or {}) for w in workers.values())
    if spec.get("jobs"):
        jobs = int(spec["jobs"])
    elif workers:
        if use_resources:
            jobs = sum(int(w["resources"]["cores"]) // threads for w in workers.values())
        else:
            jobs = sum(int(w.get("nthreads", 1)) for w in workers.values())
    else:  # batch-job workers not up yet: keep every requested job busy
        cluster_spec = spec.get("cluster") or {}
        jobs = int(spec.get("scale", 1)) * max(1, int(cluster_spec.get("cores", 1)) // threads)
    return (DaskExecutor(client, cluster, threads, bool(spec.get("ship_results")), use_resources,
                         bool(spec.get("dashboard"))), max(1, jobs))


def jobqueue_cluster(spec: dict):
    """A dask-jobqueue SLURM or PBS cluster from the ``cluster`` settings (cores, memory, walltime, ...).

    ``setup`` is the shell command that makes YADE and dem-cal available on a node
    (for example ``module load yade`` or ``source ~/dem-cal/.venv/bin/activate``);
    it goes into the job script before the worker starts.  Each job runs one worker
    declaring its cores as a resource, so runs never oversubscribe a node.  The
    scheduler listens on the cluster network with TLS (``security``) unless the
    user config says ``insecure: true``; the job script names certificate files,
    never their contents.  No dashboard unless asked, and then on loopback.
    """
    from dask_jobqueue import PBSCluster, SLURMCluster

    cfg = dict(spec.get("cluster") or {})
    if not spec.get("insecure"):
        cfg.setdefault("security", security(spec))
        folder = Path(os.path.expandvars(os.path.expanduser(cfg.pop("shared_temp_directory", TLS_FOLDER))))
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        cfg["shared_temp_directory"] = str(folder)
    scheduler = dict(cfg.pop("scheduler_options", None) or {})
    scheduler.setdefault("dashboard_address", f"{LOOPBACK}:0" if spec.get("dashboard") else None)
    scheduler.setdefault("dashboard", bool(spec.get("dashboard")))
    cfg["scheduler_options"] = scheduler
    setup = cfg.pop("setup", None)
    if isinstance(setup, str):
        setup = [setup]
    cores = int(cfg.pop("cores", 1))
    threads = spec["threads_per_job"]
    kwargs = {"cores": cores, "processes": 1, "memory": cfg.pop("memory", "4GB"),
              "walltime": cfg.pop("walltime", "01:00:00"), "job_script_prologue": setup or [],
              "worker_extra_args": [f"--nthreads={max(1, cores // threads)}", f"--resources=cores={cores}"], **cfg}
    return (SLURMCluster if spec["kind"] == "slurm" else PBSCluster)(**kwargs)


# The executor section of a study over the user config file (settings of this machine or cluster)

def user_config() -> Path:
    """``$DEM_CAL_CONFIG``, else ``~/.config/dem-cal/config.yaml``: a user's cluster settings for every study."""
    return Path(os.environ.get("DEM_CAL_CONFIG") or Path.home() / ".config" / "dem-cal" / "config.yaml")


def check_executor(executor: dict) -> dict:
    """The executor section over the user config file's ``executor`` defaults (the cluster's resources)."""
    user = {}
    config = user_config()
    if config.is_file():
        from dem_cal.study import read_yaml

        user = (read_yaml(config) or {}).get("executor") or {}
        if not isinstance(user, dict):
            raise StudyError(str(config), "executor", "must be a mapping of executor settings.")
    merged = {**user, **executor, "cluster": {**(user.get("cluster") or {}), **(executor.get("cluster") or {})}}
    cores = os.cpu_count() or 1
    threads = int(merged.get("threads_per_job", 1))
    kind = merged.get("kind", "local")
    jobs = merged.get("jobs", max(1, cores // threads) if kind == "local" else None)
    out = {**merged, "kind": kind, "jobs": int(jobs) if jobs else None, "threads_per_job": threads,
           "timeout_s": float(merged.get("timeout_s", 3600.0)), "retries": int(merged.get("retries", 1))}
    if kind == "slurm" or kind == "pbs":
        out["cluster"].setdefault("cores", threads)
    out["insecure"] = bool(user.get("insecure", False))  # only the user config may open a door
    _check_address(out, str(config))
    return out


def _check_address(executor: dict, config: str) -> None:
    """A scheduler address: tls:// needs the user config's certificates; plain tcp:// only on loopback."""
    address = executor.get("address")
    if executor["kind"] != "dask" or not address:
        return
    scheme, _, rest = address.rpartition("://")
    host = rest.rsplit(":", 1)[0].strip("[]") if ":" in rest else rest
    if scheme == "tls":
        files = executor.get("certificates") or {}
        if not all(files.get(k) for k in ("ca_file", "cert", "key")):
            raise StudyError(config, "executor.certificates", f"a tls:// scheduler ({address}) needs ca_file, cert "
                             "and key (PEM files) under executor.certificates in the user config.")
    elif scheme not in ("", "tcp"):
        raise StudyError("executor", "address", f"must be tls://HOST:PORT or tcp://HOST:PORT, got {address!r}.")
    elif host not in ("127.0.0.1", "localhost", "::1") and not executor["insecure"]:
        raise StudyError("executor", "address", f"plain tcp:// to {host} lets anyone who reaches it run code as "
                         "you: use tls:// with certificates in the user config, or set insecure: true under "
                         f"executor in {config} (a risk you take).")


def with_executor(study: "Study", override: str | None, dashboard: bool = False) -> "Study":
    """The study with ``--executor`` applied: ``local``, ``dask``, ``dask:ADDRESS``, ``slurm`` or ``pbs``."""
    if dashboard:
        study.executor["dashboard"] = True
    if not override:
        return study
    kind, _, address = override.partition(":")
    if kind not in ("local", "dask", "slurm", "pbs"):
        raise StudyError("--executor", override, "must be local, dask, dask:tls://HOST:PORT, dask:tcp://HOST:PORT, "
                                                 "slurm or pbs.")
    spec = {**study.raw.get("executor", {}), "kind": kind, "dashboard": study.executor.get("dashboard", False)}
    if address:
        spec["address"] = address
    elif kind == "dask":
        spec.pop("address", None)
    study.executor = check_executor(spec)
    return study
