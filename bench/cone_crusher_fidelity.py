"""Cone crusher: wall time per simulated second at each fidelity level, and what the cheaper levels cost in accuracy.

Run from the project root:
    .venv/bin/python bench/cone_crusher_fidelity.py [LEVEL|LABEL/LEVEL ...] [NAME=VALUE ...] [LABEL:NAME=VALUE ...]
(default: test default fine; NAME=VALUE sets a scene parameter for every run, LABEL:NAME=VALUE for one (a
level's name is its label), e.g. max_time_s=0.35 steady_start_s=0.15 fine:max_time_s=0.12
fine:steady_start_s=0.06; LABEL/LEVEL runs a level again under another label, so that one parameter's cost
is read at one level: test wide/test wide:sector_angle_rad=1.047 ref=wide; LABEL:seed=N gives a run its own
seed (default 1); ref=LABEL picks the run the others are compared with, ref=LABEL,LABEL one per seed: each run is
compared with the one of its own seed; workdir=DIR keeps the runs in DIR and reads back those finished there)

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
COMPARED = ("throughput_t_h", "product_p50_m", "product_p80_m", "power_W", "broken_bond_fraction",
            "bond_breakage_rate_1_s", "mass_in_chamber_kg", "pressure_frequency_Hz")


def main(runs: dict[str, str], common: dict, per: dict[str, dict], refs: tuple[str, ...] = (),
         workdir: str | None = None) -> None:
    """``runs``: {label: level}; ``per``: {label: its own parameters (and ``seed``)}."""
    own = {label: dict(per.get(label, {})) for label in runs}
    seeds = {label: int(own[label].pop("seed", 1)) for label in runs}
    results = run_side_by_side("cone_crusher", {
        label: (level, {**common, **own[label]}, seeds[label]) for label, level in runs.items()}, workdir=workdir)
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("CPU time of the YADE runs (all levels together): %.1f s user + %.1f s system" % (cpu.ru_utime, cpu.ru_stime))
    print("%-8s %-8s %7s %8s %8s %9s %9s %7s %10s %11s %7s" % (
        "run", "level", "status", "spheres", "replaced", "dt_s", "steps", "t_sim", "stepping_s", "wall/s_sim", "cycles"))
    ok = {}
    for label, out in results.items():
        if out["status"] != "ok":
            print("%-8s %-8s failed: %s" % (label, runs[label], out.get("reason")))
            continue
        ok[label] = out
        d, r = out["diagnostics"], out["responses"]
        per_s = d["timings_s"]["stepping_s"] / d["simulated_time_s"]
        print("%-8s %-8s %7s %8d %8d %9.2e %9d %7.3f %10.1f %11.1f %7d" % (
            label, runs[label], out["status"], r["max_spheres"], r["replaced_rocks"], d["dt_s"], d["steps"], d["simulated_time_s"],
            d["timings_s"]["stepping_s"], per_s, r["steady_cycles"]))
    if not ok:
        return
    # the reference: the finest of the levels that ran longest (a level timed over a shorter run has
    # no steady responses to compare)
    longest = max(out["diagnostics"]["simulated_time_s"] for out in ok.values())
    same = [lv for lv, out in ok.items()  # the last sample overshoots max_time_s by up to one sample (2 ms)
            if out["diagnostics"]["simulated_time_s"] > longest - 5e-3]
    refs = [label for label in refs if label in same] or [max(same, key=lambda label: ORDER.index(runs[label]))]
    ref_of = {label: next((x for x in refs if seeds[x] == seeds[label]), refs[0]) for label in same}
    print("\nresponses over the steady window, and the difference from %s:" % ", ".join(
        "%s (seed %d)" % (x, seeds[x]) for x in refs))
    print("%-8s %4s %-8s" % ("run", "seed", "against") + "".join("%24s" % q for q in COMPARED))
    for label in same:
        r, base = ok[label]["responses"], ok[ref_of[label]]["responses"]
        cells = []
        for q in COMPARED:
            diff = r[q] / base[q] - 1 if base[q] else float("nan")
            cells.append("%24s" % ("%.4g (%+.0f %%)" % (r[q], 100 * diff)))
        print("%-8s %4d %-8s" % (label, seeds[label], ref_of[label]) + "".join(cells))


if __name__ == "__main__":
    words, common, per = split_args(sys.argv[1:])
    refs = tuple(str(common.pop("ref", "")).split(",")) if "ref" in common else ()
    runs = dict(w.split("/", 1) if "/" in w else (w, w) for w in words or ORDER)
    unknown = [lv for lv in runs.values() if lv not in ORDER] + [label for label in per if label not in runs]
    if unknown:
        sys.exit("unknown level(s) or label(s) %s: the cone crusher has %s" % (", ".join(unknown), ", ".join(ORDER)))
    workdir = common.pop("workdir", None)
    main(runs, common, per, refs, None if workdir is None else str(workdir))
