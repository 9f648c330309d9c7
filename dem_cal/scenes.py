"""Scene declarations: what a scene takes and gives, read without starting YADE.

Each ``yade_scenes/<scene>.py`` has ``<scene>.json`` beside it: parameters
(unit, default, allowed range, type), responses (unit), series and fidelity
levels (parameter presets).  dem-cal validates study files against it.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

from dem_cal.errors import StudyError

BUILTIN_SCENES = Path(__file__).resolve().parent.parent / "yade_scenes"
_IMPORT = re.compile(r"^\s*(?:import|from)\s+([A-Za-z_][A-Za-z0-9_]*)", re.MULTILINE)


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    default: float
    minimum: float
    maximum: float
    kind: str  # "float" or "int"
    role: str
    doc: str

    def check(self, value: object, source: str, key_path: str) -> float | int:
        """Return the value as the declared type, or raise StudyError naming the rule."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise StudyError(source, key_path, f"'{self.name}' must be a number in {self.unit}. Got {value!r}.")
        if value != value or value in (float("inf"), float("-inf")):
            raise StudyError(source, key_path, f"'{self.name}' must be finite. Got {value!r}.")
        if not self.minimum <= value <= self.maximum:
            raise StudyError(source, key_path, f"'{self.name}' must be in the scene's allowed range "
                             f"[{self.minimum:g}, {self.maximum:g}] {self.unit}. Got {value!r}.")
        if self.kind == "int":
            if float(value) != int(value):
                raise StudyError(source, key_path, f"'{self.name}' must be an integer. Got {value!r}.")
            return int(value)
        return float(value)


@dataclass(frozen=True)
class SceneDeclaration:
    name: str
    summary: str
    script: Path
    parameters: dict[str, Parameter]
    responses: dict[str, dict]
    series: dict[str, list[str]]
    fidelity: dict[str, dict]

    def defaults(self, fidelity: str) -> dict[str, float | int]:
        """All parameters at their defaults for a fidelity level."""
        values = {n: p.default for n, p in self.parameters.items()}
        values.update(self.fidelity[fidelity].get("defaults", {}))
        return values

    def code_hash(self) -> str:
        """Hash of the scene script and of the helper modules it imports from its folder."""
        digest = hashlib.sha256()
        for path in self.code_files():
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
        return digest.hexdigest()

    def code_files(self) -> list[Path]:
        seen: list[Path] = []
        todo = [self.script]
        while todo:
            path = todo.pop()
            if path in seen:
                continue
            seen.append(path)
            for module in _IMPORT.findall(path.read_text()):
                helper = path.parent / f"{module}.py"
                if helper.exists():
                    todo.append(helper)
        return sorted(seen)


def scenes_dir() -> Path:
    """``$DEM_CAL_SCENES_DIR`` if set (a user's own scenes), else the shipped ``yade_scenes/``."""
    return Path(os.environ.get("DEM_CAL_SCENES_DIR") or BUILTIN_SCENES)


def available_scenes(folder: Path | None = None) -> list[str]:
    folder = folder or scenes_dir()
    return sorted(p.stem for p in folder.glob("*.json") if (folder / f"{p.stem}.py").exists())


def load_scene(name: str, folder: Path | None = None, source: str = "scene") -> SceneDeclaration:
    """Read and check a scene declaration; unknown scenes name the known ones."""
    folder = folder or scenes_dir()
    decl_path = folder / f"{name}.json"
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_]+", name) or not decl_path.exists():
        raise StudyError(source, "scene", f"unknown scene {name!r}. Known scenes: {', '.join(available_scenes(folder))}.")
    raw = json.loads(decl_path.read_text())
    params = {}
    for pname, spec in raw["parameters"].items():
        params[pname] = Parameter(pname, spec["unit"], spec["default"], spec["min"], spec["max"],
                                  spec.get("type", "float"), spec.get("role", "fixed"), spec.get("doc", ""))
    fidelity = raw.get("fidelity") or {"default": {"defaults": {}}}
    for level, spec in fidelity.items():
        unknown = set(spec.get("defaults", {})) - set(params)
        if unknown:
            raise ValueError(f"{decl_path}: fidelity {level!r} sets unknown parameters {sorted(unknown)}")
    return SceneDeclaration(name, raw.get("summary", ""), folder / f"{name}.py", params,
                            raw.get("responses", {}), raw.get("series", {}), fidelity)
