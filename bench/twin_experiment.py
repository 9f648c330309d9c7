"""Twin experiment: can dem-cal recover hidden Brazilian parameters from their own responses?

1. pick hidden values of 5 factors inside their bounds and run YADE there: its responses
   become the "lab" targets;
2. calibrate from scratch with the method (Plackett-Burman screen and its foldover, 16 runs;
   face-centred CCD on the active factors; surrogates; weighted sweep + NSGA-II; one
   verification run);
3. print the number of YADE runs used, whether the verified point is congruent, and the
   error of each recovered factor (factors the targets do not depend on cannot be recovered:
   the screening says which).

    .venv/bin/python bench/twin_experiment.py [--fidelity default]
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dem_cal import load_study, plan, run, try_scene  # noqa: E402
from dem_cal.analysis import fit, screen  # noqa: E402
from dem_cal.store import Store  # noqa: E402
from dem_cal.calibration import augment_and_validate, calibrate  # noqa: E402

FACTORS = [
    {"name": "bond_tensile_strength_Pa", "low": 5.0e6, "high": 4.0e7, "unit": "Pa", "log": True},
    {"name": "bond_shear_strength_Pa", "low": 1.0e7, "high": 8.0e7, "unit": "Pa", "log": True},
    {"name": "young_modulus_Pa", "low": 1.5e10, "high": 8.0e10, "unit": "Pa", "log": True},
    {"name": "stiffness_ratio", "low": 0.1, "high": 0.5, "unit": "-"},
    {"name": "friction_coefficient", "low": 0.37, "high": 0.84, "unit": "-"},
]
HIDDEN_CODED = [0.35, -0.2, 0.45, -0.3, 0.1]
TARGETS = ["tensile_strength_Pa", "apparent_young_modulus_Pa", "broken_bond_fraction"]


def natural(f: dict, c: float) -> float:
    if f.get("log"):
        lo, hi = np.log10(f["low"]), np.log10(f["high"])
        return float(10 ** ((lo + hi) / 2 + c * (hi - lo) / 2))
    return float((f["low"] + f["high"]) / 2 + c * (f["high"] - f["low"]) / 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="default")
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--augment-budget", type=int, default=0,
                    help="YADE runs `validate --augment` may add when the first verification fails")
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="dem-cal-twin-"))
    hidden = {f["name"]: natural(f, c) for f, c in zip(FACTORS, HIDDEN_CODED)}
    lab = try_scene("brazilian", hidden, fidelity=args.fidelity, seed=21, workdir=folder / "hidden")
    assert lab["status"] == "ok", lab
    print("hidden:", ", ".join(f"{k}={v:.4g}" for k, v in hidden.items()))
    print("lab (YADE at hidden):", ", ".join(f"{k}={lab['responses'][k]:.4g}" for k in TARGETS))
    data = {
        "name": "twin", "scene": "brazilian", "fidelity": args.fidelity, "factors": FACTORS,
        "responses": TARGETS + ["peak_force_N"],
        "plans": [{"name": "screen", "design": "plackett_burman"},
                  {"name": "fold", "design": "foldover", "base": "screen"},
                  {"name": "rsm", "design": "central_composite", "factors_from": "screen", "face": "faced",
                   "center": 1}],
        "screening": {"plan": "fold"},
        "seed": 21, "executor": {"jobs": 2, "timeout_s": 1800, "retries": 0},
        "calibration": {"verify": ["min_f1"], "replicates": 1},
        "targets": [{"response": r, "value": lab["responses"][r], "tolerance": 0.1} for r in TARGETS],
    }
    path = folder / "twin.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    study = load_study(path)
    plan(study)
    run(study)
    active = screen(study)["active_union"]
    print("screening: active", active)
    run(study)
    fitted = fit(study)
    for key, m in fitted["models"].items():
        print(f"  surrogate {key}: Q2 {m['q2']:.3f}")
    calibrate(study)
    val = augment_and_validate(study, args.augment_budget)
    with Store(study.study_dir / "store.sqlite") as store:
        cal = store.analysis("calibrate")
    if val.get("augmentation_rounds"):
        print(f"augmentation: {val['augmentation_rounds']} rounds, {val['augmentation_runs']} runs")
    runs = sum(len(p.read_text().splitlines()) for p in (study.study_dir / "runs").glob("*/invocations.log"))
    pick = val["points"]["min_f1"]
    print(f"YADE runs: {runs} for the calibration + 1 for the hidden point")
    print(f"verified point congruent (10 %): {pick['congruent']}")
    for key, c in pick["checks"].items():
        print(f"  {key}: lab {c['y_ref']:.4g}, YADE {c['y_sim_mean']:.4g} (eps {c['eps']:.3f}), "
              f"surrogate {c['predicted']:.4g}")
    print("recovered factors (relative error; * = active in screening):")
    for f in FACTORS:
        got = cal["picks"]["min_f1"]["natural"][f["name"]]
        mark = "*" if f["name"] in active else " "
        print(f"  {mark} {f['name']:26s} hidden {hidden[f['name']]:.4g}  recovered {got:.4g}  "
              f"error {abs(got / hidden[f['name']] - 1):.1%}")
    if not args.keep:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
