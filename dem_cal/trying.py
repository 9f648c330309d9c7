"""``dem-cal try``: one scene, once, in a scratch directory, before writing a study."""
from __future__ import annotations

import tempfile
from pathlib import Path

from dem_cal.errors import StudyError
from dem_cal.planning import scene_run_id
from dem_cal.runner import check_yade, execute_run, write_params
from dem_cal.scenes import SceneDeclaration, load_scene


def parse_sets(pairs: list[str]) -> dict[str, float | str]:
    """``["name=value", ...]`` -> {name: value}; numbers in SI units, or a file path for a file parameter."""
    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name:
            raise StudyError("--set", pair, "must be name=value, for example young_modulus_Pa=3e10.")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            out[name.strip()] = value  # a file parameter; anything else fails the declaration check
    return out


def scene_params(decl: SceneDeclaration, sets: dict[str, float | str] | None, fidelity: str) -> dict:
    """The parameters a run of ``decl`` gets: its fidelity level's defaults, ``sets`` checked over them."""
    if fidelity not in decl.fidelity:
        raise StudyError("--fidelity", fidelity, f"scene {decl.name!r} has fidelity levels {sorted(decl.fidelity)}.")
    params = decl.defaults(fidelity)
    for name, value in decl.current_values(sets or {}, "--set").items():
        if name not in decl.parameters:
            raise StudyError("--set", name, f"not a parameter of {decl.name!r}. Known: {', '.join(sorted(decl.parameters))}.")
        params[name] = decl.parameters[name].check(value, "--set", name, Path.cwd())
    return params


def try_scene(scene: str, sets: dict[str, float] | None = None, fidelity: str = "test", seed: int = 0,
              workdir: str | Path | None = None, timeout_s: float = 3600.0, threads: int = 1,
              vtk_every_steps: int = 0) -> dict:
    """Run ``scene`` once with ``sets`` over its fidelity defaults; return the outcome and its run directory
    (with VTK frames in ``vtk/`` when ``vtk_every_steps`` > 0)."""
    decl = load_scene(scene, source="dem-cal try")
    params = scene_params(decl, sets, fidelity)
    check_yade()
    base = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix=f"dem-cal-try-{scene}-"))
    scene_hash = decl.code_hash()
    rid = scene_run_id(decl, scene_hash, params, seed, fidelity)
    run_dir = base / rid
    write_params(run_dir, {"run_id": rid, "scene": scene, "scene_hash": scene_hash, "params": params,
                           "seed": seed, "fidelity": fidelity}, vtk_every_steps)
    outcome = execute_run(run_dir, decl.script, threads=threads, timeout_s=timeout_s, cache_dir=base / "cache")
    outcome["run_dir"] = str(run_dir)
    return outcome
