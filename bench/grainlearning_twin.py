"""GrainLearning 2.0.5 (iterative Bayesian filter, sequential Monte Carlo) on dem-cal's twin experiments, side
by side with dem-cal's own records of the same twins (bench/results/twin_experiment.json).

The problem is bench/twins.py's: the same hidden point, the same lab (the mean of its ``--lab-seeds``
packings), the same bounds (log factors sampled in log10) and a 5 % band on every target. GrainLearning
draws ``--samples`` points an iteration (a Halton sequence first, then its Gaussian-mixture proposal); its
callback runs each through dem-cal's runner (`dem-cal try brazilian --json`, two runs at a time, one packing
each, seeds 100 x design seed + run index). Recorded per twin: the runs to the first sample within 5 % of
every target, that sample checked on ``--replicates`` new packings as dem-cal verifies its pick (congruent
when their mean is within 5 %), the runs to GrainLearning's own stop (normalised sigma below its tolerance,
or ``--iterations`` iterations), and the ratio to dem-cal's runs on the same twin.

GrainLearning needs numpy < 2, which dem-cal's pins exclude, so it runs in a venv of its own and reaches
dem-cal through its command line only:

    python3 -m venv .venv-gl && .venv-gl/bin/pip install -r bench/requirements-grainlearning.txt
    .venv-gl/bin/python bench/grainlearning_twin.py [--case 2] [--design-seeds 1 2 3] [--fidelity default]

Results go to bench/results/grainlearning_twin.json; docs/benchmarks/grainlearning_twin.md is rendered from
it.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from twins import BOUNDS, CASES, TOLERANCE, hidden_point, lab_seeds  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "grainlearning_twin.json"
DEM_CAL_TWINS = ROOT / "bench" / "results" / "twin_experiment.json"
PAGE = ROOT / "docs" / "benchmarks" / "grainlearning_twin.md"
SCALE = {"tensile_strength_Pa": 1e6, "apparent_young_modulus_Pa": 1e9, "broken_bond_fraction": 1.0}


def run_scene(dem_cal: str, params: dict, fidelity: str, seed: int, folder: Path) -> dict:
    """One Brazilian run through dem-cal's command line; its responses, or the reason it failed."""
    folder.mkdir(parents=True, exist_ok=True)
    cmd = [dem_cal, "try", "brazilian", "--json", "--fidelity", fidelity, "--seed", str(seed),
           "--workdir", str(folder), "--timeout", "3600"]
    for name, value in params.items():
        cmd += ["--set", f"{name}={value!r}"]
    out = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    try:
        return json.loads(out.stdout)
    except json.JSONDecodeError:
        return {"status": "failed", "reason": out.stderr[-500:]}


def within(responses: dict, lab: dict) -> bool:
    return all(abs(responses[t] / lab[t] - 1) <= TOLERANCE for t in lab)


def twin(case: int, design_seed: int, fidelity: str, lab: dict, args, folder: Path) -> dict:
    """GrainLearning on one twin; every run it asks for is counted."""
    from grainlearning import BayesianCalibration
    from grainlearning.dynamic_systems import DynamicSystem

    factors, targets = CASES[case][0], CASES[case][1]
    logs = [BOUNDS[f][2] for f in factors]
    runs: list[dict] = []  # every YADE run, in the order asked

    def natural(x: np.ndarray) -> dict:
        return {f: float(10 ** v if log else v) for f, v, log in zip(factors, x, logs)}

    def callback(calibration) -> None:
        points = [natural(x) for x in calibration.system.param_data]
        first = len(runs)
        with ThreadPoolExecutor(2) as pool:
            outs = list(pool.map(lambda k: run_scene(args.dem_cal, points[k], fidelity, 100 * design_seed + first + k,
                                                     folder / str(first + k)), range(len(points))))
        sim = []
        for point, out in zip(points, outs):
            ok = out.get("status") == "ok"
            runs.append({"params": point, "ok": ok, "iteration": calibration.curr_iter,
                         "responses": {t: out["responses"][t] for t in targets} if ok else None})
            # a failed run reads as far off every target: GrainLearning has no notion of a missing sample
            sim.append([[out["responses"][t] / SCALE[t]] if ok else [1e3 * lab[t] / SCALE[t]] for t in targets])
        calibration.system.set_sim_data(sim)

    calibration = BayesianCalibration.from_dict({
        "num_iter": args.iterations, "callback": callback, "save_fig": -1,
        "system": {"system_type": DynamicSystem, "param_names": factors, "num_samples": args.samples,
                   "param_min": [np.log10(BOUNDS[f][0]) if log else BOUNDS[f][0] for f, log in zip(factors, logs)],
                   "param_max": [np.log10(BOUNDS[f][1]) if log else BOUNDS[f][1] for f, log in zip(factors, logs)],
                   "obs_data": [[lab[t] / SCALE[t]] for t in targets], "obs_names": targets},
        "inference": {"Bayes_filter": {"ess_target": 0.3},
                      "sampling": {"max_num_components": 2, "random_state": design_seed}},
    })
    t0 = time.perf_counter()
    crashed = None
    try:
        calibration.run()
    except Exception as exc:  # recorded, not hidden: one of the anchor's seeds crashed inside GrainLearning
        crashed = f"{type(exc).__name__}: {str(exc).splitlines()[0][:120]}"
    first = next((k for k, r in enumerate(runs) if r["ok"] and within(r["responses"], lab)), None)
    check = None
    if first is not None:
        seeds = [100 * design_seed + 90 + k for k in range(args.replicates)]
        outs = [run_scene(args.dem_cal, runs[first]["params"], fidelity, s, folder / f"check{s}") for s in seeds]
        means = {t: float(np.mean([o["responses"][t] for o in outs if o.get("status") == "ok"] or [np.nan]))
                 for t in targets}
        check = {"seeds": seeds, "mean": means, "congruent": within(means, lab)}
    hidden = hidden_point(case)
    return {"case": case, "design_seed": design_seed, "fidelity": fidelity, "samples_per_iteration": args.samples,
            "runs": len(runs), "failed_runs": sum(not r["ok"] for r in runs), "crashed": crashed,
            "iterations": max((r["iteration"] for r in runs), default=-1) + 1,
            "first_within": None if first is None else first + 1,
            "first_within_params": None if first is None else {
                f: {"value": v, "error": v / hidden[f] - 1} for f, v in runs[first]["params"].items()},
            "check": check, "lab": lab, "wall_s": time.perf_counter() - t0, "all_runs": runs}


