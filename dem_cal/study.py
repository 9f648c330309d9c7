"""Study files: the YAML a user writes and its validation.

``load_study(path)`` checks the structure against :data:`STUDY_SCHEMA` (``study.schema.json``, package
data), then
the meaning against the scene's declaration (known parameters, allowed
ranges, units, design options, lab-data files), and returns a :class:`Study`.
Every problem raises one :class:`StudyError` naming the file, the key path
and the reason; nothing is written before a study is valid. Lab targets are read by
:mod:`dem_cal.targets`, the executor section by :mod:`dem_cal.executors`.
"""
from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jsonschema
import yaml

from dem_cal.cards import read_card
from dem_cal.errors import DeprecatedName, StudyError
from dem_cal.executors import check_executor
from dem_cal.scenes import Alias, SceneDeclaration, current_values, load_scene
from dem_cal.targets import Target, load_targets

if TYPE_CHECKING:
    from dem_cal.store import Store

DESIGN_OPTIONS: dict[str, set[str]] = {
    "plackett_burman": set(),
    "fractional_factorial": {"resolution", "generators"},
    "full_factorial": {"levels"},
    "central_composite": {"face", "alpha", "center"},
    "box_behnken": {"center"},
    "definitive_screening": set(),
    "latin_hypercube": {"n", "seed", "optimization"},
    "augment_ccd": {"base", "alpha", "center"},
    "foldover": {"base"},
}

# The structure a study file must have (JSON Schema, package data; docs/study.schema.json is its copy)
STUDY_SCHEMA: dict[str, Any] = json.loads(resources.files("dem_cal").joinpath("study.schema.json").read_text())


@dataclass(frozen=True)
class Factor:
    name: str
    low: float
    high: float
    unit: str
    log: bool = False


@dataclass(frozen=True)
class Condition:
    name: str
    values: dict[str, float]
    holdout: bool = False
    scene: SceneDeclaration | None = None  # the scene the condition runs; None: the study's scene


@dataclass
class Study:
    """A validated study: everything later stages need, in SI units."""

    path: Path
    name: str
    scene: SceneDeclaration
    fidelity: str
    fixed: dict[str, float]
    factors: list[Factor]
    conditions: list[Condition]
    responses: list[str]
    plans: list[dict]
    replicates: int
    seed: int
    executor: dict
    targets: list[Target]
    study_dir: Path
    screening: dict = field(default_factory=dict)
    surrogate: dict = field(default_factory=dict)
    calibration: dict = field(default_factory=dict)
    raw: dict = field(repr=False, default_factory=dict)
    design_seeds: int = 1  # packings the design points are spread over (planning.design_seed)

    @property
    def scenes(self) -> list[SceneDeclaration]:
        """The scenes the study runs: its own, then any other a condition names."""
        out = {self.scene.name: self.scene}
        for c in self.conditions:
            out.setdefault(self.scene_of(c).name, self.scene_of(c))
        return list(out.values())

    def scene_of(self, condition: "Condition | str") -> SceneDeclaration:
        if isinstance(condition, str):
            condition = next(c for c in self.conditions if c.name == condition)
        return condition.scene or self.scene

    def code_hashes(self) -> dict[str, str]:
        """Scene name -> the hash of its code, for the run ids."""
        return {s.name: s.code_hash() for s in self.scenes}

    def fixed_for(self, scene: SceneDeclaration) -> dict[str, float]:
        """The fixed values that are parameters of ``scene`` (a study of several scenes fixes each its own)."""
        return {k: v for k, v in self.fixed.items() if k in scene.parameters}

    def measures(self, condition: "Condition | str", response: str) -> bool:
        """Whether the scene of ``condition`` has ``response`` (a disc has no UCS)."""
        return response in self.scene_of(condition).responses

    def unit_of(self, name: str) -> str:
        """The SI unit of a parameter or response of any of the study's scenes, else the one its name ends in."""
        from dem_cal.units import unit_from_name

        for scene in self.scenes:
            if name in scene.parameters:
                return scene.parameters[name].unit
            if name in scene.responses:
                return scene.responses[name].get("unit", "-")
        return unit_from_name(name)

    @property
    def design_conditions(self) -> list[Condition]:
        """The conditions the design plans run at and the calibration fits (all but the held-out ones)."""
        return [c for c in self.conditions if not c.holdout]

    def plan(self, name: str) -> dict:
        return next(p for p in self.plans if p["name"] == name)

    def store(self) -> "Store":
        """The study's store (``study_dir/store.sqlite``): plans, runs and analyses."""
        from dem_cal.store import Store

        return Store(self.study_dir / "store.sqlite")


