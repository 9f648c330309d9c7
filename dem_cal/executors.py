"""Executors: where runs execute, behind the ``concurrent.futures`` interface.

The batch coordinator only calls ``submit(fn, *args)`` and waits on the
futures, so a Dask ``Client`` (which offers the same interface) can replace the
local pool without the coordinator knowing.
"""
from __future__ import annotations

import os
from concurrent.futures import Executor, ThreadPoolExecutor


def effective_jobs(jobs: int, threads_per_job: int, cores: int | None = None) -> int:
    """Parallel runs so that jobs x threads never exceeds the cores."""
    cores = cores or os.cpu_count() or 1
    return max(1, min(int(jobs), cores // max(1, int(threads_per_job))))


def local_pool(jobs: int) -> Executor:
    """A pool of threads, each waiting on one YADE process (the work is in the processes)."""
    return ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="dem-cal-run")


def make_executor(spec: dict) -> tuple[Executor, int]:
    """The executor of a study's ``executor`` section, and how many runs it runs at once."""
    if spec["kind"] != "local":
        raise ValueError(f"unknown executor kind {spec['kind']!r}")
    jobs = effective_jobs(spec["jobs"], spec["threads_per_job"])
    return local_pool(jobs), jobs
