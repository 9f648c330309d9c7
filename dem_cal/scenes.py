"""Scene declarations: what a scene takes and gives, read without starting YADE.

Each ``yade_scenes/<scene>.py`` has ``<scene>.json`` beside it: parameters
(unit, default, allowed range, type), responses (unit), series and fidelity
levels (parameter presets).  dem-cal validates study files against it.
"""
from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from dem_cal.errors import DeprecatedName, StudyError

def _shipped_scenes() -> Path:
    """The ``yade_scenes`` folder installed beside dem_cal (a wheel ships it), else the checkout's."""
    spec = importlib.util.find_spec("yade_scenes")
    if spec is not None and spec.submodule_search_locations:
        return Path(list(spec.submodule_search_locations)[0]).resolve()
    return Path(__file__).resolve().parent.parent / "yade_scenes"


BUILTIN_SCENES = _shipped_scenes()
_IMPORT = re.compile(r"^\s*(?:import|from)\s+([A-Za-z_][A-Za-z0-9_]*)", re.MULTILINE)


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    default: float | str
    minimum: float | None
    maximum: float | None
    kind: str  # "float", "int", "file" or "choice"
    role: str
    doc: str
    folder: Path | None = None  # where a "file" parameter's shipped files live
    choices: tuple[str, ...] = ()  # the allowed values of a "choice" parameter

    @property
    def numeric(self) -> bool:
        """Whether the parameter can be a design factor (files and choices cannot)."""
        return self.kind in ("float", "int")

    def check(self, value: object, source: str, key_path: str, base: Path | None = None) -> float | int | str:
        """Return the value as the declared type, or raise StudyError naming the rule.

        A "file" value is a shipped file's name (in the scene's folder for it) or a
        path relative to ``base`` (the study file's folder), returned absolute.
        """
        if self.kind == "file":
            return self._check_file(value, source, key_path, base)
        if self.kind == "choice":
            if value not in self.choices:
                raise StudyError(source, key_path, f"'{self.name}' must be one of {list(self.choices)}. Got {value!r}.")
            return value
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

    def _check_file(self, value: object, source: str, key_path: str, base: Path | None) -> str:
        if not isinstance(value, str) or not value.strip():
            raise StudyError(source, key_path, f"'{self.name}' must be a file name or path. Got {value!r}.")
        if self.folder is not None and (self.folder / value).is_file() and "/" not in value:
            return value
        path = Path(value) if base is None else base / value
        if not path.is_file():
            shipped = sorted(p.name for p in self.folder.iterdir()) if self.folder and self.folder.is_dir() else []
            raise StudyError(source, key_path, f"'{self.name}': no file {str(path)!r}. Give a path relative to the "
                             f"study file, or one of the shipped files {shipped}.")
        return str(path.resolve())

    def resolve(self, value: str) -> Path:
        """The file a "file" value names."""
        return self.folder / value if self.folder is not None and "/" not in value else Path(value)


# how an alias's old value becomes the new name's value, when the quantity changed with the name
CONVERSIONS = {"tan": math.tan}  # a friction angle (rad) -> a friction coefficient


@dataclass(frozen=True)
class Alias:
    """An old name of a parameter or response, kept so that old studies and cards still load."""

    old: str
    new: str
    convert: str | None = None  # a key of CONVERSIONS; None: the same quantity, only renamed

    def value(self, old_value):
        """The value under the new name."""
        if self.convert is None or isinstance(old_value, (str, bool)) or not isinstance(old_value, (int, float)):
            return old_value
        return CONVERSIONS[self.convert](old_value)

    def message(self) -> str:
        how = f" (converted: {self.convert} of the old value)" if self.convert else ""
        return f"{self.old!r} is the old name of {self.new!r}{how}; write {self.new!r}."


