"""Seed scatter of the specimen tests: how far apart packings of one specimen land, per resolution.

Run from the project root:  .venv/bin/python bench/seed_scatter.py [seeds=1,2,3,4,5] [jobs=2] [workdir=DIR]
                            [scenes=brazilian,ucs] [models=jcfpm,moment] [levels=test,default,fine]
                            [LABEL:NAME=VALUE ...]
(``LABEL:NAME=VALUE`` adds a row: the ``default`` level with NAME set, e.g. ``r0.8mm:sphere_radius_m=0.0008``)

One packing is one specimen.  For the Brazilian disc and the UCS cylinder, each bond model, every fidelity
level (and any added row) and every seed, this runs the scene at its default parameters (real YADE, ``jobs``
runs at a time) and writes bench/results/seed_scatter.json; then docs/benchmarks/seed_scatter.md: per row the
particle count, the mean and coefficient of variation over the seeds of the strength and stiffness
responses, and the wall time per run.  ``render`` alone rewrites the page from the JSON.
"""
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from side_by_side import command_line, run_side_by_side, write_page  # noqa: E402

from dem_cal.scenes import load_scene  # noqa: E402

RESULTS = ROOT / "bench" / "results" / "seed_scatter.json"
PAGE = ROOT / "docs" / "benchmarks" / "seed_scatter.md"
RESPONSES = {"brazilian": ["tensile_strength_Pa", "stiffness_N_m", "apparent_young_modulus_Pa"],
             "ucs": ["ucs_Pa", "specimen_young_modulus_Pa", "specimen_poisson_ratio"]}
CV_TARGET = 0.05  # the default level's CV(sigma_t) the calibration can live with (a tenth of a 10 % band's width)


def main(seeds: list[int], jobs: int, scenes: list[str], models: list[str], rows: dict[str, tuple[str, dict]],
         workdir: str | None) -> None:
    data = json.loads(RESULTS.read_text()) if RESULTS.exists() else {"runs": {}}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    for scene in scenes:
        variants = {f"{scene}/{model}/{label}/{seed}": (level, {**sets, "bond_model": model}, seed)
                    for label, (level, sets) in reversed(list(rows.items())) for model in models for seed in seeds}
        out = run_side_by_side(scene, variants, workdir=Path(workdir) / scene if workdir else None, jobs=jobs)
        for name, o in out.items():
            _, model, label, seed = name.split("/")
            resp = o.get("responses", {})
            data["runs"][name] = {"scene": scene, "model": model, "row": label, "level": rows[label][0],
                                  "sets": rows[label][1], "seed": int(seed), "status": o["status"],
                                  "reason": (o.get("reason") or "")[-300:],
                                  "responses": {r: resp.get(r) for r in RESPONSES[scene] + ["particle_count"]},
                                  "wall_time_s": o.get("bench_wall_s") if not o.get("reused") else
                                  o.get("ran_to", 0) - o.get("ran_from", 0), "commit": commit}
    data.update(date=time.strftime("%Y-%m-%d"), jobs=jobs)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {RESULTS}")
    render(data)


