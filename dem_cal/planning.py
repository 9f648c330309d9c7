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
from dem_cal.scenes import SceneDeclaration
from dem_cal.study import Study


def run_id(scene: str, scene_hash: str, params: dict, seed: int, fidelity: str) -> str:
    """16 hex digits of SHA-256 over the canonical JSON of a run's inputs."""
    canonical = json.dumps({"scene": scene, "scene_hash": scene_hash, "params": params, "seed": int(seed),
                            "fidelity": fidelity}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def scene_run_id(scene: SceneDeclaration, scene_hash: str, params: dict, seed: int, fidelity: str) -> str:
    """``run_id`` with each file parameter identified by its content too: editing the file makes new runs."""
    hashed = {**params, **{n: f"{params[n]}@sha256:{d}" for n, d in scene.file_digests(params).items()}}
    return run_id(scene.name, scene_hash, hashed, seed, fidelity)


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
    if kind == "definitive_screening":
        return doe.definitive_screening(names)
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


def design_seed(study: Study, coded: np.ndarray, replicate: int) -> int:
    """The seed of a design run: ``seed`` + the point's share of ``design_seeds`` packings (a hash of its
    coded values, so that one point in two plans is one run) + ``design_seeds`` x the replicate."""
    digest = hashlib.sha256((np.round(np.asarray(coded, float), 9) + 0.0).tobytes()).digest()  # + 0.0: no -0.0
    share = int.from_bytes(digest[:4], "big") % study.design_seeds
    return study.seed + share + study.design_seeds * replicate


def run_spec(study: Study, values: dict, condition, seed: int, hashes: dict[str, str]) -> dict:
    """The run of a job in its condition's scene: scene defaults < fidelity < fixed < condition < factor
    values; ``seed`` its packing.  ``hashes``: scene name -> code hash (``Study.code_hashes``)."""
    scene = study.scene_of(condition)
    params = {**scene.defaults(study.fidelity), **study.fixed_for(scene), **condition.values, **values}
    rid = scene_run_id(scene, hashes[scene.name], params, seed, study.fidelity)
    return {"run_id": rid, "scene": scene.name, "scene_hash": hashes[scene.name], "params": params, "seed": seed,
            "fidelity": study.fidelity}


def natural_values(study: Study, coded_full: np.ndarray) -> list[dict]:
    """Rows of coded values over all study factors -> natural values (ints rounded)."""
    space = factor_space(study)
    out = []
    for row in doe.to_natural(space, np.atleast_2d(coded_full)):
        values = {}
        for name, value in zip(space.names, row):
            param = study.scene.parameters[name]
            values[name] = int(round(value)) if param.kind == "int" else float(value)
        out.append(values)
    return out


def factor_space(study: Study) -> doe.FactorSpace:
    return doe.FactorSpace.from_lists([f.name for f in study.factors], [f.low for f in study.factors],
                                      [f.high for f in study.factors], [f.log for f in study.factors])


def expand(study: Study, active: list[str] | None = None) -> list[PlannedPlan]:
    """Every plan of the study as points, jobs and run specs, validated, nothing written.

    A plan with ``factors_from: screen`` takes ``active`` (the screening result); without one
    it is left out until ``dem-cal screen`` has run.
    """
    if not study.plans:  # a study without factors: its material card's rock, verified by `validate` alone
        return []
    source = str(study.path)
    space = factor_space(study)
    hashes = study.code_hashes()
    designs: dict[str, doe.Design] = {}
    out = []
    for i, spec in enumerate(study.plans):
        if spec.get("factors_from"):
            if active is None:
                continue
            spec = {**spec, "factors": [f.name for f in study.factors if f.name in active]}
            if not spec["factors"]:
                continue
        try:
            design = build_design(spec, designs)
        except ValueError as exc:
            raise StudyError(source, f"plans[{i}]", str(exc)) from None
        designs[spec["name"]] = design
        columns = [space.names.index(n) for n in design.factors]
        full = np.zeros((design.n_runs, len(space.names)))
        full[:, columns] = design.coded
        points, jobs, runs = [], [], {}
        repeats: dict[tuple, int] = {}
        for p, (kind, coded_row, values) in enumerate(zip(design.point_kind, full, natural_values(study, full))):
            # a point repeated in a plan (CCD centre points) is a seed replicate, not the same run again
            repeat = repeats.get(tuple(coded_row.round(12)), 0)
            repeats[tuple(coded_row.round(12))] = repeat + 1
            for scene in study.scenes:
                for name, value in values.items():
                    param = scene.parameters[name]
                    if not param.minimum <= value <= param.maximum:
                        raise StudyError(source, f"plans[{i}]", f"{kind} point {p} of plan {spec['name']!r} puts "
                                         f"{name!r} at {value:.6g} {param.unit}, outside the allowed range of "
                                         f"scene {scene.name!r}, [{param.minimum:g}, {param.maximum:g}]. Use face: "
                                         "inscribed or faced, or narrow the factor's bounds.")
            points.append({"point": p, "kind": kind, "coded": dict(zip(space.names, coded_row.tolist())),
                           "natural": values})
            for condition in study.design_conditions:
                for rep in range(study.replicates):
                    seed = design_seed(study, coded_row, rep + repeat * study.replicates)
                    spec_run = run_spec(study, values, condition, seed, hashes)
                    jobs.append((p, condition.name, rep, spec_run["run_id"]))
                    runs[spec_run["run_id"]] = spec_run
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
    screen = None
    if (study.study_dir / "store.sqlite").exists():
        with study.store() as store:
            screen = store.analysis("screen")
    planned = expand(study, active=screen["active_union"] if screen else None)  # validates before writing
    with study.store() as store:
        store.drop_plans_except([pp.name for pp in planned])
        for pp in planned:
            store.replace_plan(pp.name, pp.design.family, pp.design.factors, pp.design.info, pp.points, pp.jobs,
                               pp.runs)
    unique_runs = {r["run_id"] for pp in planned for r in pp.runs}
    return PlanResult({pp.name: pp.design.n_runs for pp in planned}, sum(len(pp.jobs) for pp in planned),
                      len(unique_runs), {pp.name: pp.design.info for pp in planned})
