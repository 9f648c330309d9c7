"""Write the example regime file of the flow device from YADE runs at known parameters (a twin experiment).

    .venv/bin/python bench/flow_twin_regimes.py [--seeds 3] [--out lab_data/flow_device_twin_regimes.csv]

No measurements of our device exist, so the shipped example file is synthetic, and says so:
the device is run at TRUE parameters in each regime with several seeds (packings), and the
file records, per regime, the mean, standard deviation and count of each response in the
format a user fills in from their own rig (lab_data/README.md).  The example study
examples/flow_two_regimes.yaml must then recover TRUE from it.
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dem_cal.trying import try_scene  # noqa: E402

TRUE = {"friction_coefficient": 0.45, "wall_friction_coefficient": 0.35, "rolling_friction_coefficient": 0.08, "restitution": 0.45,
        "wall_restitution": 0.6}
REGIMES = {"plane35": {"plane_angle_rad": math.radians(35)}, "plane45": {"plane_angle_rad": math.radians(45)}}
RESPONSES = {"mass_flow_kg_s": ("mass_flow_kg_s", 1.0), "repose_angle_deg": ("repose_angle_rad", 180 / math.pi),
             "rebound_distance_m": ("rebound_distance_m", 1.0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--fidelity", default="test")
    ap.add_argument("--out", default=str(ROOT / "lab_data" / "flow_device_twin_regimes.csv"))
    ap.add_argument("--workdir", default="/tmp/dem-cal-flow-twin")
    args = ap.parse_args()
    jobs = [(name, seed) for name in REGIMES for seed in range(args.seeds)]
    with ThreadPoolExecutor(2) as pool:
        outcomes = list(pool.map(lambda job: try_scene("flow_device", {**TRUE, **REGIMES[job[0]]}, args.fidelity,
                                                       100 + job[1], Path(args.workdir) / job[0], 1800), jobs))
    values: dict[str, dict[str, list[float]]] = {n: {k: [] for k in RESPONSES} for n in REGIMES}
    for (name, _), out in zip(jobs, outcomes):
        if out["status"] != "ok":
            raise SystemExit(f"{name}: {out}")
        responses = json.loads((Path(out["run_dir"]) / "result.json").read_text())["responses"]
        for column, (response, scale) in RESPONSES.items():
            values[name][column].append(responses[response] * scale)
    header = ["regime", "plane_angle_deg"] + [f"{c}_{s}" for c in RESPONSES for s in ("mean", "std", "n")]
    lines = [f"# source: SYNTHETIC twin data, not a measurement: bench/flow_twin_regimes.py ran flow_device "
             f"(fidelity {args.fidelity}, seeds 100-{99 + args.seeds}) at {json.dumps(TRUE)}",
             ",".join(header)]
    for name, cond in REGIMES.items():
        row = [name, f"{math.degrees(cond['plane_angle_rad']):.0f}"]
        for column in RESPONSES:
            v = values[name][column]
            row += [f"{statistics.mean(v):.5g}", f"{statistics.stdev(v):.3g}", str(len(v))]
        lines.append(",".join(row))
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
