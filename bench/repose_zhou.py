"""Verification of the repose estimator against the Zhou et al. (2002) correlation for spheres.

    .venv/bin/python bench/repose_zhou.py [--seeds 2]

A free heap (no plane, no wall) of 10 mm spheres poured from the flow device's hopper, with
mu_s = 0.2 (particle-particle and particle-wall) and rolling friction of 1 mm (Hertz-Mindlin's
coefficient mu_r = 1 mm / R = 0.2), the worked example of the correlation, which gives 19.7 deg.
Prints the sigmoid and linear repose angles of each seed beside it.  Caveat: Zhou's heaps are
3-D cones from a point source; this heap is a wedge from a slot across a 10-diameter deep device
between side walls of the same friction.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dem_cal.correlations import zhou_repose_angle  # noqa: E402
from dem_cal.trying import try_scene  # noqa: E402

D = 0.01
SETS = {"shape_stl": "sphere.stl", "clump_spheres": 1, "size_m": D, "size_spread": 0.0, "clump_count": 1500,
        "friction_coefficient": 0.2, "wall_friction_coefficient": 0.2, "side_wall_friction_coefficient": 0.2, "rolling_friction_coefficient": 1e-3 / (D / 2),
        "restitution": 0.5, "wall_restitution": 0.5, "young_modulus_Pa": 1e7, "hopper_width_m": 0.12,
        "depth_m": 10 * D, "outlet_width_m": 0.05, "hopper_wall_angle_rad": 1.0472, "top_height_m": 0.0,
        "plane_length_m": 0.0, "drop_height_m": 0.08, "bed_length_m": 0.35, "surface_bin_m": D,
        "door_open_time_s": 0.4, "max_time_s": 6.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--workdir", default="/tmp/dem-cal-repose-zhou")
    args = ap.parse_args()
    reference = math.degrees(zhou_repose_angle(0.2, 0.2, 1e-3, 1e-3, D))
    with ThreadPoolExecutor(2) as pool:
        outs = list(pool.map(lambda s: try_scene("flow_device", SETS, "default", s, Path(args.workdir), 3600),
                             range(args.seeds)))
    print(f"Zhou et al. (2002): {reference:.1f} deg")
    for seed, out in enumerate(outs):
        if out["status"] != "ok":
            print(f"seed {seed}: {out['status']} {out.get('failure_class')}: {out.get('reason')}")
            continue
        r = json.loads((Path(out["run_dir"]) / "result.json").read_text())["responses"]
        print(f"seed {seed}: sigmoid {math.degrees(r['repose_angle_rad']):.1f} deg, linear "
              f"{math.degrees(r['repose_angle_linear_rad']):.1f} deg, wall time {out['wall_time_s']:.0f} s")


if __name__ == "__main__":
    main()
