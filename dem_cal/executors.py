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
"""
from __future__ import annotations

import os
import shutil
import tempfile
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from pathlib import Path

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
                 use_resources: bool = False):
        self.client = client
        self.cluster = cluster
        self.threads = threads
        self.ship_results = ship_results
        self.resources = {"cores": threads} if use_resources else None
        self._tasks: dict[Future, object] = {}

    @property
    def dashboard(self) -> str | None:
        return getattr(self.client, "dashboard_link", None)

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


def _dask_executor(spec: dict) -> tuple[DaskExecutor, int]:
    from dask.distributed import Client, LocalCluster

    threads = spec["threads_per_job"]
    cluster = None
    if spec["kind"] == "dask" and spec.get("address"):
        client = Client(spec["address"], timeout=spec.get("connect_timeout_s", 30))
    elif spec["kind"] == "dask":
        cores = os.cpu_count() or 1
        workers = int(spec.get("workers") or max(1, cores // threads))
        per_worker = max(threads, cores // workers)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=max(1, per_worker // threads), processes=True,
                               resources={"cores": per_worker}, dashboard_address=spec.get("dashboard", ":0"))
        client = Client(cluster)
    else:
        cluster = jobqueue_cluster(spec)
        cluster.scale(jobs=int(spec.get("scale", 1)))
        client = Client(cluster)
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
    return DaskExecutor(client, cluster, threads, bool(spec.get("ship_results")), use_resources), max(1, jobs)


def jobqueue_cluster(spec: dict):
    """A dask-jobqueue SLURM or PBS cluster from the ``cluster`` settings (cores, memory, walltime, ...).

    ``setup`` is the shell command that makes YADE and dem-cal available on a node
    (for example ``module load yade`` or ``source ~/dem-cal/.venv/bin/activate``);
    it goes into the job script before the worker starts.  Each job runs one worker
    declaring its cores as a resource, so runs never oversubscribe a node.
    """
    from dask_jobqueue import PBSCluster, SLURMCluster

    cfg = dict(spec.get("cluster") or {})
    setup = cfg.pop("setup", None)
    if isinstance(setup, str):
        setup = [setup]
    cores = int(cfg.pop("cores", 1))
    threads = spec["threads_per_job"]
    kwargs = {"cores": cores, "processes": 1, "memory": cfg.pop("memory", "4GB"),
              "walltime": cfg.pop("walltime", "01:00:00"), "job_script_prologue": setup or [],
              "worker_extra_args": [f"--nthreads={max(1, cores // threads)}", f"--resources=cores={cores}"], **cfg}
    return (SLURMCluster if spec["kind"] == "slurm" else PBSCluster)(**kwargs)
