"""Benchmark: one Brazilian run's cost split, and a batch through dem-cal vs yade-batch.

Measured side by side in one process, on the same machine and the same runs:

1. the default-fidelity Brazilian run, first with an empty packing cache and
   then with the cached packing: wall time split into packing, stepping, I/O
   and process start-up;
2. a batch of N runs (a Plackett-Burman plan) through dem-cal's local pool:
   efficiency = (sum of single-run wall times / cores) / batch wall time;
3. the same N parameter sets through ``yade-batch`` with an equivalent
   parameter table (one ``run_dir`` column), and the ratio of the two batch
   wall times.

    .venv/bin/python bench/batch_efficiency.py [--fidelity default] [--jobs 2]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dem_cal import load_study, results_frame, run, try_scene  # noqa: E402
from dem_cal.batch import run_dir_of  # noqa: E402


def study_file(folder: Path, fidelity: str, jobs: int) -> Path:
    data = {
        "name": "bench", "scene": "brazilian", "fidelity": fidelity,
        "factors": [
            {"name": "bond_tensile_strength_Pa", "low": 1.5e7, "high": 3.0e7, "unit": "Pa"},
            {"name": "bond_shear_strength_Pa", "low": 3.0e7, "high": 6.0e7, "unit": "Pa"},
            {"name": "young_modulus_Pa", "low": 2.0e10, "high": 4.0e10, "unit": "Pa"},
            {"name": "stiffness_ratio", "low": 0.2, "high": 0.4, "unit": "-"},
            {"name": "friction_coefficient", "low": 0.42, "high": 0.68, "unit": "-"},
        ],
        "plans": [{"name": "pb", "design": "plackett_burman"}],
        "seed": 11,
        "executor": {"jobs": jobs, "threads_per_job": 1, "timeout_s": 1800, "retries": 0},
    }
    path = folder / "bench.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def single_run_split(fidelity: str, workdir: Path) -> None:
    print(f"== one Brazilian run ({fidelity} fidelity, 1 thread)")
    for label in ("packing built", "packing cached"):
        out = try_scene("brazilian", fidelity=fidelity, seed=11, workdir=workdir)
        if label == "packing built":
            shutil.rmtree(out["run_dir"])  # same run id again, from the cached packing
        d = out["diagnostics"]
        t = d["timings_s"]
        start = out["wall_time_s"] - d["wall_time_s"]
        print(f"  {label:15s}: {out['wall_time_s']:6.1f} s = packing {t.get('packing_s', 0):5.1f} + stepping "
              f"{t.get('stepping_s', 0):5.1f} + io {t.get('io_s', 0):.3f} + start-up/other {start:4.1f} s; "
              f"{out['responses']['particle_count']:.0f} particles, {d['steps']} steps, "
              f"{1e3 * t.get('stepping_s', 0) / max(d['steps'], 1):.2f} ms/step")


def yade_batch(study, frame, folder: Path, jobs: int) -> float:
    """The same runs through yade-batch: a table with one run_dir column; the scene reads it."""
    table = folder / "table.txt"
    dirs = []
    for rid in frame.run_id:
        src = run_dir_of(study, rid)
        dst = folder / "yb" / rid
        dst.mkdir(parents=True)
        shutil.copy(src / "params.json", dst / "params.json")
        dirs.append(dst)
    table.write_text("description run_dir\n" + "".join(f"r{i} '{d}'\n" for i, d in enumerate(dirs)))
    env = {**os.environ, "DEM_CAL_CACHE_DIR": str(study.study_dir / "cache"), "OMP_NUM_THREADS": str(jobs)}
    t0 = time.perf_counter()
    subprocess.run(["yade-batch", "-j", str(jobs), "--job-threads", "1", "--nice", "0",
                    "--log", "yb/@.log", str(table), str(study.scene.script)],
                   cwd=folder, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    ok = sum(json.loads((d / "result.json").read_text())["status"] == "ok" for d in dirs if (d / "result.json").exists())
    print(f"  yade-batch wrote {ok}/{len(dirs)} ok results")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder")
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="dem-cal-bench-"))
    os.environ["DEM_CAL_CACHE_DIR"] = str(folder / "cache")
    single_run_split(args.fidelity, folder / "single")

    study = load_study(study_file(folder, args.fidelity, args.jobs))
    (study.study_dir / "cache").mkdir(parents=True, exist_ok=True)
    shutil.copytree(folder / "single" / "cache", study.study_dir / "cache", dirs_exist_ok=True)
    result = run(study)
    frame = results_frame(study)
    singles = frame.wall_time_s.sum()
    cores = args.jobs
    eff = (singles / cores) / result.wall_time_s
    print(f"== batch of {len(frame)} runs on {cores} jobs ({result.ok} ok, {result.failed} failed)")
    print(f"  sum of single-run wall times {singles:.1f} s; batch wall time {result.wall_time_s:.1f} s")
    print(f"  batch efficiency (sum/cores)/batch = {eff:.3f}")

    yb = yade_batch(study, frame, folder, cores)
    print(f"== the same {len(frame)} runs through yade-batch: {yb:.1f} s")
    print(f"  ratio dem-cal / yade-batch wall time = {result.wall_time_s / yb:.3f}")
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
