"""One YADE run in its run directory, and its classification.

``execute_run`` is the function every executor calls (a local pool thread
now, a Dask worker later): it needs only the run directory, the scene script
and the numbers of threads and seconds it may use, and returns a plain dict.
It never passes parameter values through a shell: they reach YADE in
``params.json``.

YADE is started as Debian's ``/usr/bin/python3 <scene>.py <run_dir>`` with
YADE's module folder on ``sys.path`` (``scene_kit`` puts it there), not
through the ``yade`` launcher, which always opens a Python console on TCP
port 9000 and an XML-RPC server on 21000 on all interfaces (docs/yade_notes.md).
"""
from __future__ import annotations

import ctypes
import glob
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from dem_cal.errors import YadeNotFound

YADE_PYTHON = os.environ.get("DEM_CAL_YADE_PYTHON", "/usr/bin/python3")
RETRYABLE = {"crash", "timeout", "bad_result"}
LOG_TAIL_CHARS = 4000
_PR_SET_PDEATHSIG = 1
_LIVE: set[subprocess.Popen] = set()
_LIVE_LOCK = threading.Lock()


def kill_all() -> int:
    """Kill every YADE process group this process started and that still runs (for Ctrl-C)."""
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for proc in procs:
        _kill_tree(proc)
    return len(procs)


def check_yade(python: str = YADE_PYTHON) -> Path:
    """Return YADE's module folder, or raise YadeNotFound with the fix (instant: no YADE start-up)."""
    folders = sorted(glob.glob("/usr/lib/*/yade*/py/yade/__init__.py"))
    extra = os.environ.get("DEM_CAL_YADE_PY")
    if extra:
        folders.insert(0, os.path.join(extra, "yade", "__init__.py"))
    if not (os.path.exists(python) and os.access(python, os.X_OK)):
        raise YadeNotFound(f"YADE's Python {python!r} does not exist. Install Debian's package: apt-get install -y yade")
    if not any(os.path.exists(f) for f in folders):
        raise YadeNotFound("YADE's Python modules were not found (/usr/lib/*/yade*/py). Install Debian's package: "
                           "apt-get install -y yade (not 'pip install yade', an unrelated package).")
    return Path(next(f for f in folders if os.path.exists(f))).parent.parent


def _die_with(parent_pid: int):
    """A preexec_fn: in the child, get SIGKILL when the coordinator dies (kill -9 included).

    The coordinator may die between the fork and the prctl call; the signal is then never sent,
    so the child checks that its parent is still the coordinator and ends itself if not.
    """
    def arm() -> None:
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except OSError:
            pass
        if os.getppid() != parent_pid:
            os._exit(1)
    return arm


def _kill_tree(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _tail(path: Path) -> str:
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - LOG_TAIL_CHARS))
            return f.read().decode("utf-8", "replace")
    except OSError:
        return ""


def execute_run(run_dir: str | os.PathLike, scene_script: str | os.PathLike, threads: int = 1,
                timeout_s: float = 3600.0, cache_dir: str | os.PathLike | None = None,
                python: str = YADE_PYTHON) -> dict:
    """Run a scene once in ``run_dir`` (holding params.json) and classify the outcome.

    Returns ``{"status": "ok"|"failed", "failure_class", "reason", "responses",
    "diagnostics", "exit_code", "wall_time_s", "log_tail"}``.  Failure classes:
    ``timeout`` (the whole process group killed), ``crash`` (no result and a
    non-zero exit or a signal), ``bad_result`` (result.json unreadable), and
    the scene's own (``exploded``, ``no_breakage``, ``scene_error`` ...), and
    ``io_error`` when the run directory cannot be written (a full disk).
    """
    t0 = time.perf_counter()
    try:
        return _execute(Path(run_dir), scene_script, threads, timeout_s, cache_dir, python)
    except OSError as exc:
        return io_failure(f"the run directory {run_dir} cannot be written: {exc}", t0)


def io_failure(reason: str, t0: float | None = None) -> dict:
    """The outcome of a run whose files could not be written (not retried: a full disk stays full)."""
    return {"status": "failed", "failure_class": "io_error", "reason": reason, "responses": {}, "diagnostics": {},
            "exit_code": None, "wall_time_s": time.perf_counter() - t0 if t0 else 0.0, "log_tail": None}