def spread(values: list) -> tuple[float, float, int]:
    """(mean, coefficient of variation, n) of the finite values."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)], float)
    if len(v) < 2:
        return (float(v.mean()) if len(v) else float("nan")), float("nan"), len(v)
    return float(v.mean()), float(v.std(ddof=1) / abs(v.mean())), len(v)


def strength_ratios(runs: list[dict]) -> dict[tuple[str, str], tuple[float, float, int, int]]:
    """Per (bond model, row) run on both specimens: mean UCS over mean Brazilian tensile strength, the
    ratio's coefficient of variation from the two means' standard errors, and the seeds of each."""
    out = {}
    for model, row in sorted({(r["model"], r["row"]) for r in runs}):
        ucs, cv_u, n_u = spread([r["responses"]["ucs_Pa"] for r in runs if r["status"] == "ok"
                                 and r["scene"] == "ucs" and (r["model"], r["row"]) == (model, row)])
        bts, cv_b, n_b = spread([r["responses"]["tensile_strength_Pa"] for r in runs if r["status"] == "ok"
                                 and r["scene"] == "brazilian" and (r["model"], r["row"]) == (model, row)])
        if n_u and n_b and row != "test":
            out[model, row] = ucs / bts, float(np.hypot(cv_u / np.sqrt(n_u), cv_b / np.sqrt(n_b))), n_u, n_b
    return out


def render(data: dict) -> None:
    """docs/benchmarks/seed_scatter.md from the benchmark's JSON."""
    runs = list(data["runs"].values())
    lines = ["# Seed scatter of the specimen tests", "",
             f"Written by `bench/seed_scatter.py` on {data['date']}. Each row runs the scene at its default "
             "parameters (bond strengths 20/40 MPa, E 30 GPa, interaction range 1.3) at a fidelity level, with the "
             "settings it lists, on every seed (a seed is another set of packings: other specimens), and gives "
             "the mean and the coefficient of variation (sample standard deviation over mean) of each response "
             "over the seeds that finished. A run's response is the mean over its `specimens`. Wall time per run "
             f"with two runs at a time on the 2-core machine, packing included (a study packs each seed once). "
             f"Target: CV(σt) <= {CV_TARGET:.0%} at the Brazilian `default` level. A CV from 5 seeds is itself "
             "uncertain by about ±35 % of its value.", ""]
    for scene in RESPONSES:
        mine = [r for r in runs if r["scene"] == scene]
        if not mine:
            continue
        head = " | ".join(f"{r} mean | {r} CV" for r in RESPONSES[scene])
        levels = load_scene(scene).fidelity
        lines += [f"## {scene}", "", "Levels: " + "; ".join(f"`{lv}`: {spec.get('doc', '')}" for lv, spec in
                                                            levels.items()) + ".", "", f"| bond model | row | settings | seeds | particles | {head} | wall s/run "
                  "| commit |", "|---|---|---|---|---|" + "---|---|" * len(RESPONSES[scene]) + "---|---|"]
        keys = sorted({(r["model"], r["row"]) for r in mine},
                      key=lambda k: (k[0], np.nanmean([r["responses"]["particle_count"] or np.nan for r in mine
                                                        if (r["model"], r["row"]) == k and r["status"] == "ok"])))
        for model, row in keys:
            ok = [r for r in mine if (r["model"], r["row"]) == (model, row) and r["status"] == "ok"]
            sel = [r for r in mine if (r["model"], r["row"]) == (model, row)]
            sets = ", ".join(f"{k}={v}" for k, v in sel[0]["sets"].items() if k != "bond_model") or "-"
            cells = []
            for resp in RESPONSES[scene]:
                m, cv, _ = spread([r["responses"][resp] for r in ok])
                cells.append(f"{m:.4g} | {cv:.1%}")
            n = f"{len(ok)}/{len(sel)}"
            parts, _, _ = spread([r["responses"]["particle_count"] for r in ok])
            wall, _, _ = spread([r["wall_time_s"] for r in ok])
            lines.append(f"| {model} | {sel[0]['level'] if row == sel[0]['level'] else row} | {sets} | {n} | "
                         f"{parts:.0f} | " + " | ".join(cells) + f" | {wall:.0f} | {sel[0]['commit']} |")
        failed = [r for r in mine if r["status"] != "ok"]
        if scene == "ucs":
            lines += ["", "UCS/BTS, the same micro-parameters on both specimens (mean UCS over mean σt; ± from "
                      "the standard errors of the two means; seeds of each): " + "; ".join(
                          f"{model} {row} {ratio:.2f} ± {ratio * cv:.2f} ({n_u}/{n_b})"
                          for (model, row), (ratio, cv, n_u, n_b) in strength_ratios(runs).items()) + "."]
        lines += [""] + [f"- {r['model']} {r['row']} seed {r['seed']} failed: {r['reason']}" for r in failed] + [""]
    write_page(PAGE, lines)


if __name__ == "__main__":
    words, common, per = command_line(sys.argv[1:], RESULTS, render)
    listed = {k: str(common.pop(k, d)).split(",") for k, d in
              (("seeds", "1,2,3,4,5"), ("scenes", "brazilian,ucs"), ("models", "jcfpm,moment"),
               ("levels", "test,default,fine"))}
    rows = {lv: (lv, {}) for lv in listed["levels"] if lv}
    rows.update({label: ("default", sets) for label, sets in per.items()})
    main([int(float(s)) for s in listed["seeds"]], int(common.pop("jobs", 2)), listed["scenes"], listed["models"],
         rows, common.pop("workdir", None))
