"""Twin experiments on the Brazilian scene: how many YADE runs dem-cal needs to a verified congruent point
when the lab is YADE itself at hidden parameters, and whether it gets the parameters back.

Per case (2, 3 or 5 factors): YADE at the hidden point (inside the bounds) over ``--lab-seeds`` packings
gives the targets (their mean, Delta 5 %), once for all the case's design seeds; per design seed a study with the case's design, its
points spread over ``design_seeds`` packings, verification on ``--replicates`` seeds and sequential rounds
within the case's run goal goes through ``dem_cal.all_stages``.  Recorded per twin: the YADE runs to the
end (to the first verified congruent point, when there is one), the verdict, the recovered factors' errors,
and which factors the identifiability report says the targets pin.  The 2- and 3-factor cases' factors are
all pinned by their targets; the 5-factor case adds two (stiffness ratio, post-break friction) the targets
hardly depend on, which the report should name as free.

Results go to bench/results/twin_experiment.json (one record per case, seed and fidelity; a rerun
replaces its own records) and docs/benchmarks/twin_experiment.md is rendered from it.

    .venv/bin/python bench/twin_experiment.py [--cases 2 3 5] [--design-seeds 1 2 3] [--fidelity default] [--keep DIR]
        [--beyond-goal RUNS]
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import platform
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import yaml
from scipy import stats

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from dem_cal import all_stages, load_study, try_scene  # noqa: E402
from dem_cal.calibration import sequential_validate  # noqa: E402
from twins import BOUNDS, CASES, TOLERANCE, hidden_point, lab_seeds  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "twin_experiment.json"
PAGE = ROOT / "docs" / "benchmarks" / "twin_experiment.md"
def lab_values(hidden: dict, targets: list[str], fidelity: str, seeds: list[int], folder: Path) -> tuple[dict, float]:
    """The twin's lab: YADE at the hidden point over ``seeds`` packings, two runs at a time, and its wall
    time; kept in ``folder``/lab.json, read back when a kept folder already holds the same lab."""
    kept = folder / "lab.json"
    key = {"hidden": hidden, "targets": targets, "fidelity": fidelity, "seeds": seeds}
    if kept.exists() and json.loads(kept.read_text())["key"] == key:
        stored = json.loads(kept.read_text())
        return stored["lab"], stored["wall_s"]
    t0 = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        runs = list(pool.map(lambda seed: try_scene("brazilian", hidden, fidelity, seed, folder / str(seed), 3600),
                             seeds))
    bad = [r for r in runs if r["status"] != "ok"]
    if bad:
        raise SystemExit(f"the hidden point failed in YADE: {bad[0].get('reason')}")
    lab, wall = {t: [r["responses"][t] for r in runs] for t in targets}, time.perf_counter() - t0
    kept.write_text(json.dumps({"key": key, "lab": lab, "wall_s": wall}))
    return lab, wall


def twin(case: int, design_seed: int, fidelity: str, lab: dict, replicates: int, folder: Path,
         beyond_goal: int = 0) -> dict:
    """One twin against ``lab`` (the hidden point's runs, shared by the design seeds of a case); not
    congruent within its goal, ``beyond_goal`` more runs of sequential rounds, recorded apart."""
    factors, targets, plans, goal = CASES[case]
    hidden = hidden_point(case)
    t0 = time.perf_counter()
    initial = {2: 9, 3: 15}.get(case)  # the CCD's points; the 5-factor design depends on the screening
    data = {
        "name": f"twin{case}_seed{design_seed}", "scene": "brazilian", "fidelity": fidelity,
        "factors": [{"name": f, "low": BOUNDS[f][0], "high": BOUNDS[f][1], "unit": "Pa" if f.endswith("_Pa") else "-",
                     "log": BOUNDS[f][2]} for f in factors],
        "responses": targets, "plans": plans, "seed": 10 * design_seed, "design_seeds": replicates,
        "executor": {"jobs": 2, "threads_per_job": 1, "timeout_s": 3600, "retries": 0},
        "surrogate": {"kind": "polynomial", "terms": "quadratic" if case < 5 else "screening",
                      "selection": "backward", "q2_threshold": 0.3},
        "calibration": {"verify": ["max_probability"], "replicates": replicates,
                        "budget": max(0, goal - (initial or goal) - replicates)},
        "targets": [{"response": t, "value": float(np.mean(v)), "unit": "Pa" if t.endswith("_Pa") else "-",
                     "tolerance": TOLERANCE} for t, v in lab.items()],
    }
    if case == 5:
        data["screening"] = {"plan": "screen", "level": 0.95, "min_active": 2}
        data["calibration"]["budget"] = 2 * (2 + replicates)  # two sequential rounds after the screen and CCD
    path = folder / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    study = load_study(path)
    all_stages(study)
    rec = {"case": case, "design_seed": design_seed, "fidelity": fidelity, "goal_runs": goal,
           "lab_runs": len(next(iter(lab.values()))), "lab": {t: {"mean": float(np.mean(v)), "runs": v} for t, v in lab.items()},
           **verdict(study, hidden), "replicates": replicates, "wall_s": time.perf_counter() - t0}
    if beyond_goal and not rec["congruent"]:  # how many runs it takes when the goal's are not enough
        sequential_validate(study, study.calibration["budget"] + beyond_goal)
        rec["beyond_goal"] = {"extra_budget": beyond_goal, **verdict(study, hidden),
                              "wall_s": time.perf_counter() - t0}
    return rec


def verdict(study, hidden: dict) -> dict:
    """A twin study's verdict as its store holds it: runs, rounds, the verified checks of the robust pick, the
    surrogates' Q^2, the recovered factors and what the identifiability report pins."""
    with study.store() as store:
        val, cal, fitted = (store.analysis(stage) for stage in ("validate", "calibrate", "fit"))
        counts = store.counts(every_run=True)
    pick = val["points"]["max_probability"]
    ident = cal["identifiability"]
    return {"runs": int(counts.get("ok", 0) + counts.get("failed", 0)), "failed_runs": int(counts.get("failed", 0)),
            "runs_counted": "every run",
            "congruent": bool(pick["congruent"]), "rounds": len(val.get("rounds", [])),
            "verified": {k: {"y_sim_mean": c["y_sim_mean"], "y_ref": c["y_ref"], "eps": c["eps"],
                             "predicted": c["predicted"]} for k, c in pick["checks"].items()},
            "q2": {k: m["q2"] for k, m in fitted["models"].items()},  # the surrogates the pick rests on
            "recovered": {f: {"hidden": v, "recovered": pick["natural"][f], "error": pick["natural"][f] / v - 1}
                          for f, v in hidden.items()},
            "pinned": ident["pinned"], "free": ident["free"], "words": ident["words"]}


def hidden_point_chance(lab: dict, replicates: int) -> float:
    """The chance that the hidden point itself verifies congruent: per target, the mean of ``replicates`` new
    runs against the lab's mean, both drawn with the lab runs' scatter (normal), within Delta; targets
    independent.  The ceiling of the verdict, whatever the calibration does."""
    chance = 1.0
    for runs in lab.values():
        runs = np.asarray(runs, dtype=float)
        sd = runs.std(ddof=1) * np.sqrt(1 / replicates + 1 / len(runs))
        chance *= float(2 * stats.norm.cdf(TOLERANCE * abs(runs.mean()) / sd) - 1) if sd > 0 else 1.0
    return chance


def yade_runs(rec: dict) -> int:
    """Every YADE run of a twin's study.  Records without ``runs_counted`` counted the final plans' runs only,
    which miss the verification each sequential round replaced (``replicates`` runs a round)."""
    if rec.get("runs_counted") == "every run":
        return rec["runs"]
    return rec["runs"] + rec["rounds"] * rec.get("replicates", 2)


def render(data: dict) -> None:
    """docs/benchmarks/twin_experiment.md from the benchmark's JSON."""
    lines = ["# Twin experiments (`bench/twin_experiment.py`)", "",
             "Generated from `bench/results/twin_experiment.json` by the benchmark. The lab is YADE at hidden "
             "parameters (the mean of its lab runs, Δ 5 % on every target); runs count every YADE run of the "
             "study (design, screening, sequential rounds, verification), not the lab's. Records before 2026-12-25 "
             "counted the runs of the study's final plans, which miss each sequential round's replaced verification; "
             "its replicates are added back here (`yade_runs`).", ""]
    groups: dict = {}
    for rec in data["twins"]:
        groups.setdefault((rec["fidelity"], rec["case"], tuple(rec["lab"])), []).append(rec)
    lines += ["| fidelity | factors | targets (the lab's seed CV) | design seeds | runs (goal) | congruent "
              "| the hidden point's own chance | largest recovery error per factor |", "|---|---|---|---|---|---|---|---|"]
    for (fidelity, case, _), recs in sorted(groups.items()):  # the records before "replicates" was kept used 2
        targets = [f"{t} ({np.std(v['runs'], ddof=1) / abs(v['mean']):.1%})" for t, v in recs[0]["lab"].items()]
        runs = sorted(yade_runs(r) for r in recs)
        worst = ", ".join(f"{f} {max(abs(r['recovered'][f]['error']) for r in recs):.1%}" for f in recs[0]["recovered"])
        chance = f"{hidden_point_chance({t: v['runs'] for t, v in recs[0]['lab'].items()}, recs[0].get('replicates', 2)):.2f}"
        lines.append(f"| {fidelity} | {case} | {', '.join(targets)} | {len(recs)} | {runs[0]}-{runs[-1]}, median "
                     f"{float(np.median(runs)):g} ({recs[0]['goal_runs']}) | {sum(r['congruent'] for r in recs)} of "
                     f"{len(recs)} | {chance} | {worst} |")
    lines += ["", "*The hidden point's own chance*: the probability that a verification at the hidden parameters "
              "themselves lands within every Δ, from the lab runs' scatter (the mean of the verification's "
              "replicates against the lab's mean): the ceiling of the verdict whatever the calibration does."]
    lines.append("")
    for rec in sorted(data["twins"], key=lambda r: (r["fidelity"], r["case"], r["design_seed"])):
        errors = ", ".join(f"{f} {v['error']:+.1%}" for f, v in rec["recovered"].items())
        eps = ", ".join(f"{k} {v['eps']:.3f}" for k, v in rec["verified"].items())
        q2 = ", ".join(f"{k} {v:.2f}" for k, v in rec.get("q2", {}).items())
        predicted = ", ".join(f"{k} {v['predicted']:.4g}" for k, v in rec["verified"].items() if "predicted" in v)
        wall = (f"{rec['wall_s'] / 60:.1f} min of study (the case's lab runs, shared by its design seeds, "
                f"{rec['lab_wall_s'] / 60:.1f} min)" if "lab_wall_s" in rec
                else f"{rec['wall_s'] / 60:.1f} min with the lab runs")
        lines += [f"- **{rec['case']} factors, design seed {rec['design_seed']}** ({rec['fidelity']}, "
                  f"{rec['date']}, commit `{rec['commit']}`): {yade_runs(rec)} runs (goal {rec['goal_runs']}), "
                  f"{rec['rounds']} sequential round(s), {'congruent' if rec['congruent'] else 'NOT congruent'} "
                  f"(eps of the verified mean: {eps}); "
                  f"recovered {errors}; pinned: {', '.join(rec['pinned']) or 'none'}; "
                  + (f"surrogates' Q2: {q2}; " if q2 else "")
                  + (f"predicted at the pick: {predicted}; " if predicted else "") + wall]
        beyond = rec.get("beyond_goal")
        if beyond:
            lines[-1] += (f"; **beyond the goal** (a budget of {beyond['extra_budget']} more runs): {yade_runs(beyond)} runs, "
                          f"{beyond['rounds']} sequential round(s), "
                          f"{'congruent' if beyond['congruent'] else 'NOT congruent'} (eps of the verified mean: "
                          + ", ".join(f"{k} {v['eps']:.3f}" for k, v in beyond["verified"].items()) + "); recovered "
                          + ", ".join(f"{f} {v['error']:+.1%}" for f, v in beyond["recovered"].items())
                          + f"; pinned: {', '.join(beyond['pinned']) or 'none'}; {beyond['wall_s'] / 60:.1f} min in all")
    PAGE.write_text("\n".join(lines) + "\n")


@contextlib.contextmanager
def folder(keep: Path | None, name: str):
    """``keep``/``name`` (made, kept), or a temporary folder removed afterwards."""
    if keep is None:
        with tempfile.TemporaryDirectory(prefix=f"dem-cal-{name}-") as tmp:
            yield Path(tmp)
        return
    (keep / name).mkdir(parents=True, exist_ok=True)
    yield keep / name


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, nargs="+", default=[2, 3, 5], choices=sorted(CASES))
    ap.add_argument("--design-seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--lab-seeds", type=int, default=3, help="packings the hidden point's lab mean is taken over")
    ap.add_argument("--replicates", type=int, default=2, help="verification seeds (and design packings)")
    ap.add_argument("--keep", type=Path, help="keep the lab runs and the twins' study folders here (else temporary); "
                    "a rerun on a kept folder reuses its lab and its runs")
    ap.add_argument("--beyond-goal", type=int, default=0,
                    help="runs of sequential rounds beyond the goal for a twin not congruent within it (recorded apart)")
    args = ap.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip() or "unknown"  # a copy of the tree has no .git
    data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {"twins": []}
    for case in args.cases:
        with folder(args.keep, f"lab{case}") as tmp:  # its wall counted once per case: the design seeds share it
            lab, lab_wall = lab_values(hidden_point(case), CASES[case][1], args.fidelity, lab_seeds(args.lab_seeds), tmp)
        for seed in args.design_seeds:
            with folder(args.keep, f"twin{case}_seed{seed}") as tmp:
                rec = twin(case, seed, args.fidelity, lab, args.replicates, tmp, args.beyond_goal)
            rec.update(lab_wall_s=lab_wall, date=datetime.date.today().isoformat(), commit=commit, machine=platform.node())
            print(json.dumps({k: rec[k] for k in ("case", "design_seed", "runs", "congruent", "pinned")}))
            data["twins"] = [r for r in data["twins"] if (r["case"], r["design_seed"], r["fidelity"])
                             != (case, seed, args.fidelity)] + [rec]
            RESULTS.parent.mkdir(parents=True, exist_ok=True)
            RESULTS.write_text(json.dumps(data, indent=1) + "\n")
            render(data)


if __name__ == "__main__":
    main()