def _execute(run_dir: Path, scene_script, threads: int, timeout_s: float, cache_dir, python: str) -> dict:
    result_path = run_dir / "result.json"
    log_path = run_dir / "yade.log"
    result_path.unlink(missing_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update({"OMP_NUM_THREADS": str(threads), "PYTHONUNBUFFERED": "1", "PYTHONDONTWRITEBYTECODE": "1"})
    if cache_dir:
        env["DEM_CAL_CACHE_DIR"] = str(cache_dir)
    t0 = time.perf_counter()
    with open(log_path, "ab") as log:
        log.write(f"--- dem-cal: {python} {scene_script} {run_dir} (threads={threads}) at {time.ctime()}\n".encode())
        log.flush()
        try:
            proc = subprocess.Popen([python, str(scene_script), str(run_dir)], cwd=run_dir, env=env,
                                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True, preexec_fn=_die_with(os.getpid()))
        except OSError as exc:
            return _outcome("failed", "crash", f"cannot start {python}: {exc}", t0, None, log_path)
        with _LIVE_LOCK:
            _LIVE.add(proc)
        try:
            code = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            _kill_tree(proc)
            return _outcome("failed", "timeout", f"no result after the timeout of {timeout_s:g} s; "
                            f"the process group was killed", t0, None, log_path)
        finally:
            if proc.poll() is None:  # interrupted (Ctrl-C): leave nothing running
                _kill_tree(proc)
            with _LIVE_LOCK:
                _LIVE.discard(proc)
        # children the scene may have left behind share its process group
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    if not result_path.exists():
        how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        return _outcome("failed", "crash", f"YADE ended ({how}) without writing result.json", t0, code, log_path)
    try:
        result = json.loads(result_path.read_text())
        status = result["status"]
    except (ValueError, KeyError, OSError) as exc:
        return _outcome("failed", "bad_result", f"result.json is unreadable: {exc}", t0, code, log_path)
    out = _outcome(status, result.get("failure_class"), result.get("reason"), t0, code, log_path)
    out["responses"] = result.get("responses") or {}
    out["diagnostics"] = result.get("diagnostics") or {}
    return out


def _outcome(status: str, failure_class: str | None, reason: str | None, t0: float, code: int | None,
             log_path: Path) -> dict:
    return {"status": status, "failure_class": failure_class, "reason": reason, "responses": {},
            "diagnostics": {}, "exit_code": code, "wall_time_s": time.perf_counter() - t0,
            "log_tail": _tail(log_path) if status != "ok" else None}


def write_params(run_dir: str | os.PathLike, run: dict, vtk_every_steps: int = 0) -> Path:
    """Write ``params.json`` (atomically) for a run spec with run_id, scene, params, seed, fidelity.

    ``vtk_every_steps`` > 0 asks the scene for VTK frames (``output``: what the run writes, not what it
    computes, so not part of its id)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    spec = {k: run[k] for k in ("run_id", "scene", "scene_hash", "params", "seed", "fidelity")}
    if vtk_every_steps > 0:
        spec["output"] = {"vtk_every_steps": int(vtk_every_steps)}
    path = run_dir / "params.json"
    tmp = run_dir / f".params.json.{os.getpid()}"
    tmp.write_text(json.dumps(spec, indent=1, sort_keys=True))
    os.replace(tmp, path)
    return path


def read_finished(run_dir: Path) -> dict | None:
    """The outcome of a run whose result.json says ok (a finished run to ingest), else None."""
    try:
        result = json.loads((run_dir / "result.json").read_text())
    except (OSError, ValueError):
        return None
    if result.get("status") != "ok":
        return None
    diag = result.get("diagnostics") or {}
    return {"status": "ok", "failure_class": None, "reason": None, "responses": result.get("responses") or {},
            "diagnostics": diag, "exit_code": 0, "wall_time_s": diag.get("wall_time_s"), "log_tail": None}


if __name__ == "__main__":  # pragma: no cover - manual use: python -m dem_cal.runner RUN_DIR SCENE
    print(json.dumps(execute_run(sys.argv[1], sys.argv[2]), indent=1))
