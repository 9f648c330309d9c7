"""Real YADE runs of one scene, two at a time (one per core), for benchmarks that compare variants.

Each variant is a fidelity level and scene parameters; every run gets its own scratch directory and
the wall time of the whole run (``bench_wall_s``) beside what the scene itself timed.
"""
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from dem_cal.trying import parse_sets, try_scene  # noqa: E402


def run_side_by_side(scene: str, variants: dict[str, tuple], seed: int = 1,
                     timeout_s: float = 7200.0) -> dict[str, dict]:
    """{name: (level, params) or (level, params, seed)} -> {name: the run's outcome}, two runs at once, in the
    order given (put the longest first, so the two cores finish together)."""
    work = Path(tempfile.mkdtemp(prefix=f"dem-cal-bench-{scene}-"))

    def one(name: str) -> dict:
        level, params, *own_seed = variants[name]
        t0 = time.perf_counter()
        out = try_scene(scene, params, level, own_seed[0] if own_seed else seed, work / name, timeout_s)
        out["bench_wall_s"] = time.perf_counter() - t0
        return out

    with ThreadPoolExecutor(2) as pool:
        return dict(zip(variants, pool.map(one, variants)))


def split_args(args: list[str]) -> tuple[list[str], dict, dict[str, dict]]:
    """Command line -> (positional words, NAME=VALUE sets for every run, LABEL:NAME=VALUE sets per label)."""
    words = [a for a in args if "=" not in a]
    common = parse_sets([a for a in args if "=" in a and ":" not in a.split("=", 1)[0]])
    per: dict[str, dict] = {}
    for a in args:
        if "=" in a and ":" in a.split("=", 1)[0]:
            label, pair = a.split(":", 1)
            per.setdefault(label, {}).update(parse_sets([pair]))
    return words, common, per
