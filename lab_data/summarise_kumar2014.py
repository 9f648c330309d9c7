"""Derive kumar2014_single_particle_summary.csv from the per-rock file: ``python lab_data/summarise_kumar2014.py [OUT]``.

One row per ore and size class: the rocks' median force at first breakage with its standard
error (bootstrap, 4000 resamples, seed 0), the standard deviation of ln(force) with its
standard error s / sqrt(2 (n - 1)), the median mass, and the median strength
2.8 F50 / (pi d^2) with d the geometric mean of the class bounds (Hiramatsu & Oka 1966).
Needs numpy (the project venv, or YADE's python3).
"""
import csv
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = "hpgr_kumar_2014_single_particle_compression.csv"
OUT = "kumar2014_single_particle_summary.csv"


def main(out_path):
    with open(os.path.join(HERE, SOURCE)) as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    groups = {}
    for r in rows:
        key = (r["ore"], float(r["size_lower_mm"]), float(r["size_upper_mm"]))
        groups.setdefault(key, []).append((float(r["break_force_N"]), float(r["mass_g"])))
    rng = np.random.default_rng(0)
    out = []
    for (ore, lo, hi), vals in sorted(groups.items()):
        force = np.array([v[0] for v in vals])
        mass = np.array([v[1] for v in vals])
        n = len(force)
        boot = np.median(rng.choice(force, size=(4000, n), replace=True), axis=1)
        log_std = float(np.std(np.log(force), ddof=1))
        d = math.sqrt(lo * hi) * 1e-3
        f50 = float(np.median(force))
        out.append({"size_class": "%s_%g-%g" % ("cu" if ore.startswith("copper") else "fe", lo, hi),
                    "ore": ore, "size_lower_mm": lo, "size_upper_mm": hi, "sieve_size_m": round(d, 6), "n": n,
                    "median_break_force_N": round(f50, 1), "median_break_force_se_N": round(float(boot.std()), 1),
                    "break_force_log_std": round(log_std, 4),
                    "break_force_log_std_se": round(log_std / math.sqrt(2 * (n - 1)), 4),
                    "median_mass_g": round(float(np.median(mass)), 3),
                    "median_strength_MPa": round(2.8 * f50 / (math.pi * d * d) / 1e6, 3)})
    with open(out_path, "w", newline="") as f:
        f.write("# source: derived by lab_data/summarise_kumar2014.py from %s = Kumar A. (2014) MASc thesis, "
                "University of British Columbia, Appendix B (single-particle compression, force at first breakage)\n"
                % SOURCE)
        w = csv.DictWriter(f, fieldnames=list(out[0]))
        w.writeheader()
        w.writerows(out)
    print("wrote", out_path, len(out), "size classes")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, OUT))
