"""Cone crusher: the speed-up of position-triggered replacement over replacement at one time, on the same feed.

Run from the project root:  .venv/bin/python bench/cone_crusher_replacement.py [LEVEL] [NAME=VALUE ...]
(default level: test; NAME=VALUE sets a scene parameter for both runs, e.g. max_time_s=0.4; seeds=4,5,6 the
seeds, default 3: one pair of runs per seed, all on the two cores, the longest first; workdir=DIR keeps the
runs in DIR, and a run that already finished there is read back: a stopped benchmark resumes)

Two real YADE runs of the `cone_crusher` scene side by side (one per core), same seed, so the same
first fill and feed: `replacement=at_time` (every host clump becomes a bonded meta-particle when the
mantle starts, and every rock fed later is made one) against `replacement=position` (a host becomes
one when its centre first drops below `damage_level_m`).  Prints per run the stepping wall and CPU
time, the steps, the most spheres in the scene and the product size (P50, P80, passing the CSS);
then the speed-up (stepping time at_time / position; over the whole run, and after the mantle starts,
where the modes differ: before it the first fill settles, and position-triggered replacement already
bonds the rocks below the damage level) and the product's difference, against the stated tolerance
(P50 and P80 within 15 %: at this fidelity a fragment is a handful of spheres; and the passing curve within
0.10 of the product's mass at every sieve of a root-2 series from 2 to 32 mm).  With several seeds it
also pools each mode's discharged pieces of the steady windows into one product (a seed's ~70 pieces
scatter by more than 15 %) and bootstraps the pieces for a 90 % interval of the pooled difference (equality
within the tolerance is shown only when both intervals lie inside it), and prints how far one mode's seeds
scatter among themselves.  The gain grows with the
cost of a meta-particle over its host clump: ``surface_protrusion=1`` makes meta-particles of their hosts'
size (2.5x the spheres of the levels' default 0, trimmed to the room round each host).  A deeper hopper
(``hopper_height_m=0.45``) keeps more rocks waiting as clumps; its first fill falls further, so give
it a later ``mantle_start_s`` (at_time replaces then: a rock made breakable in flight breaks on landing).
"""
import json
import resource
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "yade_scenes"))
from crusher_chamber import mass_percentile  # noqa: E402
from dem_cal.scenes import load_scene  # noqa: E402
from side_by_side import overlap, run_side_by_side, split_args  # noqa: E402

TOLERANCE = 0.15
PASSING_TOLERANCE = 0.10  # on the passing curve: mass fraction passing each sieve, in fractions of the product
SIEVES_M = 0.002 * np.sqrt(2.0) ** np.arange(9)  # 2 to 32 mm, a root-2 series
MODES = ("at_time", "position")
QUANTILES = {"P50": 0.5, "P80": 0.8}
SCENE = Path(__file__).resolve().parent.parent / "yade_scenes" / "cone_crusher.json"


def steady_pieces(out: dict) -> pd.DataFrame:
    """The pieces a run discharged in its steady window (the window its own P50 and P80 are read from)."""
    series = pd.read_csv(Path(out["run_dir"]) / "series.csv")
    pieces = series[series.series == "product_pieces"]
    return pieces[pieces.time_s >= out["responses"]["steady_window_start_s"] - 1e-12]


def pooled_difference(a: pd.DataFrame, b: pd.DataFrame, q: float, rng: np.random.Generator,
                      draws: int = 2000) -> tuple[float, float, float]:
    """Pooled product size b over a minus one at mass fraction q, and its bootstrap 90 % interval (pieces drawn
    with replacement within each pool)."""
    def ratio(x, y):
        return mass_percentile(y.size_m, y.mass_kg, q) / mass_percentile(x.size_m, x.mass_kg, q) - 1

    boot = [ratio(a.iloc[rng.integers(0, len(a), len(a))], b.iloc[rng.integers(0, len(b), len(b))])
            for _ in range(draws)]
    return ratio(a, b), float(np.percentile(boot, 5)), float(np.percentile(boot, 95))


def passing(pieces: pd.DataFrame) -> np.ndarray:
    """Mass fraction of the pieces passing each of ``SIEVES_M``."""
    size, mass = pieces.size_m.to_numpy(), pieces.mass_kg.to_numpy()
    return np.array([mass[size <= sieve].sum() for sieve in SIEVES_M]) / mass.sum()