def _path(parts) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def _schema_error(source: str, data: dict) -> None:
    validator = jsonschema.Draft202012Validator(STUDY_SCHEMA)
    errors = sorted(validator.iter_errors(data), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if not errors:
        return
    e = errors[0]
    where = _path(e.absolute_path)
    if e.validator == "additionalProperties":
        allowed = sorted(e.schema.get("properties", {}))
        extra = sorted(set(e.instance) - set(allowed)) if isinstance(e.instance, dict) else []
        bad = extra[0] if extra else "?"
        if e.schema.get("additionalProperties") not in (False, None):
            raise StudyError(source, _path([*e.absolute_path, bad]), f"must be a number. Got {e.instance[bad]!r}.")
        raise StudyError(source, _path([*e.absolute_path, bad]),
                         f"unknown key {bad!r}. Allowed keys here: {', '.join(allowed)}.")
    if e.validator == "required":
        missing = e.message.split("'")[1]
        raise StudyError(source, where, f"missing required key {missing!r}.")
    if e.validator == "type":
        raise StudyError(source, where, f"must be of type {e.validator_value}. Got {e.instance!r}.")
    if e.validator == "enum":
        raise StudyError(source, where, f"must be one of {e.validator_value}. Got {e.instance!r}.")
    raise StudyError(source, where, e.message + ".")


def read_yaml(path: Path) -> dict:
    source = str(path)
    if not path.exists():
        raise StudyError(source, "", "no such file. Check the path of the study file.")
    if path.stat().st_size > 1_000_000:
        raise StudyError(source, "", f"a study file must be below 1 MB. Got {path.stat().st_size} bytes.")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(source, "", f"must be UTF-8 text. Byte {exc.start} is not: save the file as UTF-8.") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise StudyError(source, "", f"is not valid YAML{at}: {getattr(exc, 'problem', exc)}.") from None
    if not isinstance(data, dict):
        raise StudyError(source, "", f"must be a YAML mapping of keys (name, scene, factors, ...). Got {type(data).__name__}.")
    return data


def load_study(path: str | os.PathLike, study_dir: str | os.PathLike | None = None) -> Study:
    """Read and validate a study file; raise StudyError on the first problem."""
    path = Path(path).resolve()
    source = str(path)
    data = read_yaml(path)
    _schema_error(source, data)
    scene, scenes = _scenes_of(source, data)
    data = current_names(source, data, list(scenes.values()))
    fidelity = data.get("fidelity", "default")
    for s in scenes.values():
        if fidelity not in s.fidelity:
            raise StudyError(source, "fidelity", f"scene {s.name!r} has fidelity levels "
                             f"{sorted(s.fidelity)}. Got {fidelity!r}.")
    reader = _Reader(path, scene, scenes)
    fixed = _fixed_values(reader, data)
    factors = _factors(reader, data, fixed)
    factor_names = {f.name for f in factors}
    if "material" in data:
        _take_material(source, path.parent, data["material"], scenes, fidelity, fixed, factor_names)
    conditions = _conditions(reader, data, factor_names)
    responses = _responses(reader, data)
    plans = _check_plans(source, data.get("plans") or [], [f.name for f in factors])
    executor = check_executor(data.get("executor") or {})
    targets = [target for i, t in enumerate(data.get("targets") or [])
               for target in load_targets(source, path.parent, i, t, responses, conditions, scene)]
    if targets and not any(t.calibrate for t in targets):
        raise StudyError(source, "targets", "every target has 'calibrate: false': at least one must be calibrated on.")
    screening = {"plan": None, "level": 0.95, "min_active": 2, **(data.get("screening") or {})}
    screens = [p["name"] for p in plans if is_screening(p)]
    if screening["plan"] is not None and screening["plan"] not in screens:
        raise StudyError(source, "screening.plan", f"must name a screening plan (two-level or definitive "
                         f"screening). Screening plans: {screens}.")
    surrogate = {"kind": "polynomial", "terms": "screening", "selection": "backward", "q2_threshold": 0.5,
                 "folds": 5, "transform": "auto", **(data.get("surrogate") or {})}
    calibration = _check_calibration(source, data.get("calibration") or {}, responses, scene)
    _check_report(reader, data.get("report") or {}, responses, factor_names, conditions)
    if study_dir is None:
        study_dir = path.parent / data.get("study_dir", f"studies/{data['name']}")
    return Study(path, data["name"], scene, fidelity, fixed, factors, conditions, list(responses), plans,
                 int(data.get("replicates", 1)), int(data.get("seed", 0)), executor, targets,
                 Path(study_dir).resolve(), screening, surrogate, calibration, data,
                 int(data.get("design_seeds", 1)))


def _scenes_of(source: str, data: dict) -> tuple[SceneDeclaration, dict[str, SceneDeclaration]]:
    """The study's scene and every scene its conditions name, by name."""
    scene = load_scene(data["scene"], source=source)
    scenes = {scene.name: scene}
    for i, c in enumerate(data.get("conditions") or []):
        if "scene" in c and c["scene"] not in scenes:
            try:
                scenes[c["scene"]] = load_scene(c["scene"], source=source)
            except StudyError as exc:
                raise StudyError(source, f"conditions[{i}].scene", exc.reason) from None
    return scene, scenes


@dataclass
class _Reader:
    """What the checks of one study file share: the file, its scene, the scenes of all its tests."""
    path: Path
    scene: SceneDeclaration
    scenes: dict[str, SceneDeclaration]

    @property
    def source(self) -> str:
        return str(self.path)

    def param(self, name: str, key: str, among=None):
        """The parameter ``name`` of every scene in ``among`` (default: the study's own scene)."""
        found = None
        for s in among or [self.scene]:
            if name not in s.parameters:
                raise StudyError(self.source, key, f"{name!r} is not a parameter of scene {s.name!r}. "
                                 f"Known: {', '.join(sorted(s.parameters))}.")
            found = found or s.parameters[name]
        return found


def _fixed_values(r: _Reader, data: dict) -> dict:
    """``fixed``, each value checked by the scenes that have the parameter (one of them must)."""
    fixed = {}
    for name, value in (data.get("fixed") or {}).items():
        having = [s for s in r.scenes.values() if name in s.parameters]
        for s in having:
            fixed[name] = s.parameters[name].check(value, r.source, f"fixed.{name}", r.path.parent)
        if not having:
            r.param(name, f"fixed.{name}")
    return fixed


def _factors(r: _Reader, data: dict, fixed: dict) -> list[Factor]:
    """The factors, each a numeric parameter of every test's scene, in its SI unit, low below high."""
    source = r.source
    if "material" not in data:
        for key in ("factors", "plans"):
            if key not in data:
                raise StudyError(source, key, f"is required: give the study's {key} (or a `material` card to "
                                 "verify, without factors and plans).")
    elif not data.get("factors") and data.get("plans"):
        raise StudyError(source, "plans", "a study without factors verifies its material card and has no plans: "
                         "remove them or add factors.")
    factors: list[Factor] = []
    for i, f in enumerate(data.get("factors") or []):
        key = f"factors[{i}]"
        p = r.param(f["name"], key + ".name", r.scenes.values())  # a factor is shared by every test of the study
        if not p.numeric:
            raise StudyError(source, key + ".name", f"{f['name']!r} is a {p.kind}, not a number: it can be fixed or "
                             "a condition, not a factor.")
        if any(g.name == f["name"] for g in factors):
            raise StudyError(source, key + ".name", f"factor {f['name']!r} is listed twice.")
        if f["name"] in fixed:
            raise StudyError(source, key + ".name", f"{f['name']!r} is both a factor and fixed: keep one.")
        if f["unit"] != p.unit:
            raise StudyError(source, key + ".unit", f"{f['name']!r} is in {p.unit!r} (SI). Got {f['unit']!r}: "
                             f"convert the bounds to {p.unit}.")
        low = p.check(f["low"], source, key + ".low")
        high = p.check(f["high"], source, key + ".high")
        if not high > low:
            raise StudyError(source, key, f"low must be below high. Got low={f['low']!r}, high={f['high']!r}.")
        if f.get("log") and low <= 0:
            raise StudyError(source, key + ".log", f"a log-scaled factor needs low > 0. Got low={f['low']!r}.")
        factors.append(Factor(f["name"], float(low), float(high), f["unit"], bool(f.get("log", False))))
    return factors


def _conditions(r: _Reader, data: dict, factor_names: set[str]) -> list[Condition]:
    """The conditions (one unnamed when none is given), each with the values its own scene takes."""
    conditions: list[Condition] = []
    for i, c in enumerate(data.get("conditions") or [{}]):
        key = f"conditions[{i}]"
        values = {}
        own = r.scenes[c.get("scene", r.scene.name)]
        for name, value in c.items():
            if name in ("name", "holdout", "scene"):
                continue
            p = r.param(name, f"{key}.{name}", [own])
            if name in factor_names:
                raise StudyError(r.source, f"{key}.{name}", f"{name!r} is a factor and cannot also be a condition.")
            values[name] = p.check(value, r.source, f"{key}.{name}", r.path.parent)
        cname = c.get("name", f"c{i}")
        if any(x.name == cname for x in conditions):
            raise StudyError(r.source, key + ".name", f"condition name {cname!r} is used twice.")
        conditions.append(Condition(cname, values, bool(c.get("holdout", False)), None if own is r.scene else own))
    if conditions and all(c.holdout for c in conditions):
        raise StudyError(r.source, "conditions", "every condition is held out: the design needs at least one.")
    return conditions


def _responses(r: _Reader, data: dict) -> list[str]:
    """The responses the study keeps (default: all its scenes measure), each measured by one of them."""
    measured = {name: d for s in r.scenes.values() for name, d in s.responses.items()}
    responses = data.get("responses") or sorted(measured)
    for i, name in enumerate(responses):
        if name not in measured:
            names = " or ".join(repr(s) for s in r.scenes)
            raise StudyError(r.source, f"responses[{i}]", f"{name!r} is not a response of scene {names}. "
                             f"Known: {', '.join(sorted(measured))}.")
    return responses


def _check_report(r: _Reader, report: dict, responses: list[str], factor_names: set[str],
                  conditions: list[Condition]) -> None:
    """The parameters and responses a report section names must exist."""
    for section, specs in report.items():
        param_keys, response_keys = REPORT_KEYS[section]
        for i, spec in enumerate(specs if isinstance(specs, list) else [specs]):
            where = f"report.{section}" + (f"[{i}]" if isinstance(specs, list) else "")
            for key in param_keys:
                if key in spec:
                    r.param(spec[key], f"{where}.{key}")
            for key in response_keys:
                if spec[key] not in responses:
                    raise StudyError(r.source, f"{where}.{key}", f"{spec[key]!r} is not among the study's "
                                     f"responses {responses}.")
            if section == "expectations":
                _check_expectation(r.source, where, spec, factor_names, conditions)


def _aliases(scenes: list[SceneDeclaration]) -> dict[str, Alias]:
    return {old: alias for s in scenes for old, alias in s.aliases.items()}


def _deprecated(source: str, alias: Alias) -> None:
    warnings.warn(f"{source}: {alias.message()}", DeprecatedName, stacklevel=3)


def current_names(source: str, data: dict, scenes: list[SceneDeclaration]) -> dict:
    """The study with the old names of parameters and responses (the scenes' declared aliases) replaced by
    the current ones, values converted where the quantity changed; a DeprecatedName warning for each."""
    aliases = _aliases(scenes)
    if not aliases:
        return data
    units = {n: p.unit for s in scenes for n, p in s.parameters.items()}

    def renamed(obj):  # a name anywhere in the sections that name parameters and responses
        if isinstance(obj, str) and obj in aliases:
            _deprecated(source, aliases[obj])
            return aliases[obj].new
        if isinstance(obj, list):
            return [renamed(x) for x in obj]
        if isinstance(obj, dict):
            return {renamed(k): renamed(v) for k, v in obj.items()}
        return obj

    def factor(f):
        alias = aliases.get(f.get("name")) if isinstance(f, dict) else None
        if alias is None:
            return f
        _deprecated(source, alias)
        bounds = {k: alias.value(f[k]) for k in ("low", "high") if k in f}
        return {**f, "name": alias.new, **bounds, **({"unit": units[alias.new]} if alias.convert else {})}

    out = {**data, **{k: renamed(data[k]) for k in ("responses", "targets", "plans", "surrogate", "calibration",
                                                    "report", "screening") if k in data}}
    if isinstance(data.get("fixed"), dict):
        out["fixed"] = current_values(data["fixed"], aliases, source)
    if isinstance(data.get("conditions"), list):
        out["conditions"] = [current_values(c, aliases, source) if isinstance(c, dict) else c
                             for c in data["conditions"]]
    if isinstance(data.get("factors"), list):
        out["factors"] = [factor(f) for f in data["factors"]]
    return out


def _take_material(source: str, base: Path, spec: str | dict, scenes: dict, fidelity: str, fixed: dict,
                   factor_names: set[str]) -> None:
    """Put a card's rock into ``fixed`` below the study's own values; refuse another resolution unless the
    study says what to do (``resolution: card`` takes the card's particle size too)."""
    card_file, rule = (spec, None) if isinstance(spec, str) else (spec["card"], spec.get("resolution"))
    key = "material" if isinstance(spec, str) else "material.card"
    card = read_card(source, key, base / card_file)
    aliases = _aliases(list(scenes.values()))
    current, resolution = (current_values(values, aliases, f"{source}: {key}: {card.path.name}")
                           for values in (card.values, card.resolution))
    taken = {k: v for k, v in current.items() if k not in resolution}  # the resolution: the study's
    if rule == "card":
        taken.update(resolution)
    for name, value in taken.items():
        having = [s for s in scenes.values() if name in s.parameters]
        if name in fixed or name in factor_names or not having:
            continue
        for s in having:
            fixed[name] = s.parameters[name].check(value, source, f"material: {card_file}: {name}", base)
    if rule == "unscaled":
        return
    for s in scenes.values():
        values = {**s.defaults(fidelity), **{k: v for k, v in fixed.items() if k in s.parameters}}
        for name in s.resolution:
            if name not in resolution:
                continue
            mine = "a factor" if name in factor_names else f"{values[name]:g} {s.parameters[name].unit}"
            if name in factor_names or not math.isclose(values[name], resolution[name], rel_tol=1e-9):
                raise StudyError(source, "material", f"the card {card.path.name} is a rock of "
                                 f"{name} = {resolution[name]:g} {s.parameters[name].unit} (fidelity "
                                 f"{card.fidelity!r}); scene {s.name!r} here runs it at {mine} (fidelity "
                                 f"{fidelity!r}). A bonded rock's micro-parameters hold at the particle size they "
                                 "were calibrated at: say `material: {card: ..., resolution: card}` to run at the "
                                 "card's, or `resolution: unscaled` to take its values unscaled at yours.")


# report section -> (keys naming scene parameters, keys naming responses)
REPORT_KEYS = {"beverloo": (("outlet", "particle_size", "depth"), ("response", "bulk_density")),
               "size_effect": (("size",), ("response",)), "expectations": (("x",), ("response",))}


def _check_expectation(source: str, where: str, spec: dict, factor_names: set, conditions: list) -> None:
    """An expectation's parameter must vary in the study; a choice parameter needs its values' order."""
    x = spec["x"]
    values = {c.values[x] for c in conditions if x in c.values}
    if x not in factor_names and len(values) < 2:
        raise StudyError(source, f"{where}.x", f"{x!r} must be a factor or take two or more values over the "
                         f"conditions to show a trend.")
    if x not in factor_names and any(isinstance(v, str) for v in values):
        order = spec.get("order")
        if not order or not set(order) <= values or len(set(order)) < 2:
            raise StudyError(source, f"{where}.order", f"{x!r} takes the values {sorted(values)}: list two or more "
                             f"of them in 'order' (the direction of the trend).")
        if "above" in spec:
            raise StudyError(source, f"{where}.above", f"{x!r} is not a number: compare its values with 'order'.")

TWO_LEVEL_DESIGNS = ("plackett_burman", "fractional_factorial", "full_factorial", "foldover")


def is_two_level(plan: dict) -> bool:
    """Whether a plan is a two-level screening design (a full factorial only with 2 levels)."""
    levels = plan.get("levels", 2)
    return plan["design"] in TWO_LEVEL_DESIGNS and all(n == 2 for n in (levels if isinstance(levels, list) else [levels]))


def is_screening(plan: dict) -> bool:
    """Whether ``dem-cal screen`` can judge main effects from a plan: two-level or definitive screening."""
    return is_two_level(plan) or plan["design"] == "definitive_screening"


def _check_calibration(source: str, cal: dict, responses: list[str], scene: SceneDeclaration) -> dict:
    out = {"weights": 21, "nsga2": {"pop_size": 40, "generations": 60, "seed": 0}, "second_objective": None,
           "constraints": [], "verify": ["max_probability"], "replicates": 2, "budget": 24, "vtk_every_steps": 0,
           **cal}
    out["nsga2"] = {"pop_size": 40, "generations": 60, "seed": 0, **(cal.get("nsga2") or {})}
    usable = set(responses) | {"wall_time_s"}
    for i, c in enumerate(out["constraints"]):
        if c["response"] not in usable:
            raise StudyError(source, f"calibration.constraints[{i}].response", f"{c['response']!r} must be one of "
                             f"the study's responses or wall_time_s: {sorted(usable)}.")
    if out["second_objective"]:
        out["second_objective"] = {"response": "broken_bond_fraction", **out["second_objective"]}
        named = out["second_objective"]["response"]
        if named not in responses:
            raise StudyError(source, "calibration.second_objective.response", f"f2 uses {named!r}: add it to "
                             f"'responses' or name one of them: {responses}.")
    return out


def _check_plans(source: str, plans: list[dict], factor_names: list[str]) -> list[dict]:
    seen: list[str] = []
    out = []
    for i, plan in enumerate(plans):
        key = f"plans[{i}]"
        if plan["name"] in seen:
            raise StudyError(source, key + ".name", f"plan name {plan['name']!r} is used twice.")
        design = plan["design"]
        extra = set(plan) - {"name", "design", "factors", "factors_from"} - DESIGN_OPTIONS[design]
        if extra:
            raise StudyError(source, f"{key}.{sorted(extra)[0]}", f"design {design!r} takes only "
                             f"{sorted(DESIGN_OPTIONS[design]) or 'no options'}.")
        if plan.get("factors_from") and "factors" in plan:
            raise StudyError(source, key, "give either 'factors' or 'factors_from', not both.")
        for j, name in enumerate(plan.get("factors", [])):
            if name not in factor_names:
                raise StudyError(source, f"{key}.factors[{j}]", f"{name!r} is not a factor of this study. "
                                 f"Factors: {', '.join(factor_names)}.")
        if design in ("augment_ccd", "foldover"):
            base = plan.get("base")
            if base is None:
                raise StudyError(source, key, f"design {design!r} needs 'base': the name of an earlier plan.")
            if base not in seen:
                raise StudyError(source, key + ".base", f"{base!r} is not an earlier plan. Earlier plans: {seen or 'none'}.")
            base_plan = next(p for p in out if p["name"] == base)
            if plan.get("factors") and plan["factors"] != base_plan["factors"]:
                raise StudyError(source, key + ".factors", "an augmentation keeps the factors of its base plan.")
            plan = {**plan, "factors": base_plan["factors"], "factors_from": base_plan.get("factors_from")}
        if design == "latin_hypercube" and "n" not in plan:
            raise StudyError(source, key, "design 'latin_hypercube' needs 'n', the number of runs.")
        if design == "fractional_factorial" and "resolution" in plan and "generators" in plan:
            raise StudyError(source, key, "give either 'resolution' or 'generators', not both.")
        seen.append(plan["name"])
        # factors None: taken from the screening result when the plan is made
        default = None if plan.get("factors_from") else factor_names
        out.append({**plan, "factors": plan.get("factors", default)})
    return out