def dem_cal_runs(case: int, seed: int, fidelity: str) -> int | None:
    if not DEM_CAL_TWINS.exists():
        return None
    for rec in json.loads(DEM_CAL_TWINS.read_text())["twins"]:
        if (rec["case"], rec["design_seed"], rec["fidelity"]) == (case, seed, fidelity):
            return rec["runs"]
    return None


def render(data: dict) -> None:
    """docs/benchmarks/grainlearning_twin.md from the benchmark's JSON."""
    lines = ["# GrainLearning on the twin experiments (`bench/grainlearning_twin.py`)", "",
             "Generated from `bench/results/grainlearning_twin.json` by the benchmark. The twins are those of "
             "[twin_experiment.md](twin_experiment.md) (same hidden point, lab and 5 % bands); GrainLearning 2.0.5 "
             "asks for its samples, dem-cal's runner runs them. *First within 5 %*: the runs until one sample "
             "lands within 5 % of every target on its own packing; *checked*: that sample's mean over new "
             "packings, as dem-cal verifies its pick; *dem-cal*: its runs to a verified congruent point on the "
             "same twin.", "",
             "| case | design seed | fidelity | date, commit | first within 5 % | checked | GrainLearning's stop | "
             "dem-cal | ratio (first within / dem-cal) |", "|---|---|---|---|---|---|---|---|---|"]
    for rec in sorted(data["twins"], key=lambda r: (r["fidelity"], r["case"], r["design_seed"])):
        ours = dem_cal_runs(rec["case"], rec["design_seed"], rec["fidelity"])
        check = rec["check"]
        checked = "-" if check is None else ("congruent" if check["congruent"] else "NOT congruent") + " (" + \
            ", ".join(f"{t} {v / SCALE[t]:.3g}" for t, v in check["mean"].items()) + ")"
        stop = f"{rec['runs']} runs, {rec['iterations']} iterations" + \
            (f", crashed: {rec['crashed']}" if rec["crashed"] else "")
        ratio = f"{rec['first_within'] / ours:.2f}" if ours and rec["first_within"] else "-"
        lines.append(f"| {rec['case']} | {rec['design_seed']} | {rec['fidelity']} | {rec['date']}, `{rec['commit']}` | "
                     f"{rec['first_within'] or 'never'} | {checked} | {stop} | {ours or '-'} | {ratio} |")
    PAGE.write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", type=int, default=2, choices=sorted(CASES))
    ap.add_argument("--design-seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--lab-seeds", type=int, default=3)
    ap.add_argument("--samples", type=int, default=8, help="samples GrainLearning draws an iteration")
    ap.add_argument("--iterations", type=int, default=6, help="GrainLearning's iteration limit")
    ap.add_argument("--replicates", type=int, default=2, help="new packings the first sample within 5 %% is checked on")
    ap.add_argument("--dem-cal", default=str(ROOT / ".venv" / "bin" / "dem-cal"), help="dem-cal's command")
    args = ap.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "unknown"
    data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {"twins": []}
    with tempfile.TemporaryDirectory(prefix="dem-cal-gl-lab-") as tmp:
        seeds = lab_seeds(args.lab_seeds)
        with ThreadPoolExecutor(2) as pool:
            outs = list(pool.map(lambda s: run_scene(args.dem_cal, hidden_point(args.case), args.fidelity, s,
                                                     Path(tmp) / str(s)), seeds))
    if any(o.get("status") != "ok" for o in outs):
        raise SystemExit(f"the hidden point failed in YADE: {[o.get('reason') for o in outs]}")
    lab = {t: float(np.mean([o["responses"][t] for o in outs])) for t in CASES[args.case][1]}
    for seed in args.design_seeds:
        with tempfile.TemporaryDirectory(prefix="dem-cal-gl-") as tmp:
            rec = twin(args.case, seed, args.fidelity, lab, args, Path(tmp))
        rec.update(date=datetime.date.today().isoformat(), commit=commit, machine=platform.node())
        print(json.dumps({k: rec[k] for k in ("case", "design_seed", "runs", "first_within", "check", "crashed")}))
        data["twins"] = [r for r in data["twins"] if (r["case"], r["design_seed"], r["fidelity"])
                         != (args.case, seed, args.fidelity)] + [rec]
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(data, indent=1) + "\n")
        render(data)


if __name__ == "__main__":
    main()