def passing_difference(a: pd.DataFrame, b: pd.DataFrame, rng: np.random.Generator,
                       draws: int = 2000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Passing curve of pool b minus that of pool a at each sieve, and its bootstrap 90 % interval per sieve.
    A curve is read where a percentile is not: the product's mass is bimodal (fragments of a few spheres,
    and rocks that passed whole or nearly), and its median can sit on the flat between them."""
    boot = np.array([passing(b.iloc[rng.integers(0, len(b), len(b))]) - passing(a.iloc[rng.integers(0, len(a), len(a))])
                     for _ in range(draws)])
    return passing(b) - passing(a), np.percentile(boot, 5, axis=0), np.percentile(boot, 95, axis=0)


def main(level: str, sets: dict, seeds: list[int], workdir: str | None = None) -> None:
    start = sets.get("mantle_start_s", json.loads(SCENE.read_text())["parameters"]["mantle_start_s"]["default"])
    params = {"at_time": {"replace_time_s": float(start), **sets, "replacement": "at_time"},
              "position": {**sets, "replacement": "position"}}
    variants = {f"{mode}_seed{s}": (level, params[mode], s) for mode in MODES for s in seeds}  # at_time first
    runs = run_side_by_side("cone_crusher", variants, workdir=workdir)
    results = {(mode, s): runs[f"{mode}_seed{s}"] for mode in MODES for s in seeds}
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("level %s, seeds %s; CPU time of the YADE runs made now, together: %.1f s user + %.1f s system"
          % (level, seeds, cpu.ru_utime, cpu.ru_stime))
    code = load_scene("cone_crusher", source="benchmark").code_hash()
    print("%-9s %4s %8s %10s %11s %9s %8s %10s %7s %8s %8s %9s  %s" % (
        "mode", "seed", "status", "stepping_s", "after_start", "steps", "spheres", "replaced", "pieces", "P50_mm",
        "P80_mm", "pass_CSS", "ran"))
    failed = [key for key, out in results.items() if out["status"] != "ok"]
    for (mode, s), out in results.items():
        if out["status"] != "ok":
            print("%-9s %4d failed: %s" % (mode, s, out.get("reason")))
            continue
        d, r = out["diagnostics"], out["responses"]
        print("%-9s %4d %8s %10.1f %11.1f %9d %8d %10d %7d %8.2f %8.2f %9.3f  %s" % (
            mode, s, out["status"], d["timings_s"]["stepping_s"], d["stepping_after_mantle_start_s"], d["steps"],
            r["max_spheres"], r["replaced_rocks"], len(steady_pieces(out)),
            r["product_p50_m"] * 1e3, r["product_p80_m"] * 1e3, r["product_passing_css"],
            "read back from %s%s" % (workdir, "" if out["scene_hash"] == code else
                                     ", code %s (this code %s)" % (out["scene_hash"][:12], code[:12]))
            if out["reused"] else "now"))
    if failed:
        return
    paired = []  # seeds whose two runs ran side by side, so that their times compare
    for s in seeds:
        a, b = results[("at_time", s)], results[("position", s)]
        together = overlap(a, b)
        if together >= 0.9:
            paired.append(s)
        diffs = {name: b["responses"]["product_%s_m" % name.lower()] / a["responses"]["product_%s_m" % name.lower()] - 1
                 for name in QUANTILES}
        print("seed %d: speed-up %.2fx (after the mantle starts %.2fx; %s); product, position vs at_time: "
              "P50 %+.1f %%, P80 %+.1f %%" % (
                  s, a["diagnostics"]["timings_s"]["stepping_s"] / b["diagnostics"]["timings_s"]["stepping_s"],
                  a["diagnostics"]["stepping_after_mantle_start_s"] / b["diagnostics"]["stepping_after_mantle_start_s"],
                  "side by side" if together >= 0.9 else "NOT side by side: together %.0f %% of the shorter run, "
                  "so the machine's speed may differ between them" % (together * 100),
                  diffs["P50"] * 100, diffs["P80"] * 100))

    def total(mode, key):
        return sum(results[(mode, s)]["diagnostics"][key] if key != "stepping_s"
                   else results[(mode, s)]["diagnostics"]["timings_s"][key] for s in paired)
    if paired:
        print("speed-up of position-triggered replacement (stepping time at_time / position, seeds %s run side by "
              "side): %.2fx (goal 3x); after the mantle starts (at_time replaces then): %.2fx"
              % (paired, total("at_time", "stepping_s") / total("position", "stepping_s"),
                 total("at_time", "stepping_after_mantle_start_s") / total("position", "stepping_after_mantle_start_s")))
    else:
        print("speed-up: no seed's two runs ran side by side")
    pools = {mode: pd.concat([steady_pieces(results[(mode, s)]) for s in seeds]) for mode in MODES}
    rng = np.random.default_rng(0)
    verdicts, shown = [], []
    for name, q in QUANTILES.items():
        sizes = {mode: [results[(mode, s)]["responses"]["product_%s_m" % name.lower()] for s in seeds] for mode in MODES}
        diff, lo, hi = pooled_difference(pools["at_time"], pools["position"], q, rng)
        verdicts.append(abs(diff) <= TOLERANCE)
        shown.append(-TOLERANCE <= lo and hi <= TOLERANCE)
        print("%s pooled over %d/%d pieces: at_time %.2f mm, position %.2f mm: %+.1f %% (90 %% bootstrap interval "
              "%+.1f to %+.1f %%); one seed's scatter (largest over smallest - 1): at_time %.0f %%, position %.0f %%"
              % (name, len(pools["at_time"]), len(pools["position"]),
                 mass_percentile(pools["at_time"].size_m, pools["at_time"].mass_kg, q) * 1e3,
                 mass_percentile(pools["position"].size_m, pools["position"].mass_kg, q) * 1e3,
                 diff * 100, lo * 100, hi * 100,
                 (max(sizes["at_time"]) / min(sizes["at_time"]) - 1) * 100,
                 (max(sizes["position"]) / min(sizes["position"]) - 1) * 100))
    print("pooled product -> %s the %.0f %% tolerance; equal within it %s (both 90 %% intervals inside +-%.0f %%)"
          % ("within" if all(verdicts) else "outside", TOLERANCE * 100, "shown" if all(shown) else "not shown",
             TOLERANCE * 100))
    diff, lo, hi = passing_difference(pools["at_time"], pools["position"], rng)
    pooled = {mode: passing(pools[mode]) for mode in MODES}
    curves = {mode: np.array([passing(steady_pieces(results[(mode, s)])) for s in seeds]) for mode in MODES}
    print("passing curves (mass fraction passing), pooled, and position minus at_time with its 90 %% interval; "
          "then how far one mode's seeds spread (largest - smallest):")
    print("%9s %8s %9s %8s %17s %14s %15s" % ("sieve_mm", "at_time", "position", "diff", "interval", "spread_at_time",
                                            "spread_position"))
    for i, sieve in enumerate(SIEVES_M):
        print("%9.1f %8.3f %9.3f %+8.3f %8.3f to %+.3f %14.3f %15.3f" % (
            sieve * 1e3, pooled["at_time"][i], pooled["position"][i], diff[i], lo[i], hi[i],
            np.ptp(curves["at_time"][:, i]), np.ptp(curves["position"][:, i])))
    print("passing curves -> largest difference %.3f: %s the %.2f tolerance; equal within it %s (every sieve's 90 %% "
          "interval inside +-%.2f); the seeds of one mode spread by up to %.3f (at_time) and %.3f (position)"
          % (np.abs(diff).max(), "within" if np.abs(diff).max() <= PASSING_TOLERANCE else "outside", PASSING_TOLERANCE,
             "shown" if (lo >= -PASSING_TOLERANCE).all() and (hi <= PASSING_TOLERANCE).all() else "not shown",
             PASSING_TOLERANCE, np.ptp(curves["at_time"], axis=0).max(), np.ptp(curves["position"], axis=0).max()))


if __name__ == "__main__":
    words, sets, _ = split_args(sys.argv[1:])
    seeds = str(sets.pop("seeds", sets.pop("seed", 3)))
    workdir = sets.pop("workdir", None)
    main(words[0] if words else "test", sets, [int(float(s)) for s in seeds.split(",")],
         None if workdir is None else str(workdir))
