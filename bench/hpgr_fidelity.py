"""HPGR: wall time per simulated second at each fidelity level, and how long a slice takes to a steady gap.

Run from the project root:  .venv/bin/python bench/hpgr_fidelity.py [LEVEL ...] [NAME=VALUE ...]
(default: test default; NAME=VALUE sets a scene parameter for every level, e.g. max_time_s=0.3)

The levels run side by side, one per core (two cores: two levels at once), each as a real YADE run
of the `hpgr` scene at the UBC pilot machine's settings (D 0.75 m, b 0.22 m, 0.75 m/s, static gap
9 mm, 330 kN).  Prints per level: rocks and spheres at the end, steps, simulated time, the wall
time of the stepping and per simulated second, the time to a steady gap (simulated and the wall
time it costs) and the steady gap, mass flow and plug-flow difference, so a level's cost sits
beside what it gives; and the YADE runs' CPU time (the cost on a loaded machine, where wall
times stretch).
"""
import resource
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from side_by_side import run_side_by_side, split_args  # noqa: E402


def main(levels: list[str], sets: dict) -> None:
    results = run_side_by_side("hpgr", {lv: (lv, sets) for lv in levels})
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print("CPU time of the YADE runs (all levels together): %.1f s user + %.1f s system" % (cpu.ru_utime, cpu.ru_stime))
    print("%-8s %7s %7s %9s %7s %10s %10s %10s %10s %9s %9s %8s" % (
        "level", "status", "rocks", "steps", "t_sim", "stepping_s", "wall/s_sim", "t_steady", "wall_to_st",
        "gap_mm", "kg/s", "plug"))
    for level, out in results.items():
        if out["status"] != "ok":
            print("%-8s failed: %s" % (level, out.get("reason")))
            continue
        d, r = out["diagnostics"], out["responses"]
        per_s = d["timings_s"]["stepping_s"] / r["simulated_time_s"]
        print("%-8s %7s %7d %9d %7.3f %10.1f %10.1f %10.3f %10.1f %9.2f %9.3f %8.3f" % (
            level, out["status"], d["rocks_in_scene"], d["steps"], r["simulated_time_s"], d["timings_s"]["stepping_s"],
            per_s, r["steady_gap_time_s"], per_s * r["steady_gap_time_s"], r["working_gap_m"] * 1e3,
            r["mass_flow_kg_s"], r["plug_flow_difference"]))


if __name__ == "__main__":
    words, sets, _ = split_args(sys.argv[1:])  # e.g. max_time_s=0.3 to time a shorter run
    main(words or ["test", "default"], sets)
