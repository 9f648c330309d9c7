"""Cone crusher: the speed-up of position-triggered replacement over replacement at one time, on the same feed.

Run from the project root:  .venv/bin/python bench/cone_crusher_replacement.py [LEVEL] [NAME=VALUE ...]
(default level: test; NAME=VALUE sets a scene parameter for both runs, e.g. max_time_s=0.4; seed=N the seed)

Two real YADE runs of the `cone_crusher` scene side by side (one per core), same seed, so the same
first fill and feed: `replacement=at_time` (every host clump becomes a bonded meta-particle when the
mantle starts, and every rock fed later is made one) against `replacement=position` (a host becomes
one when its centre first drops below `damage_level_m`).  Prints per run the stepping wall and CPU
time, the steps, the most spheres in the scene and the product size (P50, P80, passing the CSS);
then the speed-up (stepping time at_time / position; over the whole run, and after the mantle starts,
where the modes differ: before it the first fill settles, and position-triggered replacement already
bonds the rocks below the damage level) and the product's difference, against the stated tolerance
(P50 and P80 within 15 %: at this fidelity a fragment is a handful of spheres).  The gain grows with the
cost of a meta-particle over its host clump: ``surface_protrusion=1`` makes meta-particles of their hosts'
size (2.5x the spheres of the levels' default 0, trimmed to the room round each host).  A deeper hopper
(``hopper_height_m=0.45``) keeps more rocks waiting as clumps; its first fill falls further, so give
it a later ``mantle_start_s`` (at_time replaces then: a rock made breakable in flight breaks on landing).
"""
import json
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from side_by_side import run_side_by_side, split_args  # noqa: E402

TOLERANCE = 0.15
SCENE = Path(__file__).resolve().parent.parent / "yade_scenes" / "cone_crusher.json"


def main(level: str, sets: dict, seed: int = 3) -> None:
    start = sets.get("mantle_start_s", json.loads(SCENE.read_text())["parameters"]["mantle_start_s"]["default"])
    at_time = {"replace_time_s": float(start), **sets, "replacement": "at_time"}
    results = run_side_by_side("cone_crusher", {"at_time": (level, at_time),
                                                "position": (level, {**sets, "replacement": "position"})}, seed=seed)
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("level %s; CPU time of both YADE runs together: %.1f s user + %.1f s system"
          % (level, cpu.ru_utime, cpu.ru_stime))
    print("%-9s %8s %10s %11s %9s %8s %10s %10s %9s %9s" % ("mode", "status", "stepping_s", "after_start", "steps",
                                                              "spheres", "replaced", "P50_mm", "P80_mm", "pass_CSS"))
    for mode, out in results.items():
        if out["status"] != "ok":
            print("%-9s failed: %s" % (mode, out.get("reason")))
            return
        d, r = out["diagnostics"], out["responses"]
        print("%-9s %8s %10.1f %11.1f %9d %8d %10d %10.2f %9.2f %9.3f" % (
            mode, out["status"], d["timings_s"]["stepping_s"], d["stepping_after_mantle_start_s"], d["steps"],
            r["max_spheres"], r["replaced_rocks"],
            r["product_p50_m"] * 1e3, r["product_p80_m"] * 1e3, r["product_passing_css"]))
    a, b = results["at_time"], results["position"]
    speedup = a["diagnostics"]["timings_s"]["stepping_s"] / b["diagnostics"]["timings_s"]["stepping_s"]
    moving = a["diagnostics"]["stepping_after_mantle_start_s"] / b["diagnostics"]["stepping_after_mantle_start_s"]
    diffs = {q: b["responses"][q] / a["responses"][q] - 1 for q in ("product_p50_m", "product_p80_m")}
    same = all(abs(v) <= TOLERANCE for v in diffs.values())
    print("speed-up of position-triggered replacement (stepping time at_time / position): %.2fx (goal 3x); "
          "after the mantle starts (at_time replaces then): %.2fx" % (speedup, moving))
    print("product, position vs at_time: P50 %+.1f %%, P80 %+.1f %% -> %s the %.0f %% tolerance"
          % (diffs["product_p50_m"] * 100, diffs["product_p80_m"] * 100, "within" if same else "outside",
             TOLERANCE * 100))


if __name__ == "__main__":
    words, sets, _ = split_args(sys.argv[1:])
    main(words[0] if words else "test", sets, int(sets.pop("seed", 3)))  # seed=N: the feed's seed (default 3)
