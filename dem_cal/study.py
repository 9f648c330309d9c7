"""Study files: the YAML a user writes, its JSON schema, and its validation.

``load_study(path)`` checks the structure against :data:`STUDY_SCHEMA`, then
the meaning against the scene's declaration (known parameters, allowed
ranges, units, design options, lab-data files), and returns a :class:`Study`.
Every problem raises one :class:`StudyError` naming the file, the key path
and the reason; nothing is written before a study is valid.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from dem_cal.cards import RESOLUTION_RULES, read_card
from dem_cal.errors import StudyError
from dem_cal.scenes import SceneDeclaration, load_scene

NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"
_number = {"type": "number"}
_value = {"type": ["number", "string"], "description": "a number in the parameter's SI unit, or a file name for a "
          "file parameter (e.g. a rock STL)"}
_posint = {"type": "integer", "minimum": 1}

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

STUDY_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://dem-cal.invalid/study.schema.json",
    "title": "dem-cal study file",
    "description": "A calibration or exploration study: a scene, factors with bounds (SI units), "
                   "conditions, responses, design plans and an executor.",
    "type": "object",
    "required": ["name", "scene"],
    "additionalProperties": False,
    "properties": {
        "name": {"type": "string", "pattern": NAME, "description": "study name (letters, digits, _ . -)"},
        "description": {"type": "string"},
        "scene": {"type": "string", "description": "a scene in yade_scenes/ (see `dem-cal scenes`)"},
        "fidelity": {"type": "string", "default": "default", "description": "a fidelity level of the scene"},
        "study_dir": {"type": "string", "description": "where the store and run directories go, relative to "
                                                       "the study file (default: studies/<name>)"},
        "fixed": {"type": "object", "additionalProperties": _value,
                  "description": "scene parameters held at a value (SI units)"},
        "material": {
            "description": "a material card (`dem-cal export STUDY --material PICK`) of another study, relative to "
                           "this file: its calibrated rock's values become fixed values (the study's own fixed values "
                           "and factors take precedence). A study without factors verifies the card's rock "
                           "(`dem-cal validate`). A card made at another resolution is refused unless `resolution` "
                           "says what to do",
            "oneOf": [{"type": "string"},
                      {"type": "object", "required": ["card"], "additionalProperties": False,
                       "properties": {"card": {"type": "string", "description": "the card file"},
                                      "resolution": {"enum": list(RESOLUTION_RULES), "description":
                                                     "card: run at the card's particle size; unscaled: keep the "
                                                     "study's particle size and take the card's values unscaled"}}}]},
        "factors": {
            "type": "array", "minItems": 1,
            "items": {
                "type": "object", "required": ["name", "low", "high", "unit"], "additionalProperties": False,
                "properties": {
                    "name": {"type": "string", "description": "a scene parameter"},
                    "low": _number, "high": _number,
                    "unit": {"type": "string", "description": "SI unit; must match the scene's declaration"},
                    "log": {"type": "boolean", "default": False, "description": "code the factor in log10"},
                },
            },
        },
        "conditions": {
            "type": "array", "minItems": 1,
            "description": "operating settings; every design point runs at every condition (but the held-out ones)",
            "items": {"type": "object", "properties": {
                "name": {"type": "string", "pattern": NAME},
                "scene": {"type": "string", "description": "the scene this condition runs (default: the study's "
                          "scene): one study calibrates shared factors on several tests, e.g. a Brazilian disc "
                          "and a UCS cylinder"},
                "holdout": {"type": "boolean", "default": False,
                            "description": "a held-out test: not in the design plans nor in the calibration; "
                                           "verification runs predict it and its targets are checked"}},
                "additionalProperties": _value},
        },
        "responses": {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": True},
        "plans": {
            "type": "array", "minItems": 1,
            "items": {
                "type": "object", "required": ["name", "design"], "additionalProperties": False,
                "properties": {
                    "name": {"type": "string", "pattern": NAME},
                    "design": {"enum": sorted(DESIGN_OPTIONS)},
                    "factors": {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": True,
                                "description": "a subset of the factors; the others stay at their centre"},
                    "resolution": {"type": "integer", "minimum": 3, "maximum": 8},
                    "generators": {"type": "string"},
                    "levels": {"oneOf": [_posint, {"type": "array", "items": _posint}]},
                    "face": {"enum": ["circumscribed", "inscribed", "faced"]},
                    "alpha": {"oneOf": [{"enum": ["rotatable", "orthogonal", "faced"]},
                                        {"type": "number", "exclusiveMinimum": 0}]},
                    "center": {"type": "integer", "minimum": 0},
                    "n": {"type": "integer", "minimum": 2},
                    "seed": {"type": "integer", "minimum": 0},
                    "optimization": {"enum": ["random-cd", "lloyd", None]},
                    "base": {"type": "string", "description": "the plan this one augments"},
                    "factors_from": {"enum": ["screen"],
                                     "description": "take the active factors of `dem-cal screen` (planned after it)"},
                },
            },
        },
        "replicates": {"type": "integer", "minimum": 1, "default": 1,
                       "description": "runs per design point and condition, with seeds seed, seed+1, ..."},
        "seed": {"type": "integer", "minimum": 0, "default": 0},
        "design_seeds": {"type": "integer", "minimum": 1, "default": 1,
                         "description": "packings the design points are spread over: a point runs with seed + "
                                        "(a hash of its coded values mod design_seeds), its replicates "
                                        "design_seeds further on, so that the surrogates see the seed scatter "
                                        "as noise rather than one packing's bias; the verification replicates "
                                        "run seed, seed+1, ... (1: every point on seed)"},
        "executor": {
            "type": "object", "additionalProperties": False,
            "properties": {
                "kind": {"enum": ["local", "dask", "slurm", "pbs"], "default": "local",
                         "description": "local process pool, a Dask cluster, or Dask on SLURM/PBS batch jobs"},
                "address": {"type": "string", "description": "dask: a running scheduler (tls://host:8786 with the "
                            "user config's certificates, or tcp:// on loopback); without it a LocalCluster is "
                            "started here, on 127.0.0.1"},
                "dashboard": {"type": "boolean", "default": False,
                              "description": "dask: start the Dask dashboard (on 127.0.0.1) and print its link"},
                "tls": {"type": "boolean", "default": False, "description": "dask LocalCluster: TLS with mutual "
                        "authentication (slurm/pbs clusters always use it)"},
                "workers": {"type": "integer", "minimum": 1, "description": "dask LocalCluster: worker processes"},
                "scale": {"type": "integer", "minimum": 1, "description": "slurm/pbs: batch jobs to start"},
                "cluster": {"type": "object", "description": "slurm/pbs: cores, memory, walltime, queue, account, "
                            "setup (the command that makes YADE and dem-cal available on a node), and any "
                            "other dask-jobqueue option"},
                "ship_results": {"type": "boolean", "default": False, "description": "workers without the "
                                 "coordinator's file system: run in scratch and send results and logs back"},
                "connect_timeout_s": {"type": "number", "exclusiveMinimum": 0, "default": 30},
                "jobs": {"type": "integer", "minimum": 1, "description": "parallel runs (default: cores)"},
                "threads_per_job": {"type": "integer", "minimum": 1, "default": 1},
                "timeout_s": {"type": "number", "exclusiveMinimum": 0, "default": 3600},
                "retries": {"type": "integer", "minimum": 0, "default": 1,
                            "description": "extra attempts after a crash or a timeout"},
            },
        },
        "screening": {
            "type": "object", "additionalProperties": False,
            "properties": {
                "plan": {"type": "string", "description": "the two-level plan to analyse (default: the first)"},
                "level": {"type": "number", "exclusiveMinimum": 0.5, "exclusiveMaximum": 1, "default": 0.95},
                "min_active": {"type": "integer", "minimum": 0, "default": 2,
                               "description": "top the active factors up to this many by effect strength"},
            },
        },
        "surrogate": {
            "type": "object", "additionalProperties": False,
            "properties": {
                "kind": {"enum": ["polynomial", "kriging"], "default": "polynomial"},
                "terms": {"oneOf": [{"enum": ["screening", "linear", "interaction", "quadratic"]},
                                    {"type": "array", "items": {"type": "string"}, "minItems": 1}],
                          "default": "screening"},
                "selection": {"enum": ["backward", "aic", None], "default": "backward"},
                "q2_threshold": {"type": "number", "maximum": 1, "default": 0.5},
                "folds": {"type": "integer", "minimum": 2, "default": 5},
                "transform": {"enum": ["auto", "none", "log"], "default": "auto",
                              "description": "polynomial surrogates: fit the response (none), its logarithm (log), "
                                             "or whichever of the two has the higher Q^2 on the response's scale "
                                             "(auto; log only for a response > 0 at every run)"},
            },
        },
        "report": {
            "type": "object", "additionalProperties": False,
            "properties": {
                "beverloo": {
                    "type": "object", "additionalProperties": False,
                    "required": ["outlet", "response", "bulk_density", "particle_size"],
                    "description": "fit Beverloo's C and k to an outlet-size sweep (conditions) per design point",
                    "properties": {
                        "outlet": {"type": "string", "description": "the parameter holding the outlet size (m)"},
                        "response": {"type": "string", "description": "the mass flow rate response (kg/s)"},
                        "bulk_density": {"type": "string", "description": "the bulk density response (kg/m^3)"},
                        "particle_size": {"type": "string", "description": "the particle size parameter (m)"},
                        "depth": {"type": "string", "description": "for a slot outlet: the parameter holding "
                                                                    "the slot length across the depth (m)"},
                    },
                },
                "expectations": {
                    "type": "array", "minItems": 1,
                    "description": "face-validity checks: a response should rise or fall along a parameter (a "
                                   "factor or a condition); the report says whether it holds, with the numbers",
                    "items": {
                        "type": "object", "additionalProperties": False, "required": ["x", "response", "trend"],
                        "properties": {
                            "x": {"type": "string", "description": "the parameter swept (factor or condition)"},
                            "response": {"type": "string"},
                            "trend": {"enum": ["increasing", "decreasing"]},
                            "order": {"type": "array", "minItems": 2, "items": {"type": ["string", "number"]},
                                      "description": "the parameter's values to compare, in the trend's order "
                                                     "(needed for a choice or file parameter, two or more of its "
                                                     "values; numbers are sorted by value otherwise)"},
                            "above": {"type": "number",
                                      "description": "judge only values of the parameter at or above this "
                                                     "(a trend expected beyond a threshold, e.g. above a speed)"},
                        },
                    },
                },
                "size_effect": {
                    "type": "object", "additionalProperties": False, "required": ["size", "response"],
                    "description": "plot a force response and its strength 2.8F/(pi d^2) against the size "
                                   "conditions, lab targets beside the runs",
                    "properties": {
                        "size": {"type": "string", "description": "the parameter holding the particle size (m)"},
                        "response": {"type": "string", "description": "the force response (N)"},
                    },
                },
            },
        },
        "calibration": {
            "type": "object", "additionalProperties": False,
            "properties": {
                "weights": {"type": "integer", "minimum": 2, "default": 21,
                            "description": "weight vectors in the weighted-sum sweep"},
                "nsga2": {"type": "object", "additionalProperties": False,
                          "properties": {"pop_size": _posint, "generations": _posint, "seed": {"type": "integer"}}},
                "second_objective": {
                    "type": "object", "additionalProperties": False, "required": ["w2"],
                    "description": "f2 = w2 * wall_time_s / max(wall_time_s) + (1 - w2) * response (the "
                                   "thesis's: broken_bond_fraction), a Pareto front of (f1, f2) per w2",
                    "properties": {"w2": {"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1},
                                          "minItems": 1},
                                   "response": {"type": "string", "default": "broken_bond_fraction",
                                                "description": "the response f2 weighs against the run time "
                                                               "(one of the study's responses)"}},
                },
                "constraints": {"type": "array", "items": {
                    "type": "object", "required": ["response", "max"], "additionalProperties": False,
                    "properties": {"response": {"type": "string"}, "max": _number}}},
                "verify": {"type": "array", "items": {"enum": ["max_probability", "min_f1", "knee", "utopia"]},
                           "minItems": 1, "default": ["max_probability"],
                           "description": "the picks the verification runs: max_probability, the point most likely "
                                          "to verify congruent (surrogate uncertainty and run scatter); min_f1, "
                                          "the least L2 error on the surrogates; knee and utopia of the front"},
                "replicates": {"type": "integer", "minimum": 1, "default": 2},
                "budget": {"type": "integer", "minimum": 0, "default": 24,
                           "description": "YADE runs `validate` (and `all`) may add in sequential rounds while no "
                                          "pick verifies congruent: each round a batch of the executor's parallel "
                                          "jobs, where verification is most likely congruent (0: verify once)"},
                "vtk_every_steps": {"type": "integer", "minimum": 0, "default": 0,
                                    "description": "verification runs write VTK frames for ParaView every this many "
                                                   "steps and at the end, into <run>/vtk/ (0: none); not part of "
                                                   "the run id"},
            },
        },
        "targets": {
            "type": "array",
            "description": "lab values the responses are calibrated against",
            "items": {
                "type": "object", "required": ["response"], "additionalProperties": False,
                "properties": {
                    "response": {"type": "string"},
                    "condition": {"type": "string"},
                    "value": _number,
                    "file": {"type": "string", "description": "a lab-data CSV, relative to the study file"},
                    "column": {"type": "string"},
                    "where": {"type": "object", "additionalProperties": {"type": ["string", "number"]}},
                    "unit": {"type": "string", "description": "unit of value or of the file's column"},
                    "tolerance": {"type": "number", "exclusiveMinimum": 0,
                                  "description": "absolute (unit of the target), relative (fraction), or the k of "
                                                 "k standard deviations for 'scatter' (default 2)"},
                    "tolerance_kind": {"enum": ["absolute", "relative", "replicates", "scatter"]},
                    "per_condition": {"type": "string", "description": "a column of the lab file holding condition "
                                      "names: one target per condition, from the row of that condition"},
                    "scatter_column": {"type": "string", "description": "a column with the measured standard "
                                       "deviation (same unit); with tolerance_kind 'scatter'"},
                    "calibrate": {"type": "boolean", "default": True,
                                  "description": "false: a check only, never an objective (for a response the "
                                                 "factors do not move); verification predicts it at every "
                                                 "condition and reports it apart, like a held-out condition"},
                },
            },
        },
    },
}

UNIT_FACTORS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "N": 1.0, "kN": 1e3, "m": 1.0, "mm": 1e-3,
                "kg": 1.0, "g": 1e-3, "s": 1.0, "m/s": 1.0, "N/m": 1.0, "-": 1.0, "rad": 1.0,
                "kg/m^3": 1.0, "kg/s": 1.0, "g/s": 1e-3, "W": 1.0, "deg": math.pi / 180,
                "kW": 1e3, "t/h": 1 / 3.6, "kWh/t": 3600.0, "J/kg": 1.0, "N/mm^2": 1e6, "t/m^3": 1e3,
                "t s/(h m^3)": 1 / 3.6}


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


@dataclass(frozen=True)
class Target:
    response: str
    condition: str | None
    values_si: tuple[float, ...]  # one value, or the lab replicates
    tolerance: float | None
    tolerance_kind: str
    source: str
    calibrate: bool = True  # False: checked at verification and reported apart, never an objective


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
    scene = load_scene(data["scene"], source=source)
    scenes = {scene.name: scene}
    for i, c in enumerate(data.get("conditions") or []):
        if "scene" in c and c["scene"] not in scenes:
            try:
                scenes[c["scene"]] = load_scene(c["scene"], source=source)
            except StudyError as exc:
                raise StudyError(source, f"conditions[{i}].scene", exc.reason) from None
    fidelity = data.get("fidelity", "default")
    for s in scenes.values():
        if fidelity not in s.fidelity:
            raise StudyError(source, "fidelity", f"scene {s.name!r} has fidelity levels "
                             f"{sorted(s.fidelity)}. Got {fidelity!r}.")

    def param(name: str, key: str, among=None):
        """The parameter ``name`` of every scene in ``among`` (default: the study's own scene)."""
        found = None
        for s in among or [scene]:
            if name not in s.parameters:
                raise StudyError(source, key, f"{name!r} is not a parameter of scene {s.name!r}. "
                                 f"Known: {', '.join(sorted(s.parameters))}.")
            found = found or s.parameters[name]
        return found

    fixed = {}
    for name, value in (data.get("fixed") or {}).items():
        having = [s for s in scenes.values() if name in s.parameters]
        for s in having:
            fixed[name] = s.parameters[name].check(value, source, f"fixed.{name}", path.parent)
        if not having:
            param(name, f"fixed.{name}")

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
        p = param(f["name"], key + ".name", scenes.values())  # a factor is shared by every test of the study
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
    factor_names = {f.name for f in factors}
    if "material" in data:
        _take_material(source, path.parent, data["material"], scenes, fidelity, fixed, factor_names)

    conditions: list[Condition] = []
    for i, c in enumerate(data.get("conditions") or [{}]):
        key = f"conditions[{i}]"
        values = {}
        own = scenes[c.get("scene", scene.name)]
        for name, value in c.items():
            if name in ("name", "holdout", "scene"):
                continue
            p = param(name, f"{key}.{name}", [own])
            if name in factor_names:
                raise StudyError(source, f"{key}.{name}", f"{name!r} is a factor and cannot also be a condition.")
            values[name] = p.check(value, source, f"{key}.{name}", path.parent)
        cname = c.get("name", f"c{i}")
        if any(x.name == cname for x in conditions):
            raise StudyError(source, key + ".name", f"condition name {cname!r} is used twice.")
        conditions.append(Condition(cname, values, bool(c.get("holdout", False)), None if own is scene else own))
    if conditions and all(c.holdout for c in conditions):
        raise StudyError(source, "conditions", "every condition is held out: the design needs at least one.")

    measured = {r: d for s in scenes.values() for r, d in s.responses.items()}
    responses = data.get("responses") or sorted(measured)
    for i, r in enumerate(responses):
        if r not in measured:
            names = " or ".join(repr(s) for s in scenes)
            raise StudyError(source, f"responses[{i}]", f"{r!r} is not a response of scene {names}. "
                             f"Known: {', '.join(sorted(measured))}.")

    plans = _check_plans(source, data.get("plans") or [], [f.name for f in factors])
    executor = _check_executor(data.get("executor") or {})
    targets = [target for i, t in enumerate(data.get("targets") or [])
               for target in _load_targets(source, path.parent, i, t, responses, conditions, scene)]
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
    for section, specs in (data.get("report") or {}).items():  # names in a report section must exist
        param_keys, response_keys = REPORT_KEYS[section]
        for i, spec in enumerate(specs if isinstance(specs, list) else [specs]):
            where = f"report.{section}" + (f"[{i}]" if isinstance(specs, list) else "")
            for key in param_keys:
                if key in spec:
                    param(spec[key], f"{where}.{key}")
            for key in response_keys:
                if spec[key] not in responses:
                    raise StudyError(source, f"{where}.{key}", f"{spec[key]!r} is not among the study's "
                                     f"responses {responses}.")
            if section == "expectations":
                _check_expectation(source, where, spec, factor_names, conditions)
    if study_dir is None:
        study_dir = path.parent / data.get("study_dir", f"studies/{data['name']}")
    return Study(path, data["name"], scene, fidelity, fixed, factors, conditions, list(responses), plans,
                 int(data.get("replicates", 1)), int(data.get("seed", 0)), executor, targets,
                 Path(study_dir).resolve(), screening, surrogate, calibration, data,
                 int(data.get("design_seeds", 1)))


def _take_material(source: str, base: Path, spec: str | dict, scenes: dict, fidelity: str, fixed: dict,
                   factor_names: set[str]) -> None:
    """Put a card's rock into ``fixed`` below the study's own values; refuse another resolution unless the
    study says what to do (``resolution: card`` takes the card's particle size too)."""
    card_file, rule = (spec, None) if isinstance(spec, str) else (spec["card"], spec.get("resolution"))
    key = "material" if isinstance(spec, str) else "material.card"
    card = read_card(source, key, base / card_file)
    taken = {k: v for k, v in card.values.items() if k not in card.resolution}  # the resolution: the study's
    if rule == "card":
        taken.update(card.resolution)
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
            if name not in card.resolution:
                continue
            mine = "a factor" if name in factor_names else f"{values[name]:g} {s.parameters[name].unit}"
            if name in factor_names or not math.isclose(values[name], card.resolution[name], rel_tol=1e-9):
                raise StudyError(source, "material", f"the card {card.path.name} is a rock of "
                                 f"{name} = {card.resolution[name]:g} {s.parameters[name].unit} (fidelity "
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


def user_config() -> Path:
    """``$DEM_CAL_CONFIG``, else ``~/.config/dem-cal/config.yaml``: a user's cluster settings for every study."""
    return Path(os.environ.get("DEM_CAL_CONFIG") or Path.home() / ".config" / "dem-cal" / "config.yaml")


def _check_executor(executor: dict) -> dict:
    """The executor section over the user config file's ``executor`` defaults (the cluster's resources)."""
    user = {}
    config = user_config()
    if config.is_file():
        user = (read_yaml(config) or {}).get("executor") or {}
        if not isinstance(user, dict):
            raise StudyError(str(config), "executor", "must be a mapping of executor settings.")
    merged = {**user, **executor, "cluster": {**(user.get("cluster") or {}), **(executor.get("cluster") or {})}}
    cores = os.cpu_count() or 1
    threads = int(merged.get("threads_per_job", 1))
    kind = merged.get("kind", "local")
    jobs = merged.get("jobs", max(1, cores // threads) if kind == "local" else None)
    out = {**merged, "kind": kind, "jobs": int(jobs) if jobs else None, "threads_per_job": threads,
           "timeout_s": float(merged.get("timeout_s", 3600.0)), "retries": int(merged.get("retries", 1))}
    if kind == "slurm" or kind == "pbs":
        out["cluster"].setdefault("cores", threads)
    out["insecure"] = bool(user.get("insecure", False))  # only the user config may open a door
    _check_address(out, str(config))
    return out


def _check_address(executor: dict, config: str) -> None:
    """A scheduler address: tls:// needs the user config's certificates; plain tcp:// only on loopback."""
    address = executor.get("address")
    if executor["kind"] != "dask" or not address:
        return
    scheme, _, rest = address.rpartition("://")
    host = rest.rsplit(":", 1)[0].strip("[]") if ":" in rest else rest
    if scheme == "tls":
        files = executor.get("certificates") or {}
        if not all(files.get(k) for k in ("ca_file", "cert", "key")):
            raise StudyError(config, "executor.certificates", f"a tls:// scheduler ({address}) needs ca_file, cert "
                             "and key (PEM files) under executor.certificates in the user config.")
    elif scheme not in ("", "tcp"):
        raise StudyError("executor", "address", f"must be tls://HOST:PORT or tcp://HOST:PORT, got {address!r}.")
    elif host not in ("127.0.0.1", "localhost", "::1") and not executor["insecure"]:
        raise StudyError("executor", "address", f"plain tcp:// to {host} lets anyone who reaches it run code as "
                         "you: use tls:// with certificates in the user config, or set insecure: true under "
                         f"executor in {config} (a risk you take).")


def with_executor(study: "Study", override: str | None, dashboard: bool = False) -> "Study":
    """The study with ``--executor`` applied: ``local``, ``dask``, ``dask:ADDRESS``, ``slurm`` or ``pbs``."""
    if dashboard:
        study.executor["dashboard"] = True
    if not override:
        return study
    kind, _, address = override.partition(":")
    if kind not in ("local", "dask", "slurm", "pbs"):
        raise StudyError("--executor", override, "must be local, dask, dask:tls://HOST:PORT, dask:tcp://HOST:PORT, "
                                                 "slurm or pbs.")
    spec = {**study.raw.get("executor", {}), "kind": kind, "dashboard": study.executor.get("dashboard", False)}
    if address:
        spec["address"] = address
    elif kind == "dask":
        spec.pop("address", None)
    study.executor = _check_executor(spec)
    return study


def _load_targets(source: str, base: Path, i: int, t: dict, responses: list[str],
                  conditions: list[Condition], scene: SceneDeclaration) -> list[Target]:
    """One target, or one per condition with ``per_condition`` (a lab file with a row per regime)."""
    key = f"targets[{i}]"
    if t["response"] not in responses:
        raise StudyError(source, key + ".response", f"{t['response']!r} is not among the study's responses {responses}.")
    if "condition" in t and t["condition"] not in {c.name for c in conditions}:
        raise StudyError(source, key + ".condition", f"{t['condition']!r} is not a condition name. "
                         f"Known: {[c.name for c in conditions]}.")
    at = [c for c in conditions if t.get("condition") in (None, c.name)]
    if not any(t["response"] in (c.scene or scene).responses for c in at):
        raise StudyError(source, key + ".response", f"no condition it applies to measures {t['response']!r}: "
                         f"their scenes are {sorted({(c.scene or scene).name for c in at})}.")
    unit = t.get("unit", "-")
    if unit not in UNIT_FACTORS:
        raise StudyError(source, key + ".unit", f"unknown unit {unit!r}. Known: {', '.join(sorted(UNIT_FACTORS))}.")
    scale = UNIT_FACTORS[unit]
    if ("value" in t) == ("file" in t):
        raise StudyError(source, key, "give either 'value' or 'file' (with 'column').")
    kind = t.get("tolerance_kind", "scatter" if "scatter_column" in t else "relative")
    if (kind == "scatter") != ("scatter_column" in t):
        raise StudyError(source, key + ".scatter_column", "tolerance_kind 'scatter' and 'scatter_column' go together.")
    if "per_condition" in t and ("condition" in t or "file" not in t):
        raise StudyError(source, key + ".per_condition", "'per_condition' reads a lab file and replaces 'condition'.")
    if "value" in t:
        if not math.isfinite(t["value"]):
            raise StudyError(source, key + ".value", f"must be finite. Got {t['value']!r}.")
        return [Target(t["response"], t.get("condition"), (t["value"] * scale,), t.get("tolerance"), kind,
                       "study file", t.get("calibrate", True))]
    where = t.get("where") or {}
    rows = [(c.name, {**where, t["per_condition"]: c.name}) for c in conditions] if "per_condition" in t \
        else [(t.get("condition"), where)]
    out = []
    for condition, selector in rows:
        values = _target_from_file(source, key, base / t["file"], t.get("column"), selector, scale)
        tol = t.get("tolerance")
        if kind == "scatter":
            sigma = _target_from_file(source, key, base / t["file"], t["scatter_column"], selector, scale)
            if len(values) != 1 or len(sigma) != 1 or not sigma[0] > 0:
                raise StudyError(source, key + ".scatter_column", f"needs one row with a positive standard deviation "
                                 f"for {selector}; found {len(sigma)} row(s): {list(sigma)}.")
            values, tol, kind_used = values, (tol or 2.0) * sigma[0], "absolute"
        else:
            kind_used = kind
        if kind_used == "replicates" and len(values) < 2:
            raise StudyError(source, key + ".tolerance_kind", "'replicates' needs a lab file with two or more rows.")
        out.append(Target(t["response"], condition, values, tol, kind_used, t["file"], t.get("calibrate", True)))
    return out


def _target_from_file(source: str, key: str, path: Path, column: str | None, where: dict,
                      scale: float) -> tuple[float, ...]:
    """The numeric values of ``column`` in the rows of a lab CSV that match ``where`` (``#`` starts a comment)."""
    import csv

    if not path.exists():
        raise StudyError(source, key + ".file", f"lab-data file {str(path)!r} does not exist.")
    if column is None:
        raise StudyError(source, key + ".column", "a target read from a file needs 'column'.")
    try:
        with path.open(newline="") as fh:
            lines = [line.split("#", 1)[0] for line in fh]
        reader = csv.DictReader(line for line in lines if line.strip())
        frame = list(reader)
        columns = reader.fieldnames or []
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise StudyError(source, key + ".file", f"cannot read {str(path)!r} as CSV: {exc}.") from None
    if column not in columns:
        raise StudyError(source, key + ".column", f"{column!r} is not a column of {path.name}. "
                         f"Columns: {', '.join(map(str, columns))}.")
    for col, value in where.items():
        if col not in columns:
            raise StudyError(source, f"{key}.where.{col}", f"{col!r} is not a column of {path.name}.")
        frame = [row for row in frame if _same_cell(row[col], value)]
    values = [v for v in (_number(row[column]) for row in frame) if v is not None]
    if not values:
        raise StudyError(source, key, f"no numeric value of {column!r} in {path.name} matches {where}.")
    return tuple(v * scale for v in values)


def _number(text: str | None) -> float | None:
    """A CSV cell as a finite number, None when it is not one (blank, text, nan)."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _same_cell(text: str | None, value) -> bool:
    """Whether a CSV cell holds ``value``: the same text, or the same number ("3" and 3.0)."""
    cell = (text or "").strip()
    return cell == str(value) or (_number(cell) is not None and _number(cell) == _number(str(value)))
