"""Material cards: a calibrated rock as a file, for a YADE script of one's own or for another study.

A card holds the rock of one verified pick: ``parameters``, the calibrated factors at the pick and
the study's fixed values (SI, with units); ``scenes``, every parameter each scene ran with there but
the test conditions (resolution included: a rock calibrated at one resolution is that resolution's
rock); the fidelity level; the verification against the lab (lab value, Delta, YADE mean, verdict per
target); and where it came from.  A study names a card with ``material: FILE``; its ``parameters``
become ``fixed`` values of the study's scenes that have them (the study's own ``fixed`` values and
factors take precedence).
"""
from __future__ import annotations

import json
import math
import subprocess
import time
from pathlib import Path

from dem_cal.errors import StudyError
from dem_cal.store import Store

CARD_FORMAT = "dem-cal material card"
CARD_VERSION = 1


def write_card(study, pick: str | None = None, path: str | Path | None = None) -> Path:
    """Write the material card of a verified pick (default: the first the study verifies)."""
    from dem_cal.analysis import StageOrderError

    with Store(study.study_dir / "store.sqlite") as store:
        cal, val = store.analysis("calibrate"), store.analysis("validate")
    if cal is None or val is None:
        raise StageOrderError(f"{study.path}: a material card is written from a verified pick: "
                              "`dem-cal calibrate` and `dem-cal validate` first.")
    pick = pick or study.calibration["verify"][0]
    if pick not in val["points"]:
        raise StudyError(str(study.path), "--pick", f"{pick!r} was not verified. Verified: {sorted(val['points'])}.")
    point = val["points"][pick]
    units = {n: p.unit for s in study.scenes for n, p in s.parameters.items()}
    material = {n: {"value": v, "unit": units[n]} for n, v in {**study.fixed, **point["natural"]}.items()}
    runs = {}  # what each scene ran with at the pick: the record to reproduce it, resolution included
    for scene in study.scenes:
        values = {**scene.defaults(study.fidelity), **study.fixed_for(scene), **point["natural"]}
        runs[scene.name] = {n: {"value": values[n], "unit": p.unit} for n, p in scene.parameters.items()
                            if p.role != "condition"}
    card = {
        "format": CARD_FORMAT, "version": CARD_VERSION,
        "study": study.name, "study_file": str(study.path), "fidelity": study.fidelity, "pick": pick,
        "calibrated": [f.name for f in study.factors],
        "parameters": material, "scenes": runs,
        "verification": {"congruent": point["congruent"], "probability": cal["picks"][pick].get("probability"),
                         "replicates": study.calibration["replicates"],
                         "targets": {k: {"lab": c["y_ref"], "delta": c["delta"], "yade_mean": c["y_sim_mean"],
                                         "yade_runs": c["y_sim_runs"], "congruent": c["congruent"],
                                         "checked_only": c["held_out"]}
                                     for k, c in point["checks"].items()}},
        "written": time.strftime("%Y-%m-%d %H:%M:%S"), "dem_cal_commit": _commit(),
    }
    out = Path(path) if path else study.study_dir / "material_card.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(card, indent=1) + "\n")
    return out


def read_card(source: str, path: Path) -> dict[str, float | int | str]:
    """The parameter values of a card (name -> SI value), checked; StudyError names what is wrong."""
    key = "material"
    if not path.exists():
        raise StudyError(source, key, f"material card {str(path)!r} does not exist.")
    try:
        card = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StudyError(source, key, f"{path.name} is not a JSON material card: {exc}.") from None
    if not isinstance(card, dict) or card.get("format") != CARD_FORMAT:
        raise StudyError(source, key, f"{path.name} is not a dem-cal material card (no \"format\": "
                         f"\"{CARD_FORMAT}\"); write one with `dem-cal card STUDY`.")
    if card.get("version") != CARD_VERSION:
        raise StudyError(source, key, f"{path.name} is a version {card.get('version')!r} card; this dem-cal "
                         f"reads version {CARD_VERSION}.")
    values = {}
    for name, entry in (card.get("parameters") or {}).items():
        value = entry.get("value") if isinstance(entry, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float, str)) or \
                (isinstance(value, float) and not math.isfinite(value)):
            raise StudyError(source, f"{key}: {path.name}: parameters.{name}", f"must be a finite number or a "
                             f"name. Got {value!r}.")
        values[name] = value
    return values


def _commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None
