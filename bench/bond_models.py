"""JCFpm against the moment bond, side by side at one fidelity level over the same seeds.

Run from the project root:  .venv/bin/python bench/bond_models.py [LEVEL] [seeds=1,2,3,4,5] [workdir=DIR]
                            [NAME=VALUE ...] [SCENE:NAME=VALUE ...]
(default: the default level, seeds 1-5; NAME=VALUE sets a parameter of both scenes' runs, brazilian:... or
single_particle:... of one scene's)

Runs the Brazilian disc and the single-particle compression with each bond model and every seed (real
YADE, two runs at a time, longest first) and writes bench/results/bond_models.json: per run the crack
checks of the disc (broken bonds within |x| < D/6 of the loaded diameter, where the first 10 % broke,
fragments), the rocks' fragments (major fragments of >= 10 % of the rock, largest fragment, share of
rocks split before 20 % of their bonds broke, t10 and the specific energy it was reached at), strengths
and the wall time; then docs/benchmarks/bond_models.md, rendered from that file (mean, standard
deviation and range over the seeds).  ``render`` alone rewrites the page from the JSON.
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

RESULTS = ROOT / "bench" / "results" / "bond_models.json"
PAGE = ROOT / "docs" / "benchmarks" / "bond_models.md"
MODELS = ("jcfpm", "moment")
RESPONSES = {
    "brazilian": ["tensile_strength_Pa", "stiffness_N_m", "broken_bond_fraction", "crack_band_share",
                  "first_breaks_band_share", "first_breaks_centre_distance_ratio", "major_fragments",
                  "largest_fragment_fraction", "particle_count"],
    "single_particle": ["median_break_force_N", "median_major_fragments", "median_largest_fragment_fraction",
                        "split_rock_fraction", "median_t10", "median_specific_energy_J_kg", "broken_bond_fraction",
                        "spheres_per_rock", "rocks_tested"],
}
SCENES = ("single_particle", "brazilian")  # the longer runs first


def main(level: str, seeds: list[int], common: dict, per: dict, workdir: str | None) -> None:
    variants = {f"{scene}/{model}/{seed}": (level, {**common, **per.get(scene, {}), "bond_model": model}, seed)
                for scene in SCENES for seed in seeds for model in MODELS}
    runs = {}
    for scene in SCENES:
        mine = {k: v for k, v in variants.items() if k.startswith(scene + "/")}
        out = run_side_by_side(scene, mine, workdir=Path(workdir) / scene if workdir else None)
        for name, o in out.items():
            _, model, seed = name.split("/")
            runs[name] = {"scene": scene, "model": model, "seed": int(seed), "status": o["status"],
                          "reason": (o.get("reason") or "")[-300:],
                          "responses": {r: o.get("responses", {}).get(r) for r in RESPONSES[scene]},
                          "wall_time_s": o.get("diagnostics", {}).get("wall_time_s"),
                          "sets": variants[name][1]}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    data = {"date": time.strftime("%Y-%m-%d"), "commit": commit, "level": level, "seeds": seeds, "runs": runs}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {RESULTS}")
    render(data)


def render(data: dict) -> None:
    """docs/benchmarks/bond_models.md from the benchmark's JSON."""
    lines = ["# Bond models side by side", "",
             f"Written by `bench/bond_models.py` on {data['date']} at commit `{data['commit']}`: level "
             f"`{data['level']}`, seeds {', '.join(map(str, data['seeds']))}, each bond model on the same seeds "
             "(the same packings and rocks). Mean ± standard deviation (coefficient of variation) [min, max] over "
             "the seeds that finished; "
             "wall time per run on the 2-core machine, two runs at a time.", ""]
    for scene in SCENES:
        runs = [r for r in data["runs"].values() if r["scene"] == scene]
        if not runs:
            continue
        lines += [f"## {scene}", "", "| response | " + " | ".join(MODELS) + " |", "|---|" + "---|" * len(MODELS)]
        for resp in RESPONSES[scene] + ["wall_time_s"]:
            cells = []
            for model in MODELS:
                vals = [r["wall_time_s"] if resp == "wall_time_s" else r["responses"].get(resp)
                        for r in runs if r["model"] == model and r["status"] == "ok"]
                vals = np.array([v for v in vals if v is not None], float)
                sd = vals.std(ddof=1) if len(vals) > 1 else float("nan")
                cv = 100.0 * sd / abs(vals.mean()) if len(vals) > 1 and vals.mean() else float("nan")
                cells.append("%.4g ± %.2g (cv %.0f %%) [%.4g, %.4g] (n=%d)"
                             % (vals.mean(), sd, cv, vals.min(), vals.max(), len(vals)) if len(vals) else "-")
            lines.append(f"| {resp} | " + " | ".join(cells) + " |")
        failed = [r for r in runs if r["status"] != "ok"]
        lines += [""] + [f"- {r['model']} seed {r['seed']} failed: {r['reason']}" for r in failed] + [""]
    write_page(PAGE, lines)


if __name__ == "__main__":
    words, common, per = command_line(sys.argv[1:], RESULTS, render)
    seeds = [int(float(s)) for s in str(common.pop("seeds", "1,2,3,4,5")).split(",")]
    workdir = common.pop("workdir", None)
    main(words[0] if words else "default", seeds, common, per, workdir)