def current_values(values: dict, aliases: dict[str, Alias], source: str) -> dict:
    """name -> value with old names replaced (values converted), a DeprecatedName warning for each."""
    out = {}
    for name, value in values.items():
        if name in aliases:
            warnings.warn(f"{source}: {aliases[name].message()}", DeprecatedName, stacklevel=3)
            name, value = aliases[name].new, aliases[name].value(value)
        out[name] = value
    return out


@dataclass(frozen=True)
class SceneDeclaration:
    name: str
    summary: str
    script: Path
    parameters: dict[str, Parameter]
    responses: dict[str, dict]
    series: dict[str, list[str]]
    fidelity: dict[str, dict]
    plots: dict[str, list[str]]  # series name -> [x column, y column(, group column)] the report draws
    maps: dict[str, list[str]] = field(default_factory=dict)  # series -> [x, y, value(, group)] drawn as heat maps
    resolution: tuple[str, ...] = ()  # the parameters that set the particle size a calibrated rock belongs to
    snapshot: dict = field(default_factory=dict)  # {section_normal: x|y|z, thickness_fraction}: the report's view
    aliases: dict[str, Alias] = field(default_factory=dict)  # old name -> its alias (parameters and responses)

    def file_digests(self, params: dict) -> dict[str, str]:
        """SHA-256 of the files that "file" parameters name, so that editing one changes the run ids."""
        return {n: hashlib.sha256(p.resolve(params[n]).read_bytes()).hexdigest()[:16]
                for n, p in self.parameters.items() if p.kind == "file"}

    def defaults(self, fidelity: str) -> dict[str, float | int | str]:
        """All parameters at their defaults for a fidelity level."""
        values = {n: p.default for n, p in self.parameters.items()}
        values.update(self.fidelity[fidelity].get("defaults", {}))
        return values

    def current_values(self, values: dict, source: str) -> dict:
        """name -> value with this scene's old names replaced (values converted), a DeprecatedName warning each."""
        return current_values(values, self.aliases, source)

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
        kind = spec.get("type", "float")
        shipped = folder / spec.get("folder", "shapes") if kind == "file" else None
        params[pname] = Parameter(pname, spec["unit"], spec["default"], spec.get("min"), spec.get("max"),
                                  kind, spec.get("role", "fixed"), spec.get("doc", ""), shipped,
                                  tuple(spec.get("choices", ())))
    fidelity = raw.get("fidelity") or {"default": {"defaults": {}}}
    for level, spec in fidelity.items():
        unknown = set(spec.get("defaults", {})) - set(params)
        if unknown:
            raise ValueError(f"{decl_path}: fidelity {level!r} sets unknown parameters {sorted(unknown)}")
    resolution = tuple(raw.get("resolution", ()))
    if set(resolution) - set(params):
        raise ValueError(f"{decl_path}: resolution names unknown parameters {sorted(set(resolution) - set(params))}")
    snapshot = raw.get("snapshot", {})
    if snapshot and (snapshot.get("section_normal") not in ("x", "y", "z")
                     or not 0 < snapshot.get("thickness_fraction", 0) <= 1):
        raise ValueError(f"{decl_path}: snapshot needs section_normal x, y or z and thickness_fraction in (0, 1]")
    aliases = {}
    for old, spec in raw.get("aliases", {}).items():
        spec = {"name": spec} if isinstance(spec, str) else spec
        alias = aliases[old] = Alias(old, spec["name"], spec.get("convert"))
        if alias.new not in params and alias.new not in raw.get("responses", {}) or old in params \
                or alias.convert not in (None, *CONVERSIONS):
            raise ValueError(f"{decl_path}: alias {old!r} must name a parameter or response that exists under a "
                             f"new name, with convert one of {sorted(CONVERSIONS)}; got {spec}")
    return SceneDeclaration(name, raw.get("summary", ""), folder / f"{name}.py", params,
                            raw.get("responses", {}), raw.get("series", {}), fidelity, raw.get("plots", {}),
                            raw.get("maps", {}), resolution, snapshot, aliases)
