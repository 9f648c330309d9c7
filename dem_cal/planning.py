"""Stage ``plan``: study -> designs (coded and natural) -> jobs and run ids.

A job is one design point at one condition and one replicate.  Its run id is
a content hash of what determines the result (scene code, every parameter
value, seed, fidelity), so identical jobs of two plans, or of two studies
sharing a study directory, share one run, and editing a scene or a bound
changes exactly the ids it affects.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np

import doe
from dem_cal.errors import StudyError
from dem_cal.store import Store
from dem_cal.study import Study


def run_id(scene: str, scene_hash: str, params: dict, seed: int, fidelity: str) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of a run's inputs."""
    canonical = json.dumps({"scene": scene, "scene_hash": scene_hash, "params": params, "seed": int(seed),
                            "fidelity": fidelity}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def build_design(spec: dict, earlier: dict[str, doe.Design]) -> doe.Design:
    """The coded design of one plan entry (options already validated)."""
    names = spec["factors"]
    kind = spec["design"]
    if kind == "plackett_burman":
        return doe.plackett_burman(names)
    if kind == "fractional_factorial":
        return doe.fractional_factorial(names, resolution=spec.get("resolution"), generators=spec.get("generators"))
    if kind == "full_factorial":
        return doe.full_factorial(names, levels=spec.get("levels", 2))
    if kind == "central_composite":
        return doe.central_composite(names, face=spec.get("face", "circumscribed"),
                                     alpha=spec.get("alpha", "rotatable"), center=spec.get("center", 4))
    if kind == "box_behnken":
        return doe.box_behnken(names, center=spec.get("center"))
    if kind == "latin_hypercube":
        return doe.latin_hypercube(names, spec["n"], seed=spec.get("seed", 0),
                                   optimization=spec.get("optimization", "random-cd"))
    if kind == "augment_ccd":
        return doe.augment_to_ccd(earlier[spec["base"]], alpha=spec.get("alpha", "rotatable"),
                                  center=spec.get("center", 4))
    if kind == "foldover":
        return doe.foldover(earlier[spec["base"]])
    raise AssertionError(kind)


@dataclass
class PlannedPlan:
    name: str
    design: doe.Design
    points: list[dict]
    jobs: list[tuple[int, str, int, str]]
    runs: list[dict]


def expand(study: Study) -> list[PlannedPlan]:
    """Every plan of the study as points, jobs and run specs, validated, nothing written."""
    source = str(study.path)
    space = doe.FactorSpace.from_lists([f.name for f in study.factors], [f.low for f in study.factors],
                                       [f.high for f in study.factors], [f.log for f in study.factors])
    scene = study.scene
    scene_hash = scene.code_hash()
    base_params = scene.defaults(study.fidelity)
    base_params.update(study.fixed)
    designs: dict[str, doe.Design] = {}
    out = []
    for i, spec in enumerate(study.plans):
        try:
            design = build_design(spec, designs)
        except ValueError as exc:
            raise StudyError(source, f"plans[{i}]", str(exc)) from None
        designs[spec["name"]] = design
        columns = [space.names.index(n) for n in design.factors]
        full = np.zeros((design.n_runs, len(space.names)))
        full[:, columns] = design.coded
        natural = doe.to_natural(space, full)
        points, jobs, runs = [], [], {}
        for p, (kind, coded_row, nat_row) in enumerate(zip(design.point_kind, full, natural)):
            values = {}
            for name, value in zip(space.names, nat_row):
                param = scene.parameters[name]
                if not param.minimum <= value <= param.maximum:
                    raise StudyError(source, f"plans[{i}]", f"{kind} point {p} of plan {spec['name']!r} puts "
                                     f"{name!r} at {value:.6g} {param.unit}, outside the scene's allowed range "
                                     f"[{param.minimum:g}, {param.maximum:g}]. Use face: inscribed or faced, or "
                                     f"narrow the factor's bounds.")
                values[name] = int(round(value)) if param.kind == "int" else float(value)
            points.append({"point": p, "kind": kind, "coded": dict(zip(space.names, coded_row.tolist())),
                           "natural": values})
            for condition in study.conditions:
                for rep in range(study.replicates):
                    params = {**base_params, **condition.values, **values}
                    seed = study.seed + rep
                    rid = run_id(scene.name, scene_hash, params, seed, study.fidelity)
                    jobs.append((p, condition.name, rep, rid))
                    runs[rid] = {"run_id": rid, "scene": scene.name, "scene_hash": scene_hash, "params": params,
                                 "seed": seed, "fidelity": study.fidelity}
        out.append(PlannedPlan(spec["name"], design, points, jobs, list(runs.values())))
    return out


@dataclass
class PlanResult:
    plans: dict[str, int]  # plan -> number of design points
    jobs: int
    runs: int
    info: dict[str, dict]


def plan(study: Study) -> PlanResult:
    """Write every plan of the study to its store (idempotent); return sizes and design properties."""
    planned = expand(study)
    with Store(study.study_dir / "store.sqlite") as store:
        store.drop_plans_except([pp.name for pp in planned])
        for pp in planned:
            store.replace_plan(pp.name, pp.design.family, pp.design.factors, pp.design.info, pp.points, pp.jobs,
                               pp.runs)
    unique_runs = {r["run_id"] for pp in planned for r in pp.runs}
    return PlanResult({pp.name: pp.design.n_runs for pp in planned}, sum(len(pp.jobs) for pp in planned),
                      len(unique_runs), {pp.name: pp.design.info for pp in planned})
