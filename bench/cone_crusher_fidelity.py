"""Cone crusher: wall time per simulated second at each fidelity level, and what the cheaper levels cost in accuracy.

Run from the project root:
    .venv/bin/python bench/cone_crusher_fidelity.py [LEVEL ...] [NAME=VALUE ...] [LEVEL:NAME=VALUE ...]
(default: test default fine; NAME=VALUE sets a scene parameter for every level, LEVEL:NAME=VALUE for one,
e.g. max_time_s=0.35 steady_start_s=0.15 fine:max_time_s=0.12 fine:steady_start_s=0.06)

The levels run as real YADE runs of the `cone_crusher` scene, two side by side (one per core), same
seed.  Per level: spheres at most, rocks replaced, time step, steps, simulated time, the stepping's
wall time and that per simulated second; then the responses a study reads (capacity, product P50
and P80, power, broken bond fraction, the steady window's cycles) and their difference from the
finest of the levels that ran longest: the accuracy the cheaper level gives up.  The levels
differ in sector angle, rock and fraction-sphere size and modulus, so the difference is the
whole fidelity trade, one seed each: a difference within the scatter between seeds says nothing.
"""
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from side_by_side import run_side_by_side, split_args  # noqa: E402

ORDER = ("test", "default", "fine")  # coarse to fine
COMPARED = ("capacity_t_h", "product_p50_m", "product_p80_m", "power_W", "broken_bond_fraction")


def main(levels: list[str], common: dict, per: dict[str, dict]) -> None:
    results = run_side_by_side("cone_crusher", {lv: (lv, {**common, **per.get(lv, {})}) for lv in levels})
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("CPU time of the YADE runs (all levels together): %.1f s user + %.1f s system" % (cpu.ru_utime, cpu.ru_stime))
    print("%-8s %7s %8s %8s %9s %9s %7s %10s %11s %7s" % ("level", "status", "spheres", "replaced", "dt_s", "steps",
                                                         "t_sim", "stepping_s", "wall/s_sim", "cycles"))
    ok = {}
    for level, out in results.items():
        if out["status"] != "ok":
            print("%-8s failed: %s" % (level, out.get("reason")))
            continue
        ok[level] = out
        d, r = out["diagnostics"], out["responses"]
        per_s = d["timings_s"]["stepping_s"] / d["simulated_time_s"]
        print("%-8s %7s %8d %8d %9.2e %9d %7.3f %10.1f %11.1f %7d" % (
            level, out["status"], r["max_spheres"], r["replaced_rocks"], d["dt_s"], d["steps"], d["simulated_time_s"],
            d["timings_s"]["stepping_s"], per_s, r["steady_cycles"]))
    if not ok:
        return
    # the reference: the finest of the levels that ran longest (a level timed over a shorter run has
    # no steady responses to compare)
    longest = max(out["diagnostics"]["simulated_time_s"] for out in ok.values())
    same = [lv for lv, out in ok.items()  # the last sample overshoots max_time_s by up to one sample (2 ms)
            if out["diagnostics"]["simulated_time_s"] > longest - 5e-3]
    ref = max(same, key=ORDER.index)
    print("\nresponses over the steady window, and the difference from %s:" % ref)
    print("%-8s" % "level" + "".join("%22s" % q for q in COMPARED))
    for level in same:
        r, base = ok[level]["responses"], ok[ref]["responses"]
        cells = []
        for q in COMPARED:
            diff = r[q] / base[q] - 1 if base[q] else float("nan")
            cells.append("%22s" % ("%.4g (%+.0f %%)" % (r[q], 100 * diff)))
        print("%-8s" % level + "".join(cells))


if __name__ == "__main__":
    words, common, per = split_args(sys.argv[1:])
    levels = words or list(ORDER)
    unknown = [lv for lv in levels + list(per) if lv not in ORDER]
    if unknown:
        sys.exit("unknown level(s) %s: the cone crusher has %s" % (", ".join(unknown), ", ".join(ORDER)))
    main(levels, common, per)
