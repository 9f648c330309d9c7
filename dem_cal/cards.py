"""Material cards: a calibrated rock as a YAML file, for a YADE script of one's own or for another study.

A card holds the rock of one verified pick: ``parameters``, the calibrated factors at the pick and the
study's fixed values (SI, with units); ``resolution``, the particle size the rock was calibrated at (a
bonded-particle rock's micro-parameters belong to its particle size: the same bond strengths in
smaller spheres make another rock); ``scenes``, every parameter each scene ran with at the pick but
the test conditions; the verification against the lab (verdict per target, the run ids); and where it
came from (the study file's SHA-256, the scenes' code hashes, the commit).

A study names a card with ``material: FILE`` or ``material: {card: FILE, resolution: ...}``; the card's
``parameters`` become fixed values of the study's scenes that have them (the study's own ``fixed``
values and factors take precedence).  A study that would run the rock at another resolution is
refused unless ``resolution`` says what to do: ``card`` runs at the card's particle size, ``unscaled``
keeps the study's and takes the values as they are.  A study with a card and no factors verifies the
card's rock (`dem-cal validate`).
"""
from __future__ import annotations

import hashlib
import math
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from dem_cal.errors import StageOrderError, StudyError

CARD_FORMAT = "dem-cal material card"
CARD_VERSION = 2
RESOLUTION_RULES = ("card", "unscaled")


@dataclass(frozen=True)
class Card:
    """What a study takes from a card: the rock's values and the resolution they belong to (SI)."""

    path: Path
    values: dict[str, float | int | str]
    resolution: dict[str, float | int]  # parameter -> value, over the card's scenes
    fidelity: str


def card_for(study, pick: str | None = None) -> dict:
    """The material card of a verified pick (default: the first the study verifies), as a mapping."""
    with study.store() as store:
        cal, val = store.analysis("calibrate"), store.analysis("validate")
    if val is None or (cal is None and study.factors):
        raise StageOrderError(f"{study.path}: a material card is written from a verified pick: "
                              "`dem-cal calibrate` and `dem-cal validate` first.")
    pick = pick or next(iter(val["points"]))
    if pick not in val["points"]:
        raise StudyError(str(study.path), "--material", f"{pick!r} was not verified. Verified: "
                         f"{sorted(val['points'])}.")
    point = val["points"][pick]
    units = {n: p.unit for s in study.scenes for n, p in s.parameters.items()}
    material = {n: {"value": v, "unit": units[n]} for n, v in {**study.fixed, **point["natural"]}.items()}
    runs, resolution = {}, {}
    for scene in study.scenes:
        values = {**scene.defaults(study.fidelity), **study.fixed_for(scene), **point["natural"]}
        runs[scene.name], resolution[scene.name] = scene_record(scene, values)
    probability = (cal or {}).get("picks", {}).get(pick, {}).get("probability")
    return {
        "format": CARD_FORMAT, "version": CARD_VERSION,
        "study": study.name, "study_file": str(study.path),
        "study_sha256": hashlib.sha256(study.path.read_bytes()).hexdigest(), "pick": pick,
        "calibrated": [f.name for f in study.factors],
        "parameters": material,
        "resolution": {"fidelity": study.fidelity, "scenes": resolution},
        "scenes": runs,
        "verification": {"congruent": point["congruent"], "probability": probability,
                         "replicates": study.calibration["replicates"], "seed": study.seed, "runs": point["runs"],
                         "targets": {k: {"lab": c["y_ref"], "delta": c["delta"], "yade_mean": c["y_sim_mean"],
                                         "yade_runs": c["y_sim_runs"], "congruent": c["congruent"],
                                         "checked_only": c["held_out"]}
                                     for k, c in point["checks"].items()}},
        "code": {"dem_cal_commit": _commit(), "scenes": study.code_hashes()},
        "written": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def scene_record(scene, values: dict) -> tuple[dict, dict]:
    """What a card says of one scene at ``values``: every parameter but the test conditions, and the
    resolution's parameters; each as {"value", "unit"}."""
    entry = {n: {"value": values[n], "unit": p.unit} for n, p in scene.parameters.items() if p.role != "condition"}
    return entry, {n: entry[n] for n in scene.resolution}


def write_card(study, pick: str | None = None, path: str | Path | None = None) -> Path:
    """Write the material card of a verified pick to ``path`` (default ``<study_dir>/material_card.yaml``)."""
    card = card_for(study, pick)
    out = Path(path) if path else study.study_dir / "material_card.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# {CARD_FORMAT}: the rock of pick {card['pick']!r} of study {card['study']!r}\n"
                   + yaml.safe_dump(card, sort_keys=False))
    return out


def read_card(source: str, key: str, path: Path) -> Card:
    """A card's values and resolution, checked; StudyError names what is wrong."""
    if not path.is_file():
        raise StudyError(source, key, f"material card {str(path)!r} does not exist.")
    try:
        card = yaml.safe_load(path.read_text())
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise StudyError(source, key, f"{path.name} is not a YAML material card: {exc}.") from None
    if not isinstance(card, dict) or card.get("format") != CARD_FORMAT:
        raise StudyError(source, key, f"{path.name} is not a dem-cal material card (no \"format: "
                         f"{CARD_FORMAT}\"); write one with `dem-cal export STUDY --material PICK`.")
    if card.get("version") != CARD_VERSION:
        raise StudyError(source, key, f"{path.name} is a version {card.get('version')!r} card; this dem-cal "
                         f"reads version {CARD_VERSION}: write it again with `dem-cal export STUDY --material PICK`.")
    values = {name: _value(source, f"{key}: {path.name}: parameters.{name}", entry)
              for name, entry in (card.get("parameters") or {}).items()}
    resolution = card.get("resolution")
    if not isinstance(resolution, dict) or not isinstance(resolution.get("scenes"), dict):
        raise StudyError(source, key, f"{path.name} has no resolution (fidelity and particle size per scene).")
    sizes = {}
    for scene, entries in resolution["scenes"].items():
        for name, entry in (entries or {}).items():
            sizes[name] = _value(source, f"{key}: {path.name}: resolution.scenes.{scene}.{name}", entry)
    return Card(path, values, sizes, str(resolution.get("fidelity")))


def _value(source: str, where: str, entry: object) -> float | int | str:
    value = entry.get("value") if isinstance(entry, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float, str)) or \
            (isinstance(value, float) and not math.isfinite(value)):
        raise StudyError(source, where, f"must be a finite number or a name. Got {value!r}.")
    return value


def _commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None
