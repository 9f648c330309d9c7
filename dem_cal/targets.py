"""Lab targets of a study: values given in the study file or read from lab CSVs, in SI units.

A target is a response the simulation must match: one value, the replicates of a lab
file, or one row per condition (``per_condition``), with its tolerance Δ. Problems raise
:class:`StudyError` naming the study file, the target's key and the reason.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dem_cal.errors import StudyError
from dem_cal.units import UNIT_FACTORS

if TYPE_CHECKING:
    from dem_cal.scenes import SceneDeclaration
    from dem_cal.study import Condition


@dataclass(frozen=True)
class Target:
    response: str
    condition: str | None
    values_si: tuple[float, ...]  # one value, or the lab replicates
    tolerance: float | None
    tolerance_kind: str
    source: str
    calibrate: bool = True  # False: checked at verification and reported apart, never an objective




def load_targets(source: str, base: Path, i: int, t: dict, responses: list[str],
                  conditions: "list[Condition]", scene: "SceneDeclaration") -> list[Target]:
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
