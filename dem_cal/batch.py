"""Stage ``run``: execute every missing run of a study and record it in the store.

Resumable by construction: a run whose store row says ``ok`` is skipped; one
whose run directory already holds an ``ok`` result.json (the coordinator was
killed after YADE finished) is ingested, not re-run; rows left ``running`` by
a killed coordinator go back to ``pending``.  A study-level file lock keeps a
second ``dem-cal run`` on the same study from running anything twice.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import time
from concurrent.futures import FIRST_COMPLETED, Future
from concurrent.futures import wait as wait_any
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from dem_cal.errors import StudyBusy
from dem_cal.executors import make_executor
from dem_cal.planning import plan
from dem_cal.runner import RETRYABLE, check_yade, execute_run, io_failure, kill_all, read_finished, write_params
from dem_cal.study import Study

Event = Callable[[str, dict], None]


@dataclass
class BatchResult:
    total: int
    skipped: int
    ingested: int
    ok: int = 0
    failed: int = 0
    retried: int = 0
    wall_time_s: float = 0.0
    jobs: int = 1
    failures: list[dict] = field(default_factory=list)


class StudyLock:
    """An exclusive ``flock`` on ``<study_dir>/run.lock``, freed by the kernel if we die."""

    def __init__(self, study_dir: Path, wait: bool = False):
        self.path = study_dir / "run.lock"
        self.wait = wait
        self.fd: int | None = None

    def __enter__(self) -> "StudyLock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | (0 if self.wait else fcntl.LOCK_NB))
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN):
                raise
            holder = os.pread(self.fd, 64, 0).decode(errors="replace").strip() or "?"
            os.close(self.fd)
            raise StudyBusy(f"another `dem-cal run` (pid {holder}) is running this study in {self.path.parent}. "
                            f"Wait for it, or pass --wait to queue behind it.") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)
        return self

    def __exit__(self, *exc) -> None:
        os.close(self.fd)


def run_dir_of(study: Study, run_id: str) -> Path:
    return study.study_dir / "runs" / run_id


def run(study: Study, plans: Iterable[str] | None = None, retry_failed: bool = False, wait: bool = False,
        on_event: Event | None = None, vtk_every_steps: int = 0) -> BatchResult:
    """Run what the study's plans still miss; return counts.  Events: start, done, retry.
    ``vtk_every_steps`` > 0: the runs write VTK frames (``runner.write_params``)."""
    emit = on_event or (lambda kind, data: None)
    t0 = time.perf_counter()
    plan(study)
    check_yade()
    with StudyLock(study.study_dir, wait=wait), study.store() as store:
        store.reset_stale()
        wanted = store.runs_of(plans)
        todo, ingested, skipped = [], 0, 0
        for row in wanted:
            if row["status"] == "ok" or (row["status"] == "failed" and not retry_failed):
                skipped += 1
                continue
            finished = read_finished(run_dir_of(study, row["run_id"]))
            if finished is not None and _params_match(run_dir_of(study, row["run_id"]), row):
                store.record(row["run_id"], finished)
                ingested += 1
                continue
            todo.append(row)
        ex = study.executor
        # a cluster is started only when there is work for it
        executor, jobs = make_executor(ex) if todo else (None, 0)
        result = BatchResult(total=len(wanted), skipped=skipped, ingested=ingested, jobs=jobs)
        emit("start", {"todo": len(todo), "total": len(wanted), "jobs": jobs, "skipped": skipped,
                       "ingested": ingested, "dashboard": getattr(executor, "dashboard", None)})
        cache = study.study_dir / "cache"
        scripts = {s.name: str(s.script) for s in study.scenes}
        pending: dict[Future, dict] = {}

        def submit(row: dict) -> None:
            rd = run_dir_of(study, row["run_id"])
            try:
                write_params(rd, row, vtk_every_steps)
            except OSError as exc:  # a full disk fails this run, not the batch
                failed: Future = Future()
                failed.set_result(io_failure(f"cannot write {rd / 'params.json'}: {exc}"))
                pending[failed] = row
                return
            store.mark_running(row["run_id"])
            future = executor.submit(execute_run, str(rd), scripts[row["scene"]], ex["threads_per_job"],
                                     ex["timeout_s"], str(cache))
            pending[future] = row

        try:
            queue = list(todo)
            attempts = {r["run_id"]: 0 for r in todo}
            while queue or pending:
                while queue and len(pending) < jobs:
                    submit(queue.pop(0))
                done, _ = wait_any(list(pending), return_when=FIRST_COMPLETED)
                for future in done:
                    row = pending.pop(future)
                    outcome = future.result()
                    rid = row["run_id"]
                    attempts[rid] += 1
                    if outcome["status"] != "ok" and outcome["failure_class"] in RETRYABLE \
                            and attempts[rid] <= ex["retries"]:
                        result.retried += 1
                        emit("retry", {"run_id": rid, **outcome})
                        queue.insert(0, row)
                        continue
                    store.record(rid, outcome)
                    if outcome["status"] == "ok":
                        result.ok += 1
                    else:
                        result.failed += 1
                        result.failures.append({"run_id": rid, "failure_class": outcome["failure_class"],
                                                "reason": outcome["reason"]})
                    emit("done", {"run_id": rid, **outcome})
        except BaseException:
            for future in pending:
                future.cancel()
            kill_all()
            raise
        finally:
            if executor is not None:
                executor.shutdown(wait=True, cancel_futures=True)
        result.wall_time_s = time.perf_counter() - t0
        return result


def _params_match(run_dir: Path, row: dict) -> bool:
    try:
        spec = json.loads((run_dir / "params.json").read_text())
    except (OSError, ValueError):
        return False
    return spec.get("run_id") == row["run_id"]
