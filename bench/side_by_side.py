"""Real YADE runs of one scene, two at a time (one per core), for benchmarks that compare variants.

Each variant is a fidelity level and scene parameters; every run gets its own directory and the wall
time of the whole run (``bench_wall_s``) beside what the scene itself timed.  Given the folder of an
earlier benchmark (``workdir``), a variant that already finished there with the same parameters, seed
and level is read back, not run again: an hour-long benchmark stopped half way resumes.
"""
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from dem_cal.runner import read_finished  # noqa: E402
from dem_cal.scenes import load_scene  # noqa: E402
from dem_cal.trying import parse_sets, scene_params, try_scene  # noqa: E402


def run_side_by_side(scene: str, variants: dict[str, tuple], seed: int = 1, timeout_s: float = 7200.0,
                     workdir: str | Path | None = None, jobs: int = 2) -> dict[str, dict]:
    """{name: (level, params) or (level, params, seed)} -> {name: the run's outcome}, ``jobs`` runs at once, in the
    order given (put the longest first, so the two cores finish together).  Each outcome says when the run
    ran (``ran_from``/``ran_to``, epoch s), whether it was read back from ``workdir`` (``reused``) and the code
    it ran (``scene_hash``)."""
    work = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix=f"dem-cal-bench-{scene}-"))
    decl = load_scene(scene, source="benchmark")
    print(f"benchmark runs in {work}", flush=True)

    def one(name: str) -> dict:
        level, params, *own_seed = variants[name]
        run_seed = own_seed[0] if own_seed else seed
        done = finished_run(work / name, scene_params(decl, params, level), run_seed, level)
        if done:
            return done
        t0, started = time.perf_counter(), time.time()
        out = try_scene(scene, params, level, run_seed, work / name, timeout_s)
        out.update(bench_wall_s=time.perf_counter() - t0, ran_from=started, ran_to=time.time(), reused=False,
                   scene_hash=decl.code_hash())
        return out

    with ThreadPoolExecutor(jobs) as pool:
        return dict(zip(variants, pool.map(one, variants)))


def finished_run(folder: Path, params: dict, seed: int, fidelity: str) -> dict | None:
    """The outcome of a run that finished in ``folder`` with these parameters, seed and level, or None; its
    time span from the start its log records to its result file's time."""
    for spec_path in sorted(folder.glob("*/params.json")):
        spec, run_dir = json.loads(spec_path.read_text()), spec_path.parent
        if (spec["params"], spec["seed"], spec["fidelity"]) != (params, seed, fidelity):
            continue
        out = read_finished(run_dir)
        if out is None:
            continue
        log = (run_dir / "yade.log").read_text().splitlines()
        started = [line.rsplit(" at ", 1)[1] for line in log if line.startswith("--- dem-cal:")][-1]
        return {**out, "run_dir": str(run_dir), "reused": True, "scene_hash": spec["scene_hash"],
                "ran_from": time.mktime(time.strptime(started)), "ran_to": os.path.getmtime(run_dir / "result.json")}
    return None


def overlap(a: dict, b: dict) -> float:
    """Share of the shorter of two runs during which the other ran too (1: side by side throughout)."""
    shared = min(a["ran_to"], b["ran_to"]) - max(a["ran_from"], b["ran_from"])
    return max(shared, 0.0) / min(a["ran_to"] - a["ran_from"], b["ran_to"] - b["ran_from"])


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


def write_page(page: Path, lines: list[str]) -> None:
    """A benchmark's Markdown page from its lines."""
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text("\n".join(lines).rstrip() + "\n")
    print(f"wrote {page}")


def command_line(args: list[str], results: Path, render) -> tuple[list[str], dict, dict[str, dict]]:
    """``split_args`` of a benchmark's command line; ``render`` alone rewrites its page from ``results``."""
    words, common, per = split_args(args)
    if words[:1] == ["render"]:
        render(json.loads(results.read_text()))
        sys.exit(0)
    return words, common, per
