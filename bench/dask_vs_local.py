"""The same batch on the local pool and on a two-worker localhost Dask cluster, side by side.

    .venv/bin/python bench/dask_vs_local.py [--runs 8] [--fidelity test]

Both batches run the same Brazilian runs (a Latin hypercube of the bond strength, one thread
per run, two at a time) into fresh study directories; the Dask one goes to a ``dask
scheduler`` with two ``dask worker`` processes started here (one thread and one core each).
Prints both wall times and the ratio local / Dask: the Dask executor's speed relative to the
local pool (goal >= 0.95).
"""
from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
DEM_CAL = [sys.executable, "-m", "dem_cal.cli"]


def study(runs: int, fidelity: str) -> dict:
    return {"name": "bench", "scene": "brazilian", "fidelity": fidelity,
            "factors": [{"name": "bond_tensile_strength_Pa", "low": 1.0e7, "high": 3.0e7, "unit": "Pa"}],
            "plans": [{"name": "lhs", "design": "latin_hypercube", "n": runs, "seed": 1}],
            "executor": {"kind": "local", "jobs": 2, "threads_per_job": 1, "retries": 0}}


def timed_run(path: Path, study_dir: Path, *extra: str) -> float:
    t0 = time.perf_counter()
    out = subprocess.run([*DEM_CAL, "run", str(path), "--study-dir", str(study_dir), *extra], capture_output=True,
                         text=True, cwd=ROOT)
    if out.returncode != 0:
        raise SystemExit(out.stderr[-2000:])
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--fidelity", default="test")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="dem-cal-bench-dask-"))
    path = work / "study.yaml"
    path.write_text(yaml.safe_dump(study(args.runs, args.fidelity)))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], stderr=subprocess.DEVNULL)]
    time.sleep(1)
    procs += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                "--no-dashboard", "--resources", "cores=1"], stderr=subprocess.DEVNULL)
              for _ in range(2)]
    try:
        from dask.distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        # each study directory builds its own packings: both batches do the same work
        local = timed_run(path, work / "local")
        dask = timed_run(path, work / "dask", "--executor", f"dask:{address}")
    finally:
        for p in procs:
            p.kill()
    print(f"{args.runs} Brazilian runs ({args.fidelity}), 2 at a time")
    print(f"local pool:            {local:7.1f} s")
    print(f"Dask, 2 local workers: {dask:7.1f} s")
    print(f"speed of Dask relative to the local pool (local / Dask): {local / dask:.3f}")


if __name__ == "__main__":
    main()
